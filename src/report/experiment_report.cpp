#include "krbms/report/experiment_report.hpp"

#include <filesystem>

#include "krbms/io/atomic_file.hpp"
#include "krbms/io/experiment_json.hpp"
#include "krbms/report/experiment_tables.hpp"
#include "krbms/report/grid_report.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/text.hpp"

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
  if (const auto* rob = std::get_if<RobustnessResult>(&result)) write_file_atomic(dir + "/robustness.csv", robustness_csv(*rob));
}

std::string robustness_csv(const RobustnessResult& r) {
  std::string s = "cell,scenario,mismatch,method,trials,mean_ov_mV,p95_ov_mV,t80_s,t80_over_oracle,goal_met,"
                  "ov_diff_vs_recommended_mV,ov_p_vs_recommended,t80_diff_vs_recommended_s,t80_p_vs_recommended\n";
  for (const auto& row : r.rows)
    s += csv_text(row.cell) + "," + csv_text(row.scenario) + "," + csv_text(row.mismatch) + "," + csv_text(row.method) +
         "," + std::to_string(row.trials) + "," + csv_number(row.mean_ov_mV) + "," + csv_number(row.p95_ov_mV) + "," +
         csv_number(row.t80_s) + "," + csv_number(row.t80_over_oracle) + "," + (row.goal_met ? "1" : "0") + "," +
         csv_number(row.ov_diff_vs_recommended_mV) + "," + csv_number(row.ov_p_vs_recommended) + "," + csv_number(row.t80_diff_vs_recommended_s) +
         "," + csv_number(row.t80_p_vs_recommended) + "\n";
  return s;
}

}  // namespace krbms
