"""tf2 lookup through the Python tf2 listener (tf2_ros.Buffer + TransformListener, which
subscribes to /tf and /tf_static): prints 'OK x y z qx qy qz qw' for TARGET <- SOURCE at
the latest time, or 'FAIL reason'. Run with /usr/bin/python3."""
import sys

import rospy
import tf2_ros

target, source, timeout = sys.argv[1], sys.argv[2], float(sys.argv[3])
rospy.init_node("tf2_lookup", anonymous=True, disable_signals=True)
buf = tf2_ros.Buffer()
listener = tf2_ros.TransformListener(buf)
try:
    t = buf.lookup_transform(target, source, rospy.Time(0), rospy.Duration(timeout))
    tr, q = t.transform.translation, t.transform.rotation
    print("OK %.6f %.6f %.6f %.6f %.6f %.6f %.6f" % (tr.x, tr.y, tr.z, q.x, q.y, q.z, q.w), flush=True)
except Exception as e:  # noqa: BLE001 - report any tf2 failure to the test
    print("FAIL %s" % e, flush=True)
rospy.signal_shutdown("done")
