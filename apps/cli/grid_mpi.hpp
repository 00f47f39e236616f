// krbms grid --mpi: one grid over the ranks of an MPI job (OpenMPI,
// `mpirun -n N krbms grid ... --mpi`). Rank r runs shard r/N; rank 0
// gathers every rank's runs, puts them in the order a single process runs
// them and writes the folder a single run writes: the same bytes.
#pragma once
#include <functional>

#include "krbms/jobs/grid_job.hpp"

namespace krbms::cli {

/// True when this krbms was built with MPI (KRBMS_MPI, CMake).
bool mpi_built();

/// Runs `req` (its shard replaced by rank/size) under MPI_Init/MPI_Finalize.
/// On rank 0 `write` gets the merged result (shard 0/1, every run); other
/// ranks write nothing. Any error on any rank aborts the whole job
/// (MPI_Abort with the CLI's exit code) so no rank waits forever.
/// Throws UsageError when built without MPI.
int run_grid_mpi(GridRequest req, const StageProgress& progress, const std::atomic<bool>* cancel,
                 const std::function<int(const GridResult&)>& write);

}  // namespace krbms::cli
