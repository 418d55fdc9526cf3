#!/usr/bin/env bash
# Stops the cluster of slurm-up.sh: cancels every job, waits for an empty queue (a
# `scontrol shutdown` would leave running jobs alive), then kills the daemons by PID.
set -uo pipefail
dir=${MAHDRL_SLURM_DIR:-/tmp/mahdrl-slurm}
export SLURM_CONF="$dir/slurm.conf"
if [ -f "$SLURM_CONF" ] && command -v scancel >/dev/null; then
  scancel --user="$(id -un)" 2>/dev/null || true
  for _ in $(seq 1 60); do
    [ -z "$(squeue -h 2>/dev/null)" ] && break
    sleep 0.5
  done
fi
stop() {
  local pidfile=$1
  [ -f "$pidfile" ] || return 0
  local pid
  pid=$(cat "$pidfile")
  if kill "$pid" 2>/dev/null; then
    for _ in $(seq 1 40); do
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.25
    done
    kill -9 "$pid" 2>/dev/null || true
  fi
  rm -f "$pidfile"
}
stop "$dir/slurmd.pid"
stop "$dir/slurmctld.pid"
stop /run/munge/munged.pid
echo "slurm-down.sh: stopped"
