"""Listens to serocs' LCM telemetry and prints one JSON object of what a lab's LCM code would
trip over. Usage: lcm_check.py URL SECONDS IDLE. Collects for SECONDS after the first message,
or until nothing has arrived for IDLE seconds (a replay that has ended), whichever is first.
Each message is decoded as the serocs type its fingerprint names (lcm-gen's Python classes on
PYTHONPATH); reported per channel: count, the type, tick steps other than +1, utime not
increasing, and the largest |utime - this process's Unix clock at receipt| in seconds; and
every non-finite float of any field. Callbacks only store the bytes (decoding afterwards), so
a slow interpreter does not lose datagrams. Run with the venv python of PyPI lcm."""
import json
import math
import sys
import time

import lcm
import serocs


def classes():
    """Fingerprint -> class of every serocs LCM type."""
    out = {}
    for name in dir(serocs):
        cls = getattr(serocs, name)
        if isinstance(cls, type) and hasattr(cls, "_get_packed_fingerprint"):
            out[cls._get_packed_fingerprint()] = cls
    return out


def walk(value, path, bad):
    if isinstance(value, float):
        if not math.isfinite(value):
            bad.append("%s=%r" % (path, value))
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            walk(v, "%s[%d]" % (path, i), bad)
    elif hasattr(value, "__slots__"):
        for slot in value.__slots__:
            walk(getattr(value, slot), path + "." + slot, bad)


def main():
    url, seconds, idle = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
    got = []
    lc = lcm.LCM(url)
    lc.subscribe("SEROCS_.*", lambda ch, data: got.append((ch, data, time.time())))
    print("ready", flush=True)
    deadline = time.time() + 120
    while not got and time.time() < deadline:
        lc.handle_timeout(100)
    first = time.time()
    last_count, last_change = len(got), time.time()
    while time.time() - first < seconds:
        lc.handle_timeout(50)
        if len(got) != last_count:
            last_count, last_change = len(got), time.time()
        elif time.time() - last_change > idle:
            break

    types = classes()
    channels = {}
    nonfinite = []
    undecodable = []
    for ch, data, received in got:
        c = channels.setdefault(
            ch,
            {
                "count": 0,
                "type": None,
                "tick_steps": [],
                "utime_not_increasing": 0,
                "max_utime_offset_s": 0.0,
                "_tick": None,
                "_utime": None,
            },
        )
        c["count"] += 1
        cls = types.get(data[:8])
        if cls is None:
            undecodable.append(ch)
            continue
        msg = cls.decode(data)
        c["type"] = cls.__name__
        bad = []
        walk(msg, ch, bad)
        nonfinite.extend(bad[:3])
        if hasattr(msg, "tick"):
            if c["_tick"] is not None and msg.tick != c["_tick"] + 1:
                c["tick_steps"].append(msg.tick - c["_tick"])
            c["_tick"] = msg.tick
        if hasattr(msg, "utime"):
            if c["_utime"] is not None and msg.utime <= c["_utime"]:
                c["utime_not_increasing"] += 1
            c["_utime"] = msg.utime
            offset = abs(msg.utime * 1e-6 - received)
            c["max_utime_offset_s"] = max(c["max_utime_offset_s"], offset)
    for c in channels.values():
        c["has_tick"] = c.pop("_tick") is not None
        c["has_utime"] = c.pop("_utime") is not None
        c["tick_steps"] = c["tick_steps"][:20]
    print(
        json.dumps(
            {
                "channels": channels,
                "nonfinite": nonfinite[:20],
                "undecodable": sorted(set(undecodable)),
            }
        ),
        flush=True,
    )


main()
