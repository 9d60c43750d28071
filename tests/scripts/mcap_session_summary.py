#!/usr/bin/env python3
"""Summary of a `serocs run` MCAP for tests/tests/run_e2e.rs, read by an independent reader.

Checks the CRCs of every record (Foxglove's `mcap`), decodes every message with
`mcap-ros1-support`, and prints one small JSON document on stdout:

  {"topics": {topic: messages}, "joint_names": [...], "fault_actives": [distinct values of
   the "active" key of the "serocs: faults" status in /diagnostics]}

(mcap_validate.py prints every message; for a whole session that is tens of megabytes.)
"""
import json
import sys

from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros1.decoder import DecoderFactory

path = sys.argv[1]
with open(path, "rb") as f:
    for _ in StreamReader(f, validate_crcs=True).records:
        pass
topics, actives, names = {}, set(), None
with open(path, "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    if reader.get_summary() is None:
        raise SystemExit("no summary section: the file was not finished")
    for _schema, channel, _message, decoded in reader.iter_decoded_messages(log_time_order=False):
        topics[channel.topic] = topics.get(channel.topic, 0) + 1
        if channel.topic == "/diagnostics":
            for status in decoded.status:
                if status.name == "serocs: faults":
                    actives.update(kv.value for kv in status.values if kv.key == "active")
        elif channel.topic == "/joint_states" and names is None:
            names = list(decoded.name)
print(json.dumps({"topics": topics, "joint_names": names, "fault_actives": sorted(actives)}))
