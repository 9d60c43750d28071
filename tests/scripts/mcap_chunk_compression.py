#!/usr/bin/env python3
"""How much lz4 / zstd would shrink the chunks of an (uncompressed) MCAP file.

Usage: mcap_chunk_compression.py FILE.mcap
Prints one JSON line: chunk count, uncompressed bytes, and for each codec (lz4 frame at the
mcap crate's default level, zstd level 3 = the crate's default) the compressed bytes, the
ratio and the single-thread compression throughput in MB/s on this machine.
"""
import json
import sys
import time

import lz4.frame
import zstandard
from mcap.records import Chunk
from mcap.stream_reader import StreamReader


def main():
    path = sys.argv[1]
    chunks = []
    with open(path, "rb") as f:
        for record in StreamReader(f, emit_chunks=True).records:
            if isinstance(record, Chunk):
                if record.compression != "":
                    raise SystemExit(f"chunk already compressed with {record.compression}")
                chunks.append(record.data)
    raw = sum(len(c) for c in chunks)
    out = {"chunks": len(chunks), "uncompressed_bytes": raw}
    zc = zstandard.ZstdCompressor(level=3)
    for name, compress in (("lz4", lz4.frame.compress), ("zstd", zc.compress)):
        t0 = time.perf_counter()
        size = sum(len(compress(c)) for c in chunks)
        dt = time.perf_counter() - t0
        out[name] = {"bytes": size, "ratio": round(raw / size, 2), "mb_per_s": round(raw / dt / 1e6, 1)}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
