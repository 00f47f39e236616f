#!/bin/bash
# One krbms grid as one MPI job: rank r runs shard r/N and rank 0 writes the
# merged folder, byte-identical to a single process (docs/cluster.md).
#   sbatch --ntasks=16 examples/cluster/grid_mpi.sbatch
# OpenMPI's mpirun starts one rank per Slurm task of the allocation.
#SBATCH --job-name=krbms-grid-mpi
#SBATCH --cpus-per-task=1
#SBATCH --time=02:00:00
set -euo pipefail
KRBMS=${KRBMS:-krbms}
GRID_ARGS=${GRID_ARGS:-"--trials 20"}
OUT=${OUT:-grid}
# shellcheck disable=SC2086
exec mpirun "$KRBMS" grid $GRID_ARGS --threads "${SLURM_CPUS_PER_TASK:-1}" --mpi --out "$OUT"
