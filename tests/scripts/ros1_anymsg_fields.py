"""Receives COUNT messages on TOPIC as rospy.AnyMsg and decodes them with a class genpy builds
from the publisher's own connection header (type and message_definition), as rosbag does for
a type no installed package has (industrial_msgs is not in Debian). Prints, per message, one
JSON line {md5_genmsg, md5_header, type, fields}: the md5sum genmsg computes from the
definition next to the one the publisher sent, and every field (times as seconds).
Usage: ros1_anymsg_fields.py TOPIC COUNT TIMEOUT_S; exits 1 if fewer arrived in time."""
import json
import sys
import time

import genpy
import genpy.dynamic
import rospy

topic, count, timeout = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
rospy.init_node("anymsg_fields", anonymous=True, disable_signals=True)
lines = []


def plain(value):
    if isinstance(value, genpy.TVal):
        return value.to_sec()
    if hasattr(value, "__slots__"):
        return {k: plain(getattr(value, k)) for k in value.__slots__}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, bytes):
        return list(value)
    return value


def received(raw):
    if len(lines) >= count:
        return
    header = raw._connection_header
    msg_type = header["type"]
    cls = genpy.dynamic.generate_dynamic(msg_type, header["message_definition"])[msg_type]
    msg = cls()
    msg.deserialize(raw._buff)
    lines.append(json.dumps({"type": msg_type, "md5_genmsg": cls._md5sum,
                             "md5_header": header["md5sum"], "fields": plain(msg)}))


rospy.Subscriber(topic, rospy.AnyMsg, received)
deadline = time.monotonic() + timeout
while len(lines) < count and time.monotonic() < deadline:
    time.sleep(0.05)
for line in lines[:count]:
    print(line, flush=True)
sys.exit(0 if len(lines) >= count else 1)
