#!/usr/bin/env bash
# Fingerprints of replays: the four thesis scenarios × every controller × both vehicle profiles.
# Each line is a SHA-256 of what the controller did (the trace's state, powertrain, plan and solver
# topics without timings, and the summary without latencies), so two builds can be compared:
#   scripts/replay-fingerprints.sh BIN > before.txt; (change, rebuild); ... > after.txt; diff before.txt after.txt
# Usage: scripts/replay-fingerprints.sh [HEVMPC_BINARY] (default target/release/hevmpc)
set -euo pipefail
bin=${1:-target/release/hevmpc}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
here=$(cd "$(dirname "$0")/.." && pwd)
for vehicle in ioniq-hybrid-2020 ioniq-hybrid-2020-thesis; do
  vpath="$here/data/vehicles/$vehicle/vehicle.toml"
  for s in hill valley ascent descent; do
    "$bin" route --scenario "$s" -o "$dir/$s.mcap" > /dev/null
    for c in abc thesis rule-based ecms ecms-adaptive dp; do
      # A generous fixed deadline: the colony stops on its evaluation budget, not on the clock.
      "$bin" replay "$dir/$s.mcap" --controller "$c" --vehicle "$vpath" --soc-init 60 \
        --threads 2 --deadline-ms 60000 -o "$dir/t.mcap" --json "$dir/s.json" > /dev/null
      printf '%s %s %s %s\n' "$vehicle" "$s" "$c" \
        "$(python3 "$here/tests/python/trace_fingerprint.py" "$dir/t.mcap" "$dir/s.json")"
    done
  done
done
