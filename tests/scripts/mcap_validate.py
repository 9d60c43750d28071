#!/usr/bin/env python3
"""Independent MCAP oracle for the serocs recorder tests.

Reads FILE with Foxglove's Python `mcap` library and decodes every message with
`mcap-ros1-support` (genpy generated from the ros1msg schema in the file), then prints one JSON
document on stdout:

  {"profile", "library", "statistics": {...} | null, "schemas": [...], "channels": [...],
   "messages": [{"topic", "schema", "log_time", "publish_time", "sequence", "decoded"}],
   "error": null | "<why reading stopped>"}

Non-finite floats (JSON has none) are given as the strings "inf", "-inf" and "nan".

Modes:
  (default)     a finished file: CRCs of every chunk and section are checked, the summary and
                footer must be present, and every message must decode. Any failure exits 1.
  --truncated   a file cut short by a crash: records are streamed in file order until the
                first unreadable one; what was read must decode. Where reading stopped is
                reported in "error" (exit 0).
"""
import json
import math
import sys

from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_ros1.decoder import DecoderFactory


def plain(value):
    """A decoded genpy message as JSON-friendly data."""
    if hasattr(value, "__slots__") and hasattr(value, "_slot_types"):
        return {slot: plain(getattr(value, slot)) for slot in value.__slots__}
    if hasattr(value, "secs") and hasattr(value, "nsecs"):
        return {"secs": value.secs, "nsecs": value.nsecs}
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)  # "inf", "-inf", "nan": JSON has no such numbers
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def describe(schemas, channels):
    return (
        [{"id": s.id, "name": s.name, "encoding": s.encoding, "data": s.data.decode()}
         for s in schemas.values()],
        [{"id": c.id, "topic": c.topic, "schema_id": c.schema_id,
          "message_encoding": c.message_encoding, "metadata": dict(c.metadata)}
         for c in channels.values()],
    )


def read_finished(path):
    with open(path, "rb") as f:
        # Pass 1: every record, CRCs validated (chunks, data section, summary).
        for _ in StreamReader(f, validate_crcs=True).records:
            pass
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        if summary is None:
            raise SystemExit("no summary section: the file was not finished")
        messages = []
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            messages.append({
                "topic": channel.topic, "schema": schema.name, "log_time": message.log_time,
                "publish_time": message.publish_time, "sequence": message.sequence,
                "decoded": plain(decoded),
            })
        stats = summary.statistics
        schemas, channels = describe(summary.schemas, summary.channels)
        return {
            "profile": header.profile, "library": header.library,
            "statistics": None if stats is None else {
                "message_count": stats.message_count,
                "schema_count": stats.schema_count,
                "channel_count": stats.channel_count,
                "chunk_count": stats.chunk_count,
                "channel_message_counts": {str(k): v for k, v in stats.channel_message_counts.items()},
            },
            "chunk_compression": sorted({c.compression for c in summary.chunk_indexes}),
            "schemas": schemas, "channels": channels, "messages": messages, "error": None,
        }


def read_truncated(path):
    factory = DecoderFactory()
    schemas, channels, messages, error = {}, {}, [], None
    profile = library = None
    with open(path, "rb") as f:
        records = StreamReader(f, skip_magic=False, validate_crcs=True).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except Exception as e:  # where the crash cut the file
                error = f"{type(e).__name__}: {e}"
                break
            if hasattr(record, "profile"):
                profile, library = record.profile, record.library
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels[record.channel_id]
                schema = schemas[channel.schema_id]
                decoder = factory.decoder_for(channel.message_encoding, schema)
                messages.append({
                    "topic": channel.topic, "schema": schema.name, "log_time": record.log_time,
                    "publish_time": record.publish_time, "sequence": record.sequence,
                    "decoded": plain(decoder(record.data)),
                })
    s, c = describe(schemas, channels)
    return {"profile": profile, "library": library, "statistics": None, "schemas": s,
            "channels": c, "messages": messages, "error": error}


def main():
    args = sys.argv[1:]
    truncated = "--truncated" in args
    paths = [a for a in args if not a.startswith("--")]
    if len(paths) != 1:
        raise SystemExit(__doc__)
    result = read_truncated(paths[0]) if truncated else read_finished(paths[0])
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
