#!/usr/bin/env bash
# A deckland campaign as a Slurm job array: each array task runs one shard, taking its index
# from SLURM_ARRAY_TASK_ID (with SLURM_ARRAY_TASK_MIN and SLURM_ARRAY_TASK_COUNT), and writes
# it to OUT/shard-<task id>. Merge the shards when the array is done.
#
#   sbatch --array=1-8 campaigns/slurm.sh sea-state-4 runs/ss4      # 8 shards
#   sbatch --wait --array=1-8 ...                                   # or wait for them
#   deckland campaign merge runs/ss4/shard-* --out runs/ss4/merged
#
# Extra arguments go to `deckland campaign` (e.g. --runs 10000 --seed 2). DECKLAND names the
# binary if it is not on the PATH. Each task uses the CPUs Slurm gives it (--cpus-per-task).
#SBATCH --job-name=deckland-campaign
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
campaign=${1:?usage: sbatch --array=1-N campaigns/slurm.sh CAMPAIGN OUT_DIR [campaign flags]}
out=${2:?usage: sbatch --array=1-N campaigns/slurm.sh CAMPAIGN OUT_DIR [campaign flags]}
shift 2
mkdir -p "$out"
exec "${DECKLAND:-deckland}" campaign "$campaign" \
    --jobs "${SLURM_CPUS_PER_TASK:-1}" \
    --out "$out/shard-${SLURM_ARRAY_TASK_ID:?not in a Slurm job array}" "$@"
