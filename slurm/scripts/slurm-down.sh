#!/bin/bash
# Stop the cluster slurm/scripts/slurm-up.sh started in $SLURM_DIR (default
# /tmp/silcsim-slurm): slurmd and slurmctld by the PIDs in their pid files, and munged
# only if slurm-up started it. Other processes are left alone.
D=${SLURM_DIR:-/tmp/silcsim-slurm}
pids=""
for f in "$D/slurmd.pid" "$D/slurmctld.pid" "$D/munged.started"; do
  if [ -s "$f" ]; then
    p=$(cat "$f")
    if kill "$p" 2>/dev/null; then pids="$pids $p"; fi
  fi
done
for _ in $(seq 1 40); do
  alive=""
  for p in $pids; do
    if [ -r "/proc/$p/stat" ] && [ "$(awk '{print $3}' "/proc/$p/stat")" != Z ]; then alive=1; fi
  done
  [ -z "$alive" ] && break
  sleep 0.25
done
rm -f "$D/munged.started" "$D/slurmd.pid" "$D/slurmctld.pid"
echo "slurm-down: stopped${pids:- nothing}"
