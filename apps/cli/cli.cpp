#include "cli.hpp"

#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstdio>

#include "krbms/io/atomic_file.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/limits.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"

namespace krbms::cli {

int run_mapped(const std::function<int()>& fn) {
  const InputScope inputs;  // the command's input files are never overwritten (io/atomic_file.hpp)
  try {
    return fn();
  } catch (const UsageError& e) {
    std::fprintf(stderr, "krbms: %s\n", e.what());
    return static_cast<int>(ExitCode::kUsage);
  } catch (const Cancelled&) {
    std::fprintf(stderr, "krbms: interrupted: nothing written\n");
    return static_cast<int>(ExitCode::kBadInput);
  } catch (const InputError& e) {
    std::fprintf(stderr, "krbms: %s\n", e.what());
    return static_cast<int>(ExitCode::kBadInput);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "krbms: internal error: %s\n", e.what());
    return static_cast<int>(ExitCode::kInternal);
  }
}

CLI::Option* add_scenario_set_option(CLI::App* app, std::string& set) {
  return app
      ->add_option("--scenario-set", set,
                   "built-in scenarios: paper (the paper's protocol: SOC 0.1, CC-CV at the CC target, every other "
                   "controller up to 1.5 C, charge to 80 % SOC; the default) or fixed-window (krbms before it: SOC "
                   "0.2, ceiling = CC target, a fixed 2 h / 3 h / 2 h window); docs/assumptions.md A11")
      ->check(CLI::IsMember(scenario_set_names()));
}

CLI::Option* add_cell_set_option(CLI::App* app, std::string& set) {
  return app
      ->add_option("--cell-set", set,
                   "built-in cells: paper-fit (R0, R1, C1, R2, C2, m*cp fitted to the paper's CC-CV and K-only rows, "
                   "data/paper_fit.toml; the default) or literature (published LCO values alone); "
                   "docs/assumptions.md A40")
      ->check(CLI::IsMember(cell_set_names()));
}

void Selection::add_to(CLI::App* app) {
  app->add_option("--cell", cell, "built-in cell (RW9, RW3, RW20, RW13)");
  app->add_option("--cell-file", cell_file, "cell TOML file (overrides --cell)");
  app->add_option("--scenario", scenario, "built-in scenario (S1, S3, S5)");
  add_scenario_set_option(app, scenario_set);
  add_cell_set_option(app, cell_set);
  app->add_option("--scenario-file", scenario_file, "scenario TOML file (overrides --scenario)");
  overrides.add_to(app, {{"--ambient-c", "t_amb_c", "alias of --t-amb-c"},
                         {"--drift", "r0_drift_frac", "alias of --r0-drift-frac"}});
}

CellParams Selection::load_cell() const {
  return cell_file.empty() ? builtin_cell(cell, cell_set) : load_cell_toml(cell_file);
}

Scenario Selection::load_scenario() const {
  Scenario s = scenario_file.empty() ? builtin_scenario(scenario, scenario_set) : load_scenario_toml(scenario_file);
  overrides.apply(s);
  validate(s, "command line");
  return s;
}

void Tuning::add_to(CLI::App* app) {
  options.add_to(app, {{"--lambda", "kr_lambda", "alias of --kr-lambda"},
                       {"--mpc-rate", "mpc_rate_limit_a_per_s", "alias of --mpc-rate-limit-a-per-s"},
                       {"--cccv-gain", "cccv_gain_a_per_v", "alias of --cccv-gain-a-per-v"},
                       {"--kr-raw-ik", "kr_saturate_ik_first",
                        "K-R: add R to the unsaturated I_K (the other reading of spec 5.4; = --kr-saturate-ik-first=false)",
                        "false"}});
}

Progress progress_bar(const std::string& label) {
  if (!::isatty(STDERR_FILENO)) return {};
  const auto start = std::chrono::steady_clock::now();
  return [label, start](std::size_t done, std::size_t total) {
    const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double rate = el > 0 ? done / el : 0.0;
    const double eta = rate > 0 ? (total - done) / rate : 0.0;
    const int width = 30;
    const int fill = total ? static_cast<int>(width * done / total) : width;
    std::fprintf(stderr, "\r%-10s [%s%s] %zu/%zu  %.0f/s  ETA %.1fs ", label.c_str(), std::string(fill, '#').c_str(),
                 std::string(width - fill, ' ').c_str(), done, total, rate, eta);
    if (done == total) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  };
}

StageProgress progress_bars() {
  return [](const std::string& stage) {
    if (stage == kStageMpcTuning) return progress_bar("MPC tuning");
    if (stage == kStageEkfTuning) return progress_bar("EKF tuning");
    return progress_bar(stage);
  };
}

namespace {

/// Integers in [0, 2^64) written in decimal digits only: "-1", "1e3",
/// "18446744073709551616" and "0x10" are refused.
std::string uint64_error(const std::string& v) {
  if (v.empty() || v.find_first_not_of("0123456789") != std::string::npos)
    return "'" + v + "' is not an integer in [0, 2^64) (decimal digits only)";
  errno = 0;
  (void)std::strtoull(v.c_str(), nullptr, 10);
  if (errno == ERANGE) return "'" + v + "' is not an integer in [0, 2^64): larger than 18446744073709551615";
  return {};
}

/// A value that reads as a non-finite number ("nan", "-inf", "Infinity").
bool non_finite_text(const std::string& v) {
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  return end != v.c_str() && *end == '\0' && !std::isfinite(x);
}

CLI::Validator count_check(std::uint64_t limit, const char* why) {
  return CLI::Validator(
      [limit, why](std::string& v) -> std::string {
        if (std::string e = uint64_error(v); !e.empty()) return e;
        const std::uint64_t n = std::strtoull(v.c_str(), nullptr, 10);
        if (n < 1) return "must be >= 1, not " + v;
        if (n > limit)
          return v + " is more than the limit of " + std::to_string(limit) + " (" + why +
                 "; include/krbms/sim/limits.hpp)";
        return {};
      },
      "1.." + std::to_string(limit), "count_limit");
}

}  // namespace

void harden_options(CLI::App& app) {
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
    harden_options(*sub);
    for (CLI::Option* opt : sub->get_options()) {
      if (opt->get_expected_max() == 0) continue;  // a flag
      auto has = [&](const char* n) { return opt->check_name(n); };
      if (has("--trials")) opt->transform(count_check(limits::kMaxTrials, "trials"));
      if (has("--heldout-trials")) opt->transform(count_check(limits::kMaxHeldoutTrials, "held-out trials"));
      if (has("--seed") || has("--base-seed") || has("--trial"))
        opt->check(CLI::Validator([](std::string& v) { return uint64_error(v); }, "UINT64", "uint64"));
      if (has("--out") || has("--out-dir") || has("--trace") || has("--plot"))
        opt->check(CLI::Validator(
            [](std::string& v) -> std::string {
              try {
                check_output_path(v, "path");
              } catch (const std::exception& e) {
                return e.what();
              }
              return {};
            },
            "PATH", "output_path"));
      // Appended: an option's own check (a schema range) speaks first.
      opt->check(CLI::Validator(
          [](std::string& v) -> std::string {
            if (v.empty()) return "an empty value is not accepted";
            if (non_finite_text(v)) return "'" + v + "': NaN and infinities are not accepted";
            for (const char ch : v)
              if (static_cast<unsigned char>(ch) < 0x20 || ch == 0x7f) return "control characters are not accepted";
            return {};
          },
          "", "hostile"));
    }
  }
}

std::vector<CellParams> builtin_cells() {
  std::vector<CellParams> cells;
  for (const auto& n : builtin_cell_names()) cells.push_back(builtin_cell(n));
  return cells;
}

}  // namespace krbms::cli
