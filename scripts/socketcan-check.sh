#!/usr/bin/env bash
# `hevmpc run --can-if` on a virtual CAN interface, where the kernel offers vcan: canplayer sends
# a replayed drive's bus (without its demand frames), candump records what hevmpc sends, and the
# demand frames must be the replay's. Where vcan is not available it says so and exits 0.
#
#   scripts/socketcan-check.sh HEVMPC_WITH_SOCKETCAN WORK_DIR
set -euo pipefail
bin=$1
work=$2
mkdir -p "$work"
if ! ip link add dev vcan-hevmpc type vcan 2>/dev/null; then
  echo "skipped: this kernel offers no vcan (ip link add … type vcan failed); --can-if is built, not run"
  exit 0
fi
trap 'ip link delete vcan-hevmpc 2>/dev/null || true' EXIT
ip link set up vcan-hevmpc
if ! command -v canplayer >/dev/null || ! command -v candump >/dev/null; then
  apt-get install -y -qq --no-install-recommends can-utils
fi
"$bin" route --scenario hill --section-length 600 -o "$work/hill.mcap" > /dev/null
"$bin" replay "$work/hill.mcap" --seed 3 --can-log "$work/bus.log" > /dev/null
grep -v -E ' 20[01]#' "$work/bus.log" > "$work/in.log"
candump -L vcan-hevmpc,200:7FF > "$work/sent.log" &
dump=$!
"$bin" run --seed 3 --speed-from "$work/hill.mcap" --can-if vcan-hevmpc > "$work/commands.jsonl" 2> "$work/run.err" &
loop=$!
sleep 1
# One segment at a time (-g 20 ms between frames), as a car's bus would bring them.
canplayer -g 20 -I "$work/in.log" vcan-hevmpc=can0
sleep 2
kill "$loop" "$dump" 2>/dev/null || true
wait "$loop" "$dump" 2>/dev/null || true
want=$(grep ' 200#' "$work/bus.log" | awk '{print $3}')
got=$(awk '{print $3}' "$work/sent.log")
if [ "$want" != "$got" ]; then
  echo "SocketCAN: the demand frames hevmpc sent differ from the replay's" >&2
  diff <(echo "$want") <(echo "$got") | head >&2 || true
  exit 1
fi
echo "SocketCAN: $(echo "$got" | wc -l) demand frames on vcan-hevmpc, equal to the replay's"
