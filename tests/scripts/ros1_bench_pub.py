"""rospy baseline publisher for bridge/benches/ros1.rs: publishes KIND (joint_states | tf)
on TOPIC, stamped with rospy.Time.now() at publish time, at RATE Hz (0 = as fast as rospy
can). Runs until killed. Run with /usr/bin/python3."""
import sys

import rospy
from geometry_msgs.msg import TransformStamped
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

kind, topic, rate = sys.argv[1], sys.argv[2], float(sys.argv[3])
rospy.init_node("bench_pub", anonymous=True, disable_signals=True)
JOINTS = ["joint_%d" % i for i in range(1, 7)]
LINKS = ["link_%d" % i for i in range(1, 7)] + ["tool0"]
cls = JointState if kind == "joint_states" else TFMessage
pub = rospy.Publisher(topic, cls, queue_size=1000, tcp_nodelay=True)


def make():
    now = rospy.Time.now()
    if kind == "joint_states":
        m = JointState(name=JOINTS, position=[0.1] * 6, velocity=[0.0] * 6)
        m.header.stamp = now
        return m
    msg = TFMessage()
    parent = "base_link"
    for child in LINKS:
        t = TransformStamped()
        t.header.stamp = now
        t.header.frame_id = parent
        t.child_frame_id = child
        t.transform.translation.z = 0.1
        t.transform.rotation.w = 1.0
        msg.transforms.append(t)
        parent = child
    return msg


r = rospy.Rate(rate) if rate > 0 else None
while not rospy.is_shutdown():
    pub.publish(make())
    if r is not None:
        r.sleep()
