"""Prints, for each pkg/Type argument, one JSON line {type, md5, full_text} taken from
Debian's genpy-generated Python classes: the oracle for serocs' build-time genmsg."""
import json
import sys

import roslib.message

for name in sys.argv[1:]:
    cls = roslib.message.get_message_class(name)
    print(json.dumps({"type": name, "md5": cls._md5sum, "full_text": cls._full_text}))
