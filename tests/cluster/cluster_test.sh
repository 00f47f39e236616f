#!/usr/bin/env bash
# Issue 18, item 7: one grid run past one process gives the bytes of a single
# process run: (a) `mpirun -n 2 krbms grid --mpi`, (b) the Slurm array recipe
# examples/cluster/grid_array.sbatch run as its three array tasks would run it,
# then `krbms merge`. Every output file is compared byte for byte.
# Usage: cluster_test.sh KRBMS SOURCE_DIR mpi|slurm
set -euo pipefail
krbms=$1 src=$2 mode=$3
work=$(mktemp -d "${TMPDIR:-/tmp}/krbms_cluster_XXXXXX")
trap 'rm -rf "$work"' EXIT
# Held-out MPC tuning included (mpc in the methods): every rank must reach the same gain.
args="--cells RW9,RW26 --scenarios S1,S3 --methods cccv,mpc,kr,kdo --trials 3 --heldout-trials 1"
"$krbms" grid $args --threads 1 --out "$work/single" >"$work/single.txt"
case $mode in
  mpi)
    export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1  # CI runs as root
    mpirun --oversubscribe -n 2 "$krbms" grid $args --threads 1 --mpi --out "$work/parallel" >"$work/parallel.txt"
    ;;
  slurm)
    for i in 0 1 2; do
      SLURM_ARRAY_TASK_ID=$i SLURM_ARRAY_TASK_COUNT=3 SLURM_CPUS_PER_TASK=1 KRBMS=$krbms GRID_ARGS="$args" \
        OUT="$work/shards" bash "$src/examples/cluster/grid_array.sbatch" >/dev/null
    done
    [ "$(ls "$work/shards" | wc -l)" -eq 3 ] || { echo "expected 3 shard folders"; exit 1; }
    "$krbms" merge "$work"/shards/shard_* --out "$work/parallel" >"$work/parallel.txt"
    ;;
  *) echo "mode: mpi or slurm"; exit 2 ;;
esac
n=0
for f in "$work"/single/*; do
  cmp "$f" "$work/parallel/$(basename "$f")"
  n=$((n + 1))
done
[ "$n" -ge 6 ] || { echo "only $n output files"; exit 1; }
[ "$(ls "$work/parallel" | wc -l)" -eq "$n" ] || { echo "the $mode run wrote other files"; exit 1; }
cmp "$work/single.txt" "$work/parallel.txt"
grep -q "kdo" "$work/single/runs.csv"
echo "$mode: $n files byte-identical to the single-process run"
