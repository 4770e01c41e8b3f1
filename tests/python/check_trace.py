"""Independent reader check: opens a hevmpc replay trace with the Python `mcap` package (CRC
validation on) and checks topic names, message counts and schema encodings.

usage: python3 check_trace.py TRACE.mcap SEGMENTS
"""
import collections
import json
import sys

from mcap.reader import make_reader

EXPECTED = {"/ehorizon/adasis", "/vehicle/state", "/powertrain", "/ems/plan", "/ems/solver", "/log"}


def main() -> int:
    path, segments = sys.argv[1], int(sys.argv[2])
    counts = collections.Counter()
    encodings = {}
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        for schema, channel, message in reader.iter_messages():
            counts[channel.topic] += 1
            encodings[channel.topic] = (schema.encoding, channel.message_encoding)
            json.loads(message.data)
        summary = reader.get_summary()
        meta = list(reader.iter_metadata())
    missing = EXPECTED - set(counts)
    assert not missing, f"missing topics {missing}"
    for topic in ("/vehicle/state", "/powertrain", "/ems/plan", "/ems/solver"):
        assert counts[topic] == segments, f"{topic}: {counts[topic]} messages, expected {segments}"
    assert counts["/ehorizon/adasis"] > segments, counts["/ehorizon/adasis"]
    for topic, (schema_enc, msg_enc) in encodings.items():
        assert schema_enc == "jsonschema" and msg_enc == "json", (topic, schema_enc, msg_enc)
    assert summary is not None and summary.statistics.message_count == sum(counts.values())
    assert any(m.name == "hevmpc" and "controller" in m.metadata for m in meta), "hevmpc metadata record"
    chunks = summary.chunk_indexes
    assert chunks and all(c.compression == "zstd" for c in chunks), "zstd chunks"
    print(f"ok: {path}: {sum(counts.values())} messages on {len(counts)} topics, CRCs valid")
    return 0


if __name__ == "__main__":
    sys.exit(main())
