#!/bin/bash
# Install what the local one-node SLURM test cluster needs: Debian's slurm-wlm (slurmctld,
# slurmd, sbatch, squeue, ...) and munge. Called by CI before the tests; safe to re-run.
#
# It never fails its caller: when it cannot install (not root, no apt-get, no network) it
# prints why and exits 0, and the SLURM test (tests/test_campaign_slurm.py) then skips
# with the reason.
set -u
have() { command -v "$1" >/dev/null 2>&1; }
version() { dpkg-query -W -f='${Version}' slurm-client 2>/dev/null || echo "?"; }
if have slurmctld && have slurmd && have sbatch && have squeue && have munged; then
  echo "install-slurm: already installed (slurm $(version))"
  exit 0
fi
if [ "$(id -u)" != 0 ]; then
  echo "install-slurm: SLURM is not installed and this is not root: not installing" \
       "(the SLURM test will skip)"
  exit 0
fi
if ! have apt-get; then
  echo "install-slurm: no apt-get on this system: install slurm-wlm and munge by hand" \
       "(the SLURM test will skip)"
  exit 0
fi
log=${TMPDIR:-/tmp}/silcsim-install-slurm.log
t0=$(date +%s)
export DEBIAN_FRONTEND=noninteractive
if { apt-get update -qq && apt-get install -y -qq --no-install-recommends slurm-wlm munge; } \
     >"$log" 2>&1; then
  echo "install-slurm: installed slurm-wlm and munge in $(( $(date +%s) - t0 )) s" \
       "(slurm $(version))"
else
  echo "install-slurm: apt-get failed (see $log): $(tail -n 3 "$log" | tr '\n' ' ')" \
       "(the SLURM test will skip)"
fi
exit 0
