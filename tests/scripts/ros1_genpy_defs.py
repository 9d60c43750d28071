"""Prints, for each pkg/Type argument, one JSON line {type, md5, full_text} taken from
Debian's genpy-generated Python classes: the oracle for serocs' build-time genmsg. A service's
`pkg/SrvRequest` and `pkg/SrvResponse` messages are looked up through the service class; a
service (`pkg/Srv`) prints its service md5sum and an empty full_text."""
import json
import sys

import roslib.message

for name in sys.argv[1:]:
    cls = roslib.message.get_message_class(name)
    if cls is None:
        for suffix, attr in (("Request", "_request_class"), ("Response", "_response_class")):
            srv = roslib.message.get_service_class(name[: -len(suffix)]) if name.endswith(suffix) else None
            if srv is not None:
                cls = getattr(srv, attr)
                break
    if cls is None:
        srv = roslib.message.get_service_class(name)
        print(json.dumps({"type": name, "md5": srv._md5sum, "full_text": ""}))
        continue
    print(json.dumps({"type": name, "md5": cls._md5sum, "full_text": cls._full_text}))
