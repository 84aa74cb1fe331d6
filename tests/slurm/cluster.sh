#!/bin/bash
# Starts a one-node Slurm cluster on localhost (munged, slurmctld, slurmd; no cgroups),
# submits examples/sweep.sbatch as a 4-task array, waits, merges, and shuts everything down.
# Needs root and Debian's slurm-wlm and munge (.ci/install-deps installs them).
#   tests/slurm/cluster.sh WORKDIR SIMRUN_BINARY SWEEP_FLAGS...
set -euo pipefail
work=$1
simrun=$2
shift 2
repo=$(cd "$(dirname "$0")/../.." && pwd)
[ "$(id -u)" -eq 0 ] || { echo "the Slurm test needs root (it starts munged and the Slurm daemons)" >&2; exit 1; }
for p in munged slurmctld slurmd sbatch; do
  command -v "$p" >/dev/null || { echo "$p not found: install Debian's slurm-wlm and munge (.ci/install-deps)" >&2; exit 1; }
done
mkdir -p "$work"/{state,spool,log}
conf=$work/slurm.conf
export SLURM_CONF=$conf

# munge: a key owned by munge, a socket dir, the daemon running as munge.
if [ ! -s /etc/munge/munge.key ]; then runuser -u munge -- mungekey --create; fi
install -d -o munge -g munge -m 0755 /run/munge
started_munge=0
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
  runuser -u munge -- /usr/sbin/munged
  started_munge=1
fi

read -r cpus boards sockets cores threads mem < <(slurmd -C | head -n1 |
  sed -E 's/.*CPUs=([0-9]+) Boards=([0-9]+) SocketsPerBoard=([0-9]+) CoresPerSocket=([0-9]+) ThreadsPerCore=([0-9]+) RealMemory=([0-9]+).*/\1 \2 \3 \4 \5 \6/')
cat > "$conf" <<CONF
ClusterName=simrun-test
SlurmctldHost=localhost
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerParameters=batch_sched_delay=0
MinJobAge=4
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
NodeName=localhost CPUs=$cpus Boards=$boards SocketsPerBoard=$sockets CoresPerSocket=$cores ThreadsPerCore=$threads RealMemory=$mem State=UNKNOWN
PartitionName=main Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF

cleanup() {
  scontrol shutdown >/dev/null 2>&1 || true
  for _ in $(seq 50); do [ -e "$work/slurmctld.pid" ] || [ -e "$work/slurmd.pid" ] || break; sleep 0.1; done
  if [ "$started_munge" = 1 ] && [ -e /run/munge/munged.pid ]; then kill "$(cat /run/munge/munged.pid)" 2>/dev/null || true; fi
}
trap cleanup EXIT

slurmctld
slurmd
for _ in $(seq 100); do
  [ "$(sinfo -h -N -o %T 2>/dev/null | head -n1)" = idle ] && break
  sleep 0.2
done
[ "$(sinfo -h -N -o %T | head -n1)" = idle ] || { echo "the Slurm node never became idle" >&2; cat "$work/log/slurmd.log" >&2; exit 1; }

SIMRUN=$simrun sbatch --wait --array=0-3 -o "$work/log/slurm-%A_%a.out" --chdir "$work" \
  "$repo/examples/sweep.sbatch" "$work/sweep" "$@"
"$simrun" sweep merge "$work/sweep"
