"""Counts std_msgs/String messages on TOPIC for SECONDS after the first one, then prints
'COUNT n FIRST last_seq_seen' where messages carry 'seq N ...'. Run with /usr/bin/python3."""
import sys
import time

import rospy
from std_msgs.msg import String

topic, seconds = sys.argv[1], float(sys.argv[2])
state = {"n": 0, "first": None, "last": None, "t0": None}


def callback(msg):
    if state["t0"] is None:
        state["t0"] = time.monotonic()
    state["n"] += 1
    seq = int(msg.data.split()[1])
    if state["first"] is None:
        state["first"] = seq
    state["last"] = seq


rospy.init_node("count", anonymous=True, disable_signals=True)
rospy.Subscriber(topic, String, callback, tcp_nodelay=True)
deadline = time.monotonic() + 30
while time.monotonic() < deadline:
    if state["t0"] is not None and time.monotonic() - state["t0"] > seconds:
        break
    time.sleep(0.01)
print("COUNT %d %s %s" % (state["n"], state["first"], state["last"]), flush=True)
rospy.signal_shutdown("done")
