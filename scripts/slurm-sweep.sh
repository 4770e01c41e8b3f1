#!/usr/bin/env bash
# Runs `hevmpc sweep` as a Slurm job array of N_SHARDS parts, waits for it, merges the parts into
# OUT_DIR, and exits non-zero if any part failed (naming it and showing its log).
#
#   scripts/slurm-sweep.sh OUT_DIR N_SHARDS -- <hevmpc sweep options, e.g. --routes data/routes --controller rule-based,abc>
#
# OUT_DIR must be on storage every node sees (docs/scaling.md). Where no Slurm controller answers
# (`sinfo` fails), a single-node cluster is started on this machine for the run
# (scripts/slurm-local.sh) and stopped afterwards.
#
# Environment:
#   HEVMPC              the binary (default: hevmpc on PATH, else target/release/hevmpc)
#   SLURM_SWEEP_CPUS    CPUs per part (default 1); the part runs with as many threads
#   SLURM_SWEEP_TIME    time limit per part (default 02:00:00)
#   SLURM_SWEEP_SBATCH  more sbatch options, e.g. "--partition=long --mem=2G"
#   SLURM_SWEEP_LOCAL   1: always start a local cluster; 0: never (fail without a cluster)
set -euo pipefail

usage() {
  echo "usage: $0 OUT_DIR N_SHARDS -- <hevmpc sweep options>" >&2
  exit 2
}
[ $# -ge 3 ] || usage
out=$1
shards=$2
shift 2
[ "$1" = "--" ] || usage
shift
case $shards in '' | *[!0-9]* | 0) echo "$0: N_SHARDS must be a positive number, not '$shards'" >&2; exit 2 ;; esac
for a in "$@"; do
  case $a in --out | --out=* | --shard | --shard=* | --merge | --threads | --threads=*)
    echo "$0: $a is set by this script (OUT_DIR, N_SHARDS, SLURM_SWEEP_CPUS)" >&2; exit 2 ;;
  esac
done

here=$(cd "$(dirname "$0")/.." && pwd)
bin=${HEVMPC:-$(command -v hevmpc || echo "$here/target/release/hevmpc")}
[ -x "$bin" ] || { echo "$0: no hevmpc binary at $bin (build it, or set HEVMPC)" >&2; exit 1; }
bin=$(cd "$(dirname "$bin")" && pwd)/$(basename "$bin")
mkdir -p "$out"
out=$(cd "$out" && pwd)
cpus=${SLURM_SWEEP_CPUS:-1}
logs="$out/slurm"
mkdir -p "$logs"

local_dir=""
stop_local() {
  if [ -n "$local_dir" ]; then
    "$here/scripts/slurm-local.sh" stop "$local_dir"
    rm -rf "$local_dir"
  fi
}
trap stop_local EXIT
use_local=${SLURM_SWEEP_LOCAL:-auto}
if [ "$use_local" = 1 ] || { [ "$use_local" = auto ] && ! sinfo -h >/dev/null 2>&1; }; then
  [ "$use_local" = 0 ] && { echo "$0: no Slurm cluster answers (sinfo failed)" >&2; exit 1; }
  local_dir=$(mktemp -d "${TMPDIR:-/tmp}/hevmpc-slurm.XXXXXX")
  echo "== no Slurm cluster answers: starting a local one in $local_dir"
  eval "$("$here/scripts/slurm-local.sh" start "$local_dir")"
  export SLURM_CONF
elif ! sinfo -h >/dev/null 2>&1; then
  echo "$0: no Slurm cluster answers (sinfo failed) and SLURM_SWEEP_LOCAL=0" >&2
  exit 1
fi

# The job script: every part runs its shard of the same sweep into the shared OUT_DIR.
job="$logs/sweep.sbatch"
{
  echo "#!/usr/bin/env bash"
  echo "#SBATCH --job-name=hevmpc-sweep"
  echo "#SBATCH --array=1-$shards"
  echo "#SBATCH --cpus-per-task=$cpus"
  echo "#SBATCH --time=${SLURM_SWEEP_TIME:-02:00:00}"
  echo "#SBATCH --output=$logs/part-%a.log"
  echo "set -euo pipefail"
  printf 'exec %q sweep --out %q --shard "${SLURM_ARRAY_TASK_ID}/${SLURM_ARRAY_TASK_COUNT}" --threads "${SLURM_CPUS_PER_TASK:-1}" --quiet' "$bin" "$out"
  printf ' %q' "$@"
  echo
} > "$job"

echo "== sbatch: $shards parts, $cpus CPU(s) each, logs in $logs"
set +e
# shellcheck disable=SC2086 # SLURM_SWEEP_SBATCH is a list of options
jobid=$(sbatch --parsable --wait ${SLURM_SWEEP_SBATCH:-} "$job")
rc=$?
set -e
jobid=${jobid%%;*}
echo "== job $jobid finished (sbatch exit $rc)"

# Every part's state, as the controller recorded it.
failed=()
while read -r task state code; do
  [ -n "$task" ] || continue
  echo "part $task: $state (exit $code)"
  if [ "$state" != COMPLETED ]; then failed+=("$task"); fi
done < <(scontrol show job "$jobid" 2>/dev/null | awk '
  /ArrayTaskId=/ { for (i = 1; i <= NF; i++) if ($i ~ /^ArrayTaskId=/) { split($i, a, "="); t = a[2] } }
  /JobState=/ { for (i = 1; i <= NF; i++) if ($i ~ /^JobState=/) { split($i, a, "="); s = a[2] } }
  /ExitCode=/ { for (i = 1; i <= NF; i++) if ($i ~ /^ExitCode=/) { split($i, a, "="); print t, s, a[2] } }')

if [ "$rc" -ne 0 ] || [ ${#failed[@]} -gt 0 ]; then
  for t in "${failed[@]}"; do
    echo "== part $t failed; the end of $logs/part-$t.log:" >&2
    tail -n 20 "$logs/part-$t.log" >&2 || true
  done
  echo "$0: ${#failed[@]} of $shards parts failed (sbatch exit $rc); rerun: the finished cells are kept" >&2
  exit 1
fi

echo "== merge"
"$bin" sweep --merge --out "$out"
