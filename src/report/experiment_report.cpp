#include "krbms/report/experiment_report.hpp"

#include <filesystem>

#include "krbms/io/atomic_file.hpp"
#include "krbms/io/experiment_json.hpp"
#include "krbms/report/experiment_tables.hpp"
#include "krbms/report/grid_report.hpp"
#include "krbms/sim/error.hpp"

namespace krbms {

void write_experiment(const std::string& dir, const ExperimentResult& result, const MpcTuning& tuning) {
  namespace fs = std::filesystem;
  const ExperimentOutput& out = output_of(result);
  check_output_path(dir, "output folder");
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw InputError(dir + ": cannot create output folder (" + ec.message() + ")");
  for (const auto& p : out.parts) {
    const std::string d = p.name.empty() ? dir : dir + "/" + p.name;
    write_grid_outputs(d, grid_config_json(p.grid, tuning), p.grid, p.runs, tuning);
  }
  write_file_atomic(dir + "/" + out.name + ".json", experiment_json_text(result, kGridFormatVersion));
  write_file_atomic(dir + "/table.md", "# " + out.title + "\n\n" + experiment_table_md(result));
}

}  // namespace krbms
