#!/usr/bin/env bash
# Starts a single-node Slurm cluster on this machine (root only): munged, slurmctld and
# slurmd from the distribution's packages (installed if missing), no systemd, no cgroups.
# Everything lives in $MAHDRL_SLURM_DIR (default /tmp/mahdrl-slurm); it writes
# $MAHDRL_SLURM_DIR/env, to be sourced: `export SLURM_CONF=…`. Stop it with slurm-down.sh.
set -euo pipefail
if [ "$(id -u)" != 0 ]; then
  echo "slurm-up.sh: needs root" >&2
  exit 1
fi
dir=${MAHDRL_SLURM_DIR:-/tmp/mahdrl-slurm}
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
  || ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get install -y --no-install-recommends slurm-wlm munge >/dev/null \
    || { apt-get update -qq && apt-get install -y --no-install-recommends slurm-wlm munge >/dev/null; }
fi
mkdir -p "$dir/state" "$dir/spool"
host=$(hostname)

# munge: key 600 and socket folder 755, both the munge user's.
if [ ! -s /etc/munge/munge.key ]; then
  mkdir -p /etc/munge
  dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 status=none
fi
chown -R munge:munge /etc/munge
chmod 700 /etc/munge
chmod 600 /etc/munge/munge.key
mkdir -p /run/munge /var/lib/munge /var/log/munge
chown munge:munge /run/munge /var/lib/munge /var/log/munge
chmod 755 /run/munge
if ! { [ -f /run/munge/munged.pid ] && kill -0 "$(cat /run/munge/munged.pid)" 2>/dev/null; }; then
  runuser -u munge -- /usr/sbin/munged
fi

# The node as slurmd sees it (real CPUs and memory).
node=$(slurmd -C | head -n 1)
cat >"$dir/slurm.conf" <<CONF
ClusterName=mahdrl
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=cred_expire=10
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0,bf_interval=2,sched_interval=2
MinJobAge=86400
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
$node State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$dir/slurm.conf"
echo "export SLURM_CONF=$SLURM_CONF" >"$dir/env"
alive() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }
alive "$dir/slurmctld.pid" || /usr/sbin/slurmctld -i
alive "$dir/slurmd.pid" || /usr/sbin/slurmd
for _ in $(seq 1 60); do
  if sinfo -h -o %t 2>/dev/null | grep -qx idle; then
    echo "slurm-up.sh: node $host idle (SLURM_CONF=$SLURM_CONF)"
    exit 0
  fi
  sleep 0.5
done
echo "slurm-up.sh: the node did not come up; see $dir/slurmctld.log and $dir/slurmd.log" >&2
exit 1
