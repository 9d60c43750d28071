"""rospy subscriber for serocs' ROS 1 tests: subscribes to TOPIC=pkg/Type pairs with the
real generated classes (so rospy checks md5sums and deserialises), waits until each topic
delivered a message (or the timeout), and prints one JSON line per topic with fields the Rust
test compares against what it published. Run with /usr/bin/python3."""
import json
import sys
import threading

import rospy
import genpy
import roslib.message

timeout = float(sys.argv[1])
pairs = [a.split("=", 1) for a in sys.argv[2:]]
got = {}
lock = threading.Lock()
done = threading.Event()


def summary(msg):
    t = msg._type
    if t == "sensor_msgs/JointState":
        return {"name": list(msg.name), "position": list(msg.position), "stamp": msg.header.stamp.to_sec()}
    if t == "tf2_msgs/TFMessage":
        return {"children": [x.child_frame_id for x in msg.transforms], "parents": [x.header.frame_id for x in msg.transforms]}
    if t == "visualization_msgs/MarkerArray":
        return {"types": [m.type for m in msg.markers], "ns": [m.ns for m in msg.markers]}
    if t == "diagnostic_msgs/DiagnosticArray":
        return {"names": [s.name for s in msg.status]}
    if t == "rosgraph_msgs/Log":
        return {"msg": msg.msg, "name": msg.name, "level": msg.level}
    if t == "std_msgs/String":
        return {"data": msg.data}
    return {"repr": str(msg)[:200]}


def callback(msg, topic):
    with lock:
        if topic not in got:
            got[topic] = summary(msg)
            got[topic]["type"] = msg._type
            got[topic]["md5"] = msg._md5sum
        if len(got) == len(pairs):
            done.set()


rospy.init_node("receive_all", anonymous=True, disable_signals=True)
for topic, type_name in pairs:
    cls = roslib.message.get_message_class(type_name)
    rospy.Subscriber(topic, cls, callback, callback_args=topic)
done.wait(timeout)
with lock:
    for topic, _ in pairs:
        print(json.dumps({"topic": topic, **got.get(topic, {"missing": True})}), flush=True)
rospy.signal_shutdown("done")
