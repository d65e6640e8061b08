#!/usr/bin/env bash
#SBATCH --job-name=sosh-sweep
#SBATCH --array=0-7
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
#SBATCH --output=sosh-sweep-%A-%a.log
#
# A sweep as a Slurm job array: array task I of N runs shard I/N of the (point × trial) work,
# and task 0 submits the merge as a job that starts only once every task has succeeded
# (--dependency=afterok on the whole array). The merged files are bit for bit those of an
# unsharded `cargo xtask sweep FILE --out OUT`.
#
#   cargo build --release -p xtask          # once, on a shared file system
#   SWEEP=configs/sweep_kappa.toml OUT=results/sweep_kappa sbatch scripts/slurm_sweep.sh
#   SWEEP=... OUT=... sbatch --array=0-31 scripts/slurm_sweep.sh     # 32 shards instead of 8
#
# Submit from the repository root (Slurm starts the job in the submission directory).
set -euo pipefail

: "${SWEEP:?set SWEEP to the sweep file}"
: "${OUT:?set OUT to the output folder}"
bin=${XTASK:-target/release/xtask}
shards_dir="${OUT%/}.shards"   # beside OUT, so OUT ends up as an unsharded run writes it
i=$SLURM_ARRAY_TASK_ID
n=$SLURM_ARRAY_TASK_COUNT

if [ "$i" -eq 0 ]; then
  # Shard folders 0..n-1 in order; the merge checks that each shard is there exactly once.
  sbatch --job-name=sosh-sweep-merge \
    --dependency=afterok:"$SLURM_ARRAY_JOB_ID" \
    --cpus-per-task="${SLURM_CPUS_PER_TASK:-2}" \
    --time=00:30:00 \
    --output="sosh-sweep-$SLURM_ARRAY_JOB_ID-merge.log" \
    --wrap="$bin merge --quiet --out $OUT \$(seq -f '$shards_dir/%g' 0 $((n - 1)))"
fi

mkdir -p "$shards_dir"
RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-2} \
  "$bin" sweep "$SWEEP" --quiet --shard "$i/$n" --out "$shards_dir/$i"
