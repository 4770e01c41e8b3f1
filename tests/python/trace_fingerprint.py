"""SHA-256 of what a replay did: trace topics without wall-clock timings, summary without latencies.

Usage: trace_fingerprint.py TRACE.mcap SUMMARY.json  (used by scripts/replay-fingerprints.sh)
"""
import hashlib
import json
import sys

from mcap.reader import make_reader

TOPICS = ("/vehicle/state", "/powertrain", "/ems/plan", "/ems/solver", "/ehorizon/adasis")
TIMINGS = ("solve_time_ms", "deadline_ms", "deadline_missed")
# Summary fields that older builds wrote as fractions, newer ones in % (x * 100.0 is exact), and
# fields newer builds add beside the old ones.
PERCENT = {"soc_start": "soc_start_pct", "soc_end": "soc_end_pct"}
ADDED = ("soc_pct",)


def as_percent(body):
    for old, new in PERCENT.items():
        if old in body:
            body[new] = body.pop(old) * 100.0
    for k in ADDED:
        body.pop(k, None)
    return body


def main(trace, summary):
    h = hashlib.sha256()
    with open(trace, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages():
            if channel.topic not in TOPICS:
                continue
            body = json.loads(message.data)
            for k in TIMINGS:
                body.pop(k, None)
            as_percent(body)
            h.update(channel.topic.encode())
            h.update(message.log_time.to_bytes(8, "little"))
            h.update(json.dumps(body, sort_keys=True).encode())
    with open(summary) as f:
        s = json.load(f)
    for k in ("latency_ms", "deadline_ms", "deadline_misses"):
        s.pop(k, None)
    as_percent(s)
    h.update(json.dumps(s, sort_keys=True).encode())
    print(h.hexdigest()[:16])


if __name__ == "__main__":
    main(*sys.argv[1:3])
