#!/bin/bash
# Start a throwaway one-node SLURM cluster on this machine for tests: munged (if it is not
# running already), slurmctld and slurmd, all as root, with a minimal configuration
# written to $SLURM_DIR (no systemd, no cgroups, no accounting daemon).
#
#   bash slurm/scripts/slurm-up.sh            # prints: export SLURM_CONF=...
#   eval "$(bash slurm/scripts/slurm-up.sh | tail -n 1)"
#   sbatch ...; squeue; ...
#   bash slurm/scripts/slurm-down.sh
#
# Settings (environment): SLURM_DIR (default /tmp/silcsim-slurm), SLURMCTLD_PORT and
# SLURMD_PORT (default 6817 / 6818; pick others to run beside another cluster),
# SLURM_CPUS (default: all cores), SLURM_PARTITION (default debug).
# Needs: apt-get install -y slurm-wlm munge (slurm/scripts/install-slurm.sh).
set -euo pipefail
D=${SLURM_DIR:-/tmp/silcsim-slurm}
CTLD_PORT=${SLURMCTLD_PORT:-6817}
SLURMD_PORT=${SLURMD_PORT:-6818}
CPUS=${SLURM_CPUS:-$(nproc)}
PARTITION=${SLURM_PARTITION:-debug}
HOST=$(hostname)
here=$(cd "$(dirname "$0")" && pwd)

for b in slurmctld slurmd sinfo munged munge; do
  command -v "$b" >/dev/null || { echo "slurm-up: $b not found (run slurm/scripts/install-slurm.sh)"; exit 3; }
done
[ "$(id -u)" = 0 ] || { echo "slurm-up: must run as root (the daemons run as root here)"; exit 3; }

# a cluster left running in this folder by an earlier slurm-up: stop it first
if [ -s "$D/slurmctld.pid" ] || [ -s "$D/slurmd.pid" ]; then
  SLURM_DIR="$D" bash "$here/slurm-down.sh" >/dev/null || true
fi
rm -rf "$D"
mkdir -p "$D/state" "$D/spool"
# memory the node offers jobs: what the machine has, less 512 MB for the rest
mem_mb=$(awk '/^MemTotal:/ {m = int($2 / 1024) - 512; if (m < 256) m = 256; print m}' /proc/meminfo)

cat > "$D/slurm.conf" <<CONF
# written by slurm/scripts/slurm-up.sh: a one-node test cluster
ClusterName=silcsim-test
SlurmctldHost=${HOST}(127.0.0.1)
SlurmctldPort=${CTLD_PORT}
SlurmdPort=${SLURMD_PORT}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=${D}/jobcomp.log
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
StateSaveLocation=${D}/state
SlurmdSpoolDir=${D}/spool
SlurmctldPidFile=${D}/slurmctld.pid
SlurmdPidFile=${D}/slurmd.pid
SlurmctldLogFile=${D}/slurmctld.log
SlurmdLogFile=${D}/slurmd.log
MaxArraySize=1001
MinJobAge=300
InactiveLimit=0
KillWait=5
NodeName=${HOST} NodeAddr=127.0.0.1 CPUs=${CPUS} RealMemory=${mem_mb} State=UNKNOWN
PartitionName=${PARTITION} Nodes=${HOST} Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$D/slurm.conf"

# munge: reuse a running munged; otherwise make a key if there is none and start one
munged_pid=""
if [ -s /run/munge/munged.pid ] && kill -0 "$(cat /run/munge/munged.pid)" 2>/dev/null; then
  echo "slurm-up: using the running munged (pid $(cat /run/munge/munged.pid))" >&2
else
  install -d -o munge -g munge -m 0755 /run/munge
  install -d -o munge -g munge -m 0700 /var/log/munge /var/lib/munge
  if [ ! -s /etc/munge/munge.key ]; then
    install -d -o munge -g munge -m 0700 /etc/munge
    if command -v mungekey >/dev/null; then
      mungekey --create --force --keyfile /etc/munge/munge.key
    else
      dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
    fi
    chown munge:munge /etc/munge/munge.key
    chmod 0400 /etc/munge/munge.key
  fi
  runuser -u munge -- /usr/sbin/munged --force
  munged_pid=$(cat /run/munge/munged.pid)
  echo "$munged_pid" > "$D/munged.started"     # slurm-down.sh stops only what we started
fi
munge -n | unmunge >/dev/null || { echo "slurm-up: munge does not work"; exit 4; }

slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
for _ in $(seq 1 80); do
  [ "$(sinfo -h -N -o %t 2>/dev/null | head -n 1)" = idle ] && break
  sleep 0.25
done
if ! sinfo -h -N -o %t 2>/dev/null | grep -qx idle; then
  echo "slurm-up: the node did not become idle; last log lines:"
  tail -n 8 "$D/slurmctld.log" "$D/slurmd.log" 2>/dev/null || true
  SLURM_DIR="$D" bash "$here/slurm-down.sh" >/dev/null || true
  exit 5
fi
echo "slurm-up: node $HOST idle (partition $PARTITION, $CPUS CPUs, ${mem_mb} MB; ports" \
     "$CTLD_PORT/$SLURMD_PORT); slurmctld $(cat "$D/slurmctld.pid"), slurmd" \
     "$(cat "$D/slurmd.pid")${munged_pid:+, munged $munged_pid}" >&2
echo "export SLURM_CONF=$SLURM_CONF"
