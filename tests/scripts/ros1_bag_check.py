"""Reads a bag of serocs' ROS output and prints one JSON object of what a lab's tools would
trip over: non-finite numbers (in any float field, and in /diagnostics values that parse as
numbers), stamps going backwards per topic (per child frame on /tf, per marker namespace and
id on the marker topics), /tf header.seq not increasing, and per topic the message count,
the stamp span and, for JointState topics, the distinct positions and the positions repeated
under a new stamp. Usage: ros1_bag_check.py BAG. Run with /usr/bin/python3 (rosbag)."""
import json
import math
import sys

import rosbag
import genpy


def walk(value, path, bad):
    """Appends the path of every non-finite float under `value` to `bad`."""
    if isinstance(value, float):
        if not math.isfinite(value):
            bad.append("%s=%r" % (path, value))
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            walk(v, "%s[%d]" % (path, i), bad)
    elif isinstance(value, genpy.Message):
        for slot in value.__slots__:
            walk(getattr(value, slot), path + "." + slot, bad)


def stamp(header):
    return header.stamp.secs + header.stamp.nsecs * 1e-9


def main():
    bag = rosbag.Bag(sys.argv[1])
    topics = {}
    nonfinite = []
    backwards = []
    last_stamp = {}
    tf_seq = {"last": None, "not_increasing": 0}

    def monotonic(key, t):
        prev = last_stamp.get(key)
        if prev is not None and t < prev:
            backwards.append("%s: %.9f after %.9f" % (key, t, prev))
        last_stamp[key] = t

    for topic, msg, _ in bag.read_messages():
        s = topics.setdefault(
            topic,
            {"count": 0, "first": None, "last": None, "distinct": 0, "repeated": 0},
        )
        s["count"] += 1
        bad = []
        walk(msg, topic, bad)
        if topic == "/diagnostics":
            for st in msg.status:
                for kv in st.values:
                    try:
                        x = float(kv.value)
                    except ValueError:
                        continue
                    if not math.isfinite(x):
                        bad.append("%s %s/%s=%s" % (topic, st.name, kv.key, kv.value))
        nonfinite.extend(bad[:3])
        stamps = []
        if hasattr(msg, "header"):
            t = stamp(msg.header)
            monotonic(topic, t)
            stamps.append(t)
        if hasattr(msg, "transforms"):
            for tr in msg.transforms:
                t = stamp(tr.header)
                monotonic("%s %s" % (topic, tr.child_frame_id), t)
                stamps.append(t)
            if topic == "/tf" and msg.transforms:
                seq = msg.transforms[0].header.seq
                if tf_seq["last"] is not None and seq <= tf_seq["last"]:
                    tf_seq["not_increasing"] += 1
                tf_seq["last"] = seq
        if hasattr(msg, "markers"):
            for m in msg.markers:
                if m.action == 3:  # DELETEALL carries no pose worth a stamp
                    continue
                t = stamp(m.header)
                monotonic("%s %s/%d" % (topic, m.ns, m.id), t)
                stamps.append(t)
        if stamps:
            lo, hi = min(stamps), max(stamps)
            s["first"] = lo if s["first"] is None else min(s["first"], lo)
            s["last"] = hi if s["last"] is None else max(s["last"], hi)
        if hasattr(msg, "position") and hasattr(msg, "name"):
            key = tuple(msg.position)
            seen = s.setdefault("_seen", set())
            if key not in seen:
                seen.add(key)
                s["distinct"] += 1
            prev = s.get("_prev")
            if prev is not None and prev[0] == key and prev[1] != stamp(msg.header):
                s["repeated"] += 1
            s["_prev"] = (key, stamp(msg.header))
    for s in topics.values():
        s.pop("_seen", None)
        s.pop("_prev", None)
    print(
        json.dumps(
            {
                "topics": topics,
                "nonfinite": nonfinite[:20],
                "backwards": backwards[:20],
                "backwards_count": len(backwards),
                "tf_seq_not_increasing": tf_seq["not_increasing"],
            }
        )
    )


main()
