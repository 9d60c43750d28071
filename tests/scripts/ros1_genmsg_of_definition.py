"""Oracle for the ROS 1 form of serocs' LCM types: reads JSON lines {type, definition} on
stdin (definition = a genmsg full text: the message, then each dependency after 80 `=` and
`MSG: pkg/Type`), parses every section with Debian's genmsg, and prints one JSON line
{type, md5, full_text} per input with genmsg's md5sum and genmsg's own full text."""
import json
import sys

import genmsg
import genmsg.msg_loader as loader

SEP = "=" * 80 + "\n"

for line in sys.stdin:
    item = json.loads(line)
    ctx = loader.MsgContext.create_default()
    sections = item["definition"].split("\n" + SEP)
    for section in sections[1:]:
        head, text = section.split("\n", 1)
        name = head[len("MSG: "):]
        ctx.register(name, loader.load_msg_from_string(ctx, text, name))
    spec = loader.load_msg_from_string(ctx, sections[0], item["type"])
    ctx.register(item["type"], spec)
    loader.load_depends(ctx, spec, {})
    print(json.dumps({"type": item["type"], "md5": genmsg.compute_md5(ctx, spec),
                      "full_text": genmsg.compute_full_text(ctx, spec)}), flush=True)
