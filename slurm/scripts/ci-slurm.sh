#!/bin/bash
# End-to-end check of the SLURM path on this machine, outside pytest: install slurm-wlm +
# munge if needed, start a one-node cluster, `silcsim submit` a 3-job quick campaign, wait
# for the array, check every job's summary.parquet, stop the cluster.
#
#   bash slurm/scripts/ci-slurm.sh
#
# Exit 0: all jobs done through SLURM. Exit 1: a job or the submission failed. If the
# scheduler cannot be installed or started here it prints "SKIPPED: <reason>" and exits 0
# (SILCSIM_SLURM_REQUIRED=1 makes that an error). The same path is tested by
# tests/test_campaign_slurm.py.
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PYTHON:-python3}
skip() {
  echo "ci-slurm: SKIPPED: $*"
  if [ "${SILCSIM_SLURM_REQUIRED:-0}" = 1 ]; then exit 1; fi
  exit 0
}
bash slurm/scripts/install-slurm.sh
command -v slurmctld >/dev/null || skip "slurm-wlm is not installed"
work=$(mktemp -d "${TMPDIR:-/tmp}/silcsim-ci-slurm.XXXXXX")
export SLURM_DIR="$work/cluster"
export SLURMCTLD_PORT=${SLURMCTLD_PORT:-16817} SLURMD_PORT=${SLURMD_PORT:-16818}
if ! up=$(bash slurm/scripts/slurm-up.sh 2>&1); then
  skip "the local SLURM could not start: $(echo "$up" | tail -n 4 | tr '\n' ' ')"
fi
trap 'bash slurm/scripts/slurm-down.sh >/dev/null 2>&1 || true' EXIT
echo "$up" | head -n 1
export SLURM_CONF="$SLURM_DIR/slurm.conf"

cat > "$work/campaign.yaml" <<YAML
name: ci-slurm
base: $PWD/configs/demo.yaml
set: {run.stop: fixed, run.duration: 0.03 ms}
grid: {specimen.seed: [1, 2, 3]}
output: $work/results
slurm: {time: "00:10:00", cpus_per_task: 1, mem: 1G, max_parallel: 2}
YAML
"$PY" -m silcsim.cli submit "$work/campaign.yaml" | tee "$work/submit.txt"
jid=$(grep -o 'SLURM array [0-9]*' "$work/submit.txt" | awk '{print $3}')
[ -n "$jid" ] || { echo "ci-slurm: FAILED: no SLURM job id from silcsim submit"; exit 1; }
for _ in $(seq 1 600); do
  [ -z "$(squeue -h -j "$jid" 2>/dev/null)" ] && break
  sleep 0.5
done
"$PY" -m silcsim.cli status "$work/results"
n=$(find "$work/results/jobs" -name summary.parquet | wc -l)
if [ "$n" != 3 ]; then
  echo "ci-slurm: FAILED: $n of 3 jobs done; SLURM logs:"
  cat "$work/results/slurm/logs/"* 2>/dev/null || true
  exit 1
fi
echo "ci-slurm: OK: 3 of 3 jobs done through SLURM array $jid"
rm -rf "$work"
