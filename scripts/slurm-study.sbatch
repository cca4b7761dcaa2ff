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
# number of shards. Build once on the login node first:
#   cargo build --release -p firmware-sim
#SBATCH --job-name=salatr-study
#SBATCH --cpus-per-task=4
#SBATCH --mem=8G
#SBATCH --time=04:00:00
#SBATCH --output=salatr-%A_%a.log
set -euo pipefail
bin="${SALATR_BIN:-$(dirname "$0")/../target/release/firmware-sim}"
if [ "${1:-}" = "--merge" ]; then
  out="$2"
  exec "$bin" merge --out "$out/merged" "$out"/shard-*
fi
study="$1"; out="$2"; shift 2
: "${SLURM_ARRAY_TASK_ID:?run this script as a Slurm job array (sbatch --array=0-N)}"
count="${SLURM_ARRAY_TASK_COUNT:-$(( ${SLURM_ARRAY_TASK_MAX:-0} + 1 ))}"
export RAYON_NUM_THREADS="${SLURM_CPUS_PER_TASK:-1}"
exec "$bin" study "$study" --out "$out/shard-$SLURM_ARRAY_TASK_ID" --shard "$SLURM_ARRAY_TASK_ID/$count" "$@"
