#!/usr/bin/python3
"""FollowJointTrajectory client for tests/tests/ros1_trajectory_action.rs: Debian's
python3-actionlib SimpleActionClient against `serocs run` with task.source = "ros".

control_msgs is not packaged in Debian, so its Python classes are generated here with genpy
from the definitions serocs vendors (ros1_msgs/msg/control_msgs), the same text serocs
computes its md5sums from. The script publishes the human wrist itself (human.source = "ros")
and prints one `CASE <name> <state> <error_code> <text>` line per goal, plus `HELD <max joint
change>` after a cancel; the Rust test asserts on them. Usage:
  trajectory_client.py <msg_dir> <out_dir> <scenario: free | blocked>
"""
import math
import os
import sys
import threading
import time

msg_dir, out_dir, scenario = sys.argv[1], sys.argv[2], sys.argv[3]

import genpy.generator
import genpy.generate_initpy

pkg_out = os.path.join(out_dir, "control_msgs", "msg")
os.makedirs(pkg_out, exist_ok=True)
search = {
    "control_msgs": [os.path.join(msg_dir, "control_msgs")],
    "trajectory_msgs": [os.path.join(msg_dir, "trajectory_msgs")],
    "actionlib_msgs": [os.path.join(msg_dir, "actionlib_msgs")],
    "std_msgs": [os.path.join(msg_dir, "std_msgs")],
}
files = sorted(
    os.path.join(msg_dir, "control_msgs", f) for f in os.listdir(os.path.join(msg_dir, "control_msgs"))
)
if genpy.generator.MsgGenerator().generate_messages("control_msgs", files, pkg_out, search) != 0:
    sys.exit("genpy failed")
genpy.generate_initpy.write_modules(pkg_out)
open(os.path.join(out_dir, "control_msgs", "__init__.py"), "w").close()
sys.path.insert(0, out_dir)

import actionlib
import rospy
from actionlib_msgs.msg import GoalStatus
from control_msgs.msg import (FollowJointTrajectoryAction, FollowJointTrajectoryGoal,
                              FollowJointTrajectoryResult)
from geometry_msgs.msg import PointStamped
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

rospy.init_node("trajectory_client", anonymous=True, disable_signals=True)

wrist = [1.0, -0.6, 0.3]  # far from the arm
wrist_lock = threading.Lock()


def publish_wrist():
    pub = rospy.Publisher("/human/right_wrist", PointStamped, queue_size=4)
    while not rospy.is_shutdown():
        m = PointStamped()
        m.header.stamp = rospy.Time.now()
        m.header.frame_id = "base_link"
        with wrist_lock:
            m.point.x, m.point.y, m.point.z = wrist
        pub.publish(m)
        time.sleep(1.0 / 30)


threading.Thread(target=publish_wrist, daemon=True).start()

client = actionlib.SimpleActionClient("/joint_trajectory_action", FollowJointTrajectoryAction)
if not client.wait_for_server(rospy.Duration(60)):
    sys.exit("no action server")


def joints():
    js = rospy.wait_for_message("/joint_states", JointState, timeout=20)
    return list(js.name), list(js.position)


def goal_to(names, q0, q1, seconds, n=10):
    g = FollowJointTrajectoryGoal()
    g.trajectory.joint_names = names
    for i in range(n + 1):
        s = i / n
        shape = 0.5 - 0.5 * math.cos(math.pi * s)
        rate = 0.5 * math.pi * math.sin(math.pi * s) / seconds
        p = JointTrajectoryPoint()
        p.positions = [a + (b - a) * shape for a, b in zip(q0, q1)]
        p.velocities = [(b - a) * rate for a, b in zip(q0, q1)]
        p.time_from_start = rospy.Duration(s * seconds)
        g.trajectory.points.append(p)
    return g


def run(name, goal, timeout=40):
    client.send_goal(goal)
    client.wait_for_result(rospy.Duration(timeout))
    r = client.get_result()
    code = r.error_code if r else "none"
    text = (r.error_string if r else "").replace("\n", " ")
    print("CASE %s %d %s %s" % (name, client.get_state(), code, text), flush=True)


names, q0 = joints()
delta = [0.4, 0.15, -0.15, 0.2, 0.15, -0.3]
target = [a + d for a, d in zip(q0, delta)]

if scenario == "free":
    run("succeeds", goal_to(names, q0, target, 2.5))
    # In another joint order, back to the start.
    names, q = joints()
    order = list(reversed(range(len(names))))
    g = goal_to([names[i] for i in order], [q[i] for i in order], [q0[i] for i in order], 2.5)
    run("reordered", g)
    # Malformed goals.
    bad = goal_to(names, q0, target, 2.0)
    bad.trajectory.joint_names = ["shoulder"] + names[1:]
    run("wrong_joints", bad)
    bad = goal_to(names, q0, target, 2.0)
    bad.trajectory.points[3].time_from_start = rospy.Duration(0.01)
    run("non_monotonic", bad)
    bad = goal_to(names, q0, target, 2.0)
    bad.trajectory.points[4].positions[2] = float("nan")
    run("nan", bad)
    # A cancel holds the arm.
    names, q = joints()
    client.send_goal(goal_to(names, q, target, 6.0))
    time.sleep(2.0)
    client.cancel_goal()
    client.wait_for_result(rospy.Duration(20))
    print("CASE cancelled %d - -" % client.get_state(), flush=True)
    time.sleep(1.0)
    _, a = joints()
    time.sleep(1.0)
    _, b = joints()
    print("HELD %.6f" % max(abs(x - y) for x, y in zip(a, b)), flush=True)
elif scenario == "blocked":
    # The human's hand rests where the trajectory ends (the test passes the flange position
    # of the target joints, and the target, in the environment).
    with wrist_lock:
        wrist[:] = [float(v) for v in os.environ["SEROCS_TEST_WRIST"].split(",")]
    target = [float(v) for v in os.environ["SEROCS_TEST_TARGET"].split(",")]
    time.sleep(1.0)
    run("blocked", goal_to(names, q0, target, 3.0), timeout=40)
rospy.signal_shutdown("done")
