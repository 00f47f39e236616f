#!/bin/bash
# One krbms grid as a Slurm job array: array task i of N runs shard i/N
# (rows of the full grid whose index is i mod N); when every task has ended,
# `krbms merge` writes the folder a single process writes (docs/cluster.md):
#
#   jid=$(sbatch --parsable --array=0-7 examples/cluster/grid_array.sbatch)
#   sbatch --dependency=afterok:$jid --wrap "krbms merge grid_shards/shard_* --out grid"
#
# Settings come from the environment (sbatch --export or exported before):
#   KRBMS      the krbms binary (default: krbms on PATH)
#   GRID_ARGS  the grid's arguments (default: the paper's main grid, 20 trials)
#   OUT        the folder that receives one shard_<i> folder per task
#SBATCH --job-name=krbms-grid
#SBATCH --cpus-per-task=4
#SBATCH --time=02:00:00
set -euo pipefail
KRBMS=${KRBMS:-krbms}
GRID_ARGS=${GRID_ARGS:-"--trials 20"}
OUT=${OUT:-grid_shards}
i=${SLURM_ARRAY_TASK_ID:?run as a Slurm array task (sbatch --array=0-N)}
n=${SLURM_ARRAY_TASK_COUNT:?run as a Slurm array task (sbatch --array=0-N)}
mkdir -p "$OUT"
# shellcheck disable=SC2086  # GRID_ARGS is a list of arguments
exec "$KRBMS" grid $GRID_ARGS --threads "${SLURM_CPUS_PER_TASK:-0}" --shard "$i/$n" --out "$OUT/shard_$i"
