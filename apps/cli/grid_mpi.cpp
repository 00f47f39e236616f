#include "grid_mpi.hpp"

#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include "krbms/io/grid_json.hpp"
#include "krbms/sim/error.hpp"

#ifdef KRBMS_HAVE_MPI
#include <mpi.h>
#endif

namespace krbms::cli {

#ifndef KRBMS_HAVE_MPI

bool mpi_built() { return false; }

int run_grid_mpi(GridRequest, const StageProgress&, const std::atomic<bool>*, const std::function<int(const GridResult&)>&) {
  throw UsageError("--mpi: this krbms was built without MPI (install libopenmpi-dev and reconfigure with -DKRBMS_MPI=ON; "
                   "or run shards with --shard i/N and krbms merge, docs/cluster.md)");
}

#else

bool mpi_built() { return true; }

namespace {

/// A rank's runs as text: the JSON that grid.json and krbms merge use (exact numbers).
std::string pack(const std::vector<RunRecord>& runs) {
  nlohmann::json a = nlohmann::json::array();
  for (const RunRecord& r : runs) a.push_back(run_json(r));
  return a.dump();
}

/// Every rank's text at rank 0 (MPI_Gather of the lengths, MPI_Gatherv of the bytes).
std::vector<std::string> gather(const std::string& mine, int rank, int size) {
  const int n = static_cast<int>(mine.size());
  std::vector<int> counts(rank == 0 ? size : 0), offsets(rank == 0 ? size : 0);
  MPI_Gather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
  std::vector<char> all;
  if (rank == 0) {
    long long total = 0;
    for (int r = 0; r < size; ++r) {
      offsets[r] = static_cast<int>(total);
      total += counts[r];
    }
    if (total > 0x7fffffffLL) throw InputError("--mpi: the gathered runs exceed 2 GiB; use --shard and krbms merge");
    all.resize(static_cast<std::size_t>(total));
  }
  MPI_Gatherv(mine.data(), n, MPI_CHAR, all.data(), counts.data(), offsets.data(), MPI_CHAR, 0, MPI_COMM_WORLD);
  std::vector<std::string> out;
  for (int r = 0; rank == 0 && r < size; ++r) out.emplace_back(all.data() + offsets[r], static_cast<std::size_t>(counts[r]));
  return out;
}

/// The runs of every shard in the order one process runs them: shard r holds
/// the tasks whose full index is r mod N, in order (study/grid.cpp grid_tasks).
std::vector<RunRecord> interleave(const GridConfig& cfg, const std::vector<std::string>& texts) {
  std::vector<std::vector<RunRecord>> shard(texts.size());
  for (std::size_t r = 0; r < texts.size(); ++r)
    for (const auto& j : nlohmann::json::parse(texts[r]))
      shard[r].push_back(run_from_json(j, "--mpi rank " + std::to_string(r)));
  std::vector<std::size_t> next(texts.size(), 0);
  std::vector<RunRecord> runs;
  GridConfig full = cfg;
  full.shard_index = 0;
  full.shard_count = 1;
  for (const GridTask& t : grid_tasks(full, false)) {
    const std::size_t r = t.index % texts.size();
    if (next[r] >= shard[r].size()) throw InputError("--mpi: rank " + std::to_string(r) + " sent too few runs");
    runs.push_back(shard[r][next[r]++]);
  }
  for (std::size_t r = 0; r < texts.size(); ++r)
    if (next[r] != shard[r].size()) throw InputError("--mpi: rank " + std::to_string(r) + " sent too many runs");
  return runs;
}

}  // namespace

int run_grid_mpi(GridRequest req, const StageProgress& progress, const std::atomic<bool>* cancel,
                 const std::function<int(const GridResult&)>& write) {
  if (req.shard.count != 1) throw UsageError("--mpi and --shard: the ranks are the shards; give one of them");
  MPI_Init(nullptr, nullptr);
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  int code = 0;
  try {
    req.shard = {static_cast<std::size_t>(rank), static_cast<std::size_t>(size)};
    // Every rank tunes the MPC by the same deterministic rule (same seeds, same result), so none waits on another.
    // Rank 0 shows progress; every rank stops on a signal (mpirun forwards SIGINT and SIGTERM to each).
    GridResult mine = run_grid_job(req, rank == 0 ? progress : cancellable(StageProgress{}, cancel), cancel);
    const std::vector<std::string> texts = gather(pack(mine.runs), rank, size);
    if (rank == 0) {
      GridResult merged = std::move(mine);
      merged.runs = interleave(merged.config, texts);
      merged.config.shard_index = 0;
      merged.config.shard_count = 1;
      code = write(merged);
    }
  } catch (const std::exception& e) {
    // Printed as the CLI prints it, then every rank stops: a rank blocked in a collective would wait forever.
    const bool usage = dynamic_cast<const UsageError*>(&e) != nullptr;
    const bool cancelled = dynamic_cast<const Cancelled*>(&e) != nullptr;
    const bool input = dynamic_cast<const InputError*>(&e) != nullptr;
    std::fprintf(stderr, "krbms: rank %d: %s%s\n", rank, usage || input ? "" : "internal error: ", e.what());
    std::fflush(stderr);
    MPI_Abort(MPI_COMM_WORLD, cancelled ? 130 : usage ? 2 : input ? 3 : 1);
  }
  MPI_Finalize();
  return code;
}

#endif

}  // namespace krbms::cli
