#!/usr/bin/env bash
# A single-node Slurm cluster on this machine, for running sweeps where no cluster is reachable:
# munged, slurmctld and slurmd (Debian packages munge, slurmctld, slurmd, slurm-client), controller
# and node on localhost, every file under STATE_DIR, run as the calling user.
#
#   scripts/slurm-local.sh start STATE_DIR   # prints `export SLURM_CONF=...` for the caller
#   scripts/slurm-local.sh stop STATE_DIR
#
# Ports: SLURM_LOCAL_PORT (controller, default 16817) and the next one (node), so a real Slurm
# installation on the default ports is left alone.
set -euo pipefail

usage() { echo "usage: $0 start|stop STATE_DIR" >&2; exit 2; }
[ $# -eq 2 ] || usage
action=$1
dir=$(mkdir -p "$2" && cd "$2" && pwd)
conf="$dir/slurm.conf"
socket="$dir/munge.socket"

start() {
  for cmd in munged slurmctld slurmd sinfo sbatch; do
    command -v "$cmd" >/dev/null || {
      echo "$0: $cmd not found; install Debian's munge, slurmctld, slurmd and slurm-client" >&2
      exit 1
    }
  done
  local port=${SLURM_LOCAL_PORT:-16817} user host
  user=$(id -un)
  host=$(hostname -s)
  mkdir -p "$dir/state" "$dir/spool"
  if [ ! -f "$dir/munge.key" ]; then
    (umask 077 && head -c 1024 /dev/urandom > "$dir/munge.key")
  fi
  cat > "$conf" <<CONF
# Written by scripts/slurm-local.sh: a one-node cluster on localhost.
ClusterName=hevmpc-local
SlurmctldHost=$host(127.0.0.1)
SlurmUser=$user
SlurmdUser=$user
SlurmctldPort=$port
SlurmdPort=$((port + 1))
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
# No cgroups: the node may be a container.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
# Job records stay an hour, so a finished array's exit codes can still be read.
MinJobAge=3600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=local Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
  munged --force --key-file="$dir/munge.key" --socket="$socket" --pid-file="$dir/munged.pid" \
    --log-file="$dir/munged.log" --seed-file="$dir/munged.seed"
  SLURM_CONF=$conf slurmctld -f "$conf"
  SLURM_CONF=$conf slurmd -f "$conf"
  for _ in $(seq 1 60); do
    if SLURM_CONF=$conf sinfo -h -o %T 2>/dev/null | grep -qx idle; then
      echo "export SLURM_CONF=$conf"
      return 0
    fi
    sleep 0.5
  done
  echo "$0: the local cluster did not come up; see $dir/slurmctld.log and $dir/slurmd.log" >&2
  tail -n 20 "$dir/slurmctld.log" "$dir/slurmd.log" >&2 || true
  stop
  exit 1
}

stop() {
  for d in slurmd slurmctld munged; do
    if [ -f "$dir/$d.pid" ]; then
      kill "$(cat "$dir/$d.pid")" 2>/dev/null || true
    fi
  done
  for d in slurmd slurmctld munged; do
    for _ in $(seq 1 40); do
      [ -f "$dir/$d.pid" ] && kill -0 "$(cat "$dir/$d.pid")" 2>/dev/null || break
      sleep 0.25
    done
    rm -f "$dir/$d.pid"
  done
}

case $action in
  start) start ;;
  stop) stop ;;
  *) usage ;;
esac
