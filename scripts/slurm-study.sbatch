#!/usr/bin/env bash
# Run one of firmware-sim's studies (or an eval) as a Slurm job array, one shard per
# array task, then merge the shards into exactly the report an unsharded run writes.
#
#   sbatch --array=0-31 scripts/slurm-study.sbatch baseline /scratch/$USER/baseline --full
#   # when every task has finished (or chain it with --dependency=afterok:JOBID):
#   sbatch --dependency=afterok:<array job id> scripts/slurm-study.sbatch --merge /scratch/$USER/baseline
#
# Every shard is independent and seeded from the study seed and its own units, so
# the merged results.csv is byte-identical to a single-machine run whatever the
# number of shards. The shards share the packs the study trains through
# OUT/pack-cache (firmware-sim study --pack-cache; pass your own to override): the
# first task trains each set of packs while the tasks that want it at the same time
# wait on the set's lock file, and every other task reads them. (The shard count is
# the array's size: keep one array per study.)
# Build once on the login node first:
#   cargo build --release -p firmware-sim
# The binary: $SALATR_BIN if set (sbatch exports the environment), else
# target/release/firmware-sim under $SALATR_REPO, else under the directory sbatch
# was run from ($SLURM_SUBMIT_DIR: submit from the repository's root). Not $0:
# under Slurm that is slurmd's spooled copy of this script, not the repository.
# scripts/slurm-selftest.sh runs this script on a one-node Slurm on localhost.
#SBATCH --job-name=salatr-study
#SBATCH --cpus-per-task=4
#SBATCH --mem=8G
#SBATCH --time=04:00:00
#SBATCH --output=salatr-%A_%a.log
set -euo pipefail
if [ -n "${SALATR_BIN:-}" ]; then
  bin=$SALATR_BIN
elif [ -n "${SALATR_REPO:-}" ]; then
  bin=$SALATR_REPO/target/release/firmware-sim
elif [ -n "${SLURM_SUBMIT_DIR:-}" ]; then
  bin=$SLURM_SUBMIT_DIR/target/release/firmware-sim
else
  bin=$(dirname "$0")/../target/release/firmware-sim
fi
if [ ! -x "$bin" ]; then
  echo "slurm-study.sbatch: $bin is not an executable (set SALATR_BIN or SALATR_REPO, or submit from the repository root after cargo build --release -p firmware-sim)" >&2
  exit 2
fi
if [ "${1:-}" = "--merge" ]; then
  out="$2"
  exec "$bin" merge --out "$out/merged" "$out"/shard-*
fi
study="$1"; out="$2"; shift 2
: "${SLURM_ARRAY_TASK_ID:?run this script as a Slurm job array (sbatch --array=0-N)}"
count="${SLURM_ARRAY_TASK_COUNT:-$(( ${SLURM_ARRAY_TASK_MAX:-0} + 1 ))}"
export RAYON_NUM_THREADS="${SLURM_CPUS_PER_TASK:-1}"
cache=(--pack-cache "$out/pack-cache")
for a in "$@"; do
  case $a in --pack-cache | --pack-cache=*) cache=() ;; esac
done
exec "$bin" study "$study" --out "$out/shard-$SLURM_ARRAY_TASK_ID" --shard "$SLURM_ARRAY_TASK_ID/$count" "${cache[@]}" "$@"
