#include "cli.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <exception>
#include <functional>
#include <memory>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <new>

#include "krbms/io/atomic_file.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/limits.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/jobs/parse.hpp"

namespace krbms::cli {

namespace {

// Set by the SIGINT/SIGTERM handler: a lock-free atomic is safe to store from
// a signal handler (C++17 [support.signal]).
std::atomic<bool> g_interrupted{false};
static_assert(std::atomic<bool>::is_always_lock_free, "the signal handler stores to it");
volatile std::sig_atomic_t g_signal = 0;
extern "C" void on_interrupt(int sig) {
  g_signal = sig;
  g_interrupted.store(true);
}

bool g_quiet = false;
bool g_bar_open = false;  // a terminal bar ends without a newline until its stage is done

int interrupted() {
  if (g_bar_open) std::fputc('\n', stderr);
  std::fprintf(stderr, "krbms: interrupted (%s): stopped; no results written, an existing output folder is as it was\n",
               g_signal == SIGTERM ? "SIGTERM" : "SIGINT");
  return kExitInterrupted;
}

}  // namespace

const std::atomic<bool>* catch_interrupts() {
  static const bool installed = [] {
    struct sigaction sa {};
    sa.sa_handler = on_interrupt;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESETHAND | SA_RESTART;  // the second signal takes its default action
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    return true;
  }();
  (void)installed;
  return &g_interrupted;
}

void add_quiet_flag(CLI::App* app) {
  app->add_flag("--quiet", g_quiet, "print no progress on stderr (errors still are)");
}

namespace {
std::vector<std::string> g_long_args;  // the command-line arguments longer than kMaxQuotedChars

/// A path names files whole in messages: at most PATH_MAX (4096) bytes, each
/// component at most NAME_MAX (255). Anything longer is no path.
bool could_be_path(const std::string& a) {
  if (a.size() > 4096) return false;
  std::size_t start = 0;
  for (std::size_t slash; (slash = a.find('/', start)) != std::string::npos; start = slash + 1)
    if (slash - start > 255) return false;
  return a.size() - start <= 255;
}
}  // namespace

void remember_args(int argc, char** argv) {
  g_long_args.clear();
  for (int k = 1; k < argc; ++k)
    if (std::strlen(argv[k]) > kMaxQuotedChars && !could_be_path(argv[k])) g_long_args.emplace_back(argv[k]);
  // Longest first: an argument that holds a shorter one is cut whole.
  std::sort(g_long_args.begin(), g_long_args.end(), [](const std::string& a, const std::string& b) { return a.size() > b.size(); });
}

std::string clip_args(std::string message) {
  for (const std::string& a : g_long_args) {
    const std::string c = clip_input(a);
    for (std::size_t p = 0; (p = message.find(a, p)) != std::string::npos; p += c.size()) message.replace(p, a.size(), c);
  }
  return message;
}

int run_mapped(const std::function<int()>& fn) {
  const InputScope inputs;  // the command's input files are never overwritten (io/atomic_file.hpp)
  std::exception_ptr error;
  try {
    return fn();
  } catch (const Cancelled&) {
    return interrupted();
  } catch (...) {
    if (g_interrupted.load()) return interrupted();  // e.g. gnuplot, killed by the terminal's Ctrl-C too
    error = std::current_exception();
  }
  try {
    std::rethrow_exception(error);
  } catch (const UsageError& e) {
    std::fprintf(stderr, "krbms: %s\n", clip_args(e.what()).c_str());
    return static_cast<int>(ExitCode::kUsage);
  } catch (const InputError& e) {
    std::fprintf(stderr, "krbms: %s\n", clip_args(e.what()).c_str());
    return static_cast<int>(ExitCode::kBadInput);
  } catch (const std::bad_alloc&) {
    // Issue 25 items 4 and 7: every request the limits admit runs in bounded
    // memory or is refused before it starts; what is left is a machine (or
    // ulimit -v, a cgroup) with less memory than that -- every worker thread
    // also reserves a stack and a malloc arena. Exit 3, as a full disk: the
    // request, not krbms.
    std::fputs("krbms: out of memory: this request needs more memory than the process may use (the machine's, or a "
               "limit such as ulimit -v or a cgroup); nothing was written. Ask for less (fewer --threads, trials, "
               "charges or steps) or allow more memory (README \"Limits\")\n",
               stderr);
    return static_cast<int>(ExitCode::kBadInput);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "krbms: internal error: %s\n", clip_args(e.what()).c_str());
    return static_cast<int>(ExitCode::kInternal);
  }
}

std::string method_names_help(bool c_api_only) {
  std::string out;
  for (const MethodInfo& m : methods()) {
    // kr_frozen's weights are trained only inside crosscell (README "Commands",
    // H7); firmware-trace gives it those a K-R charge of the same readings learned.
    if (m.spec->kr_frozen && !c_api_only) continue;
    if (c_api_only && !m.in_core) continue;
    out += (out.empty() ? "" : ", ") + m.name;
    if (m.spec->alias_of) out += std::string(" (= ") + m.spec->alias_of + ")";
    if (m.spec->kr_frozen) out += " (the weights K-R learns on the same readings)";
  }
  return out + " (krbms list describes each)";
}

CLI::Option* add_scenario_set_option(CLI::App* app, std::string& set) {
  return app
      ->add_option("--scenario-set", set,
                   "built-in scenarios: paper (the paper's protocol: SOC 0.1, CC-CV at the CC target, every other "
                   "controller up to 1.5 C, charge to 80 % SOC) or fixed-window (krbms before it: SOC "
                   "0.2, ceiling = CC target, a fixed 2 h / 3 h / 2 h window); docs/assumptions.md A11")
      ->check(CLI::IsMember(scenario_set_names()));
}

CLI::Option* add_cell_set_option(CLI::App* app, std::string& set) {
  return app
      ->add_option("--cell-set", set,
                   "built-in cells: paper-fit (R0, R1, C1, R2, C2, m*cp fitted to the paper's CC-CV and K-only rows, "
                   "data/paper_fit.toml) or literature (published LCO values alone); "
                   "docs/assumptions.md A40")
      ->check(CLI::IsMember(cell_set_names()));
}

namespace {
/// "RW9, RW3, RW20, RW13 of --cell-set; RW26, calibrated from NASA data, in every set".
std::string builtin_cells_help() {
  std::string out;
  for (const auto& n : builtin_cell_names()) out += (out.empty() ? "" : ", ") + n;
  return out + " of --cell-set; " + kRealBuiltinCell + ", calibrated from NASA data, in every set";
}
/// "S1, S3, S5 of --scenario-set" (every set has the same ids).
std::string builtin_scenarios_help() {
  std::string out;
  for (const auto& s : builtin_scenarios()) out += (out.empty() ? "" : ", ") + s.id;
  return out + " of --scenario-set";
}
}  // namespace

void CellChoice::add_to(CLI::App* app, const std::string& file_help) {
  cell_opt_ = app->add_option("--cell", cell, "built-in cell (" + builtin_cells_help() + ")");
  file_opt_ = app->add_option("--cell-file", cell_file, file_help);
  add_cell_set_option(app, cell_set);
}

CellParams CellChoice::load() const { return cell_file.empty() ? builtin_cell(cell, cell_set) : load_cell_toml(cell_file); }

std::string CellChoice::stated_cell_set() const {
  return cell_file.empty() && cell_set != kPaperFitCellSet ? cell_set : std::string();
}

void ScenarioChoice::add_to(CLI::App* app) {
  id_opt_ = app->add_option("--scenario", scenario, "built-in scenario (" + builtin_scenarios_help() + ")");
  add_scenario_set_option(app, scenario_set);
  file_opt_ = app->add_option("--scenario-file", scenario_file, "scenario TOML file (overrides --scenario)");
  overrides.add_to(app);
  app->footer("The scenario field flags (--t-amb-c, --soh, ... the \"override:\" options) default to the chosen "
              "scenario's own values: krbms list shows the built-in scenarios'.");
}

Scenario ScenarioChoice::load() const {
  Scenario s = scenario_file.empty() ? builtin_scenario(scenario, scenario_set) : load_scenario_toml(scenario_file);
  overrides.apply(s);
  validate(s, "command line");
  return s;
}

std::string ScenarioChoice::stated_scenario_set() const {
  return scenario_file.empty() && scenario_set != kPaperScenarioSet ? scenario_set : std::string();
}

void Selection::add_to(CLI::App* app) {
  cell.add_to(app);
  scenario.add_to(app);
}

std::string Selection::ran_text(const SimRequest& req, const std::string& method) const {
  const auto from = [](bool given, const std::string& file, const std::string& set) {
    if (!file.empty()) return "(file " + file + ")";
    return "(" + set + " set" + (given ? ")" : "; the default)");
  };
  const Scenario& sc = req.scenario;
  const CellParams& c = req.cell;
  const std::string cell_from = cell.cell_file.empty() && c.name == kRealBuiltinCell
                                    ? std::string("(calibrated from NASA data; in every set)")
                                    : from(cell.given(), cell.cell_file, cell.cell_set);
  std::string out = "cell " + c.name + " " + cell_from + ", scenario " + sc.id +
                    (sc.name.empty() ? "" : " " + sc.name) + " " +
                    from(scenario.given(), scenario.scenario_file, scenario.scenario_set) + ": SOC0 " +
                    printf_number("%.2f", sc.soc0) + ", ambient " + printf_number("%.1f", sc.t_amb_c) + " C, SOH " +
                    printf_number("%.2f", sc.soh);
  if (!(sc.soh >= c.soh_min && sc.soh <= std::max(c.soh_max, 1.0)))  // run only with soh_extrapolate (validate_pair)
    out += " (outside the cell's measured SOH range " + printf_number("%.2f", c.soh_min) + "-" +
           printf_number("%.2f", std::max(c.soh_max, 1.0)) + ": extrapolated, docs/assumptions.md A43)";
  out += ", mismatch " + printf_number("%.0f", sc.mismatch * 100) + " %";
  if (!method.empty()) out += "; method " + method;
  const std::uint64_t seed = charge_noise_seed(req);
  out += "; sensor-noise seed " + std::to_string(seed) +
         (req.noise_seed ? std::string(" (--seed)")
                         : " (trial " + std::to_string(req.trial) + " of base seed " + std::to_string(req.base_seed) + ")");
  return out;
}

void CampaignSelection::add_to(CLI::App* app, bool with_overrides) {
  cells_given_ = app->add_option("--cells", cells, "built-in cells, comma-separated (default: " + cells + ")");
  app->add_option("--cell-file", cell_files,
                  "cell TOML file (repeatable); replaces the built-in cells unless --cells is given too");
  scenarios_given_ =
      app->add_option("--scenarios", scenarios, "built-in scenarios, comma-separated (default: " + scenarios + ")");
  app->add_option("--scenario-file", scenario_files,
                  "scenario TOML file (repeatable; as simulate --scenario-file); replaces the built-in scenarios "
                  "unless --scenarios is given too");
  add_scenario_set_option(app, scenario_set);
  add_cell_set_option(app, cell_set);
  with_overrides_ = with_overrides;
  if (with_overrides) {
    overrides.add_to(app);
    app->footer("The scenario field flags (--t-amb-c, --soh, ... the \"override of every scenario:\" options) default "
                "to each scenario's own values: krbms list shows the built-in scenarios'.");
  }
}

std::vector<CellParams> CampaignSelection::load_cells() const {
  std::vector<CellParams> out;
  if (uses_builtin_cells())
    for (const auto& c : split_list(cells)) out.push_back(builtin_cell(c, cell_set));
  for (const auto& f : cell_files) out.push_back(load_cell_toml(f));
  return out;
}

std::vector<Scenario> CampaignSelection::load_scenarios() const {
  std::vector<Scenario> out;
  if (uses_builtin_scenarios())
    for (const auto& sc : split_list(scenarios)) out.push_back(builtin_scenario(sc, scenario_set));
  for (const auto& f : scenario_files) {
    Scenario sc = load_scenario_toml(f);
    validate(sc, f);
    out.push_back(sc);
  }
  if (overridden())
    for (Scenario& s : out) {
      overrides.apply(s);
      validate(s, "command line");
    }
  return out;
}

bool CampaignSelection::overridden() const {
  if (!with_overrides_) return false;
  for (const auto& f : schema::fields<Scenario>())
    if (overrides.given(f.name)) return true;
  return false;
}

void Tuning::add_to(CLI::App* app) { options.add_to(app); }

Progress progress_bar(const std::string& label) {
  if (g_quiet) return {};
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  auto seconds = [start] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  if (::isatty(STDERR_FILENO)) {
    return [label, seconds](std::size_t done, std::size_t total) {
      const double el = seconds();
      const double rate = el > 0 ? done / el : 0.0;
      const double eta = rate > 0 ? (total - done) / rate : 0.0;
      const int width = 30;
      const int fill = total ? static_cast<int>(width * done / total) : width;
      std::fprintf(stderr, "\r%-10s [%s%s] %zu/%zu  %.0f/s  ETA %.1fs ", label.c_str(), std::string(fill, '#').c_str(),
                   std::string(width - fill, ' ').c_str(), done, total, rate, eta);
      g_bar_open = done != total;
      if (done == total) std::fprintf(stderr, "\n");
      std::fflush(stderr);
    };
  }
  // Not a terminal (a pipe, a CI log): whole lines, throttled. The state is
  // shared by the copies std::function makes.
  struct Lines {
    double last = -1;  // seconds of the last line; < 0: none yet
    bool ended = false;
  };
  auto st = std::make_shared<Lines>();
  return [label, seconds, st](std::size_t done, std::size_t total) {
    constexpr double kInterval = 5.0;  // at most one line every 5 s while the stage runs
    const double el = seconds();
    const bool end = done >= total;
    if (st->ended || (!end && st->last >= 0 && el - st->last < kInterval)) return;
    const bool first = st->last < 0;
    st->last = el;
    st->ended = end;
    const double pct = total ? 100.0 * static_cast<double>(done) / static_cast<double>(total) : 100.0;
    if (end) {
      std::fprintf(stderr, "krbms: %s %zu/%zu (100 %%), done in %.1f s\n", label.c_str(), done, total, el);
    } else if (first) {  // too early for a rate
      std::fprintf(stderr, "krbms: %s %zu/%zu (%.0f %%), started\n", label.c_str(), done, total, pct);
    } else {
      const double eta = el * static_cast<double>(total - done) / static_cast<double>(done);
      std::fprintf(stderr, "krbms: %s %zu/%zu (%.0f %%), %.1f s elapsed, ETA %.1f s\n", label.c_str(), done, total, pct,
                   el, eta);
    }
    std::fflush(stderr);
  };
}

StageProgress progress_bars() {
  StageProgress bars = [](const std::string& stage) {
    if (stage == kStageMpcTuning) return progress_bar("MPC tuning");
    if (stage == kStageEkfTuning) return progress_bar("EKF tuning");
    return progress_bar(stage);
  };
  return cancellable(std::move(bars), catch_interrupts());
}

namespace {

/// Integers in [0, 2^64) written in decimal digits only: "-1", "1e3",
/// "18446744073709551616" and "0x10" are refused.
std::string uint64_error(const std::string& v) {
  if (v.empty() || v.find_first_not_of("0123456789") != std::string::npos)
    return quote_input(v) + " is not an integer in [0, 2^64) (decimal digits only)";
  errno = 0;
  (void)std::strtoull(v.c_str(), nullptr, 10);
  if (errno == ERANGE) return quote_input(v) + " is not an integer in [0, 2^64): larger than 18446744073709551615";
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
        if (n < 1) return "must be >= 1, not " + clip_input(v);
        if (n > limit)
          return clip_input(v) + " is more than the limit of " + std::to_string(limit) + " (" + why +
                 "; include/krbms/sim/limits.hpp)";
        return {};
      },
      "in [1, " + std::to_string(limit) + "]", "count_limit");
}

/// The option's validators, in its order (CLI11 2.1 offers them by index).
std::vector<CLI::Validator*> validators_of(CLI::Option* opt) {
  std::vector<CLI::Validator*> v;
  for (int k = 0;; ++k) {
    try {
      v.push_back(opt->get_validator(k));
    } catch (const CLI::OptionNotFound&) {
      return v;
    }
  }
}

bool has_validator(CLI::Option* opt, const std::string& name) {
  for (CLI::Validator* v : validators_of(opt))
    if (v->get_name() == name && v->get_active()) return true;
  return false;
}

/// CLI11's PositiveNumber / NonNegativeNumber (a Range up to DBL_MAX, which
/// its message prints in 309 digits) replaced by the same bound, readable:
/// "must be an integer >= 1, not 0".
void replace_cli11_bounds(CLI::Option* opt, bool integer) {
  bool positive = false, nonneg = false;
  for (CLI::Validator* v : validators_of(opt)) {
    // CLI11 2.1 names neither; they describe themselves as "POSITIVE" / "NONNEGATIVE".
    const std::string what = v->get_description();
    if (what != "POSITIVE" && what != "NONNEGATIVE") continue;
    (what == "POSITIVE" ? positive : nonneg) = true;
    v->active(false);
  }
  // Added after the loop: check() may move the validators the pointers point to.
  if ((!positive && !nonneg) || has_validator(opt, "count_limit") || has_validator(opt, "uint64") ||
      has_validator(opt, "between"))
    return;
  const std::string bound = integer ? (positive ? ">= 1" : ">= 0") : (positive ? "> 0" : ">= 0");
  opt->check(CLI::Validator(
      [positive, integer, bound](std::string& s) -> std::string {
        char* end = nullptr;
        const double x = std::strtod(s.c_str(), &end);
        const bool ok = !s.empty() && *end == '\0' && (positive ? x > 0 : x >= 0) &&
                        (!integer || (x == std::floor(x) && s.find_first_not_of("+0123456789") == std::string::npos));
        return ok ? std::string() : std::string("must be ") + (integer ? "an integer " : "a number ") + bound + ", not " + clip_input(s);
      },
      bound, positive ? "positive" : "nonnegative"));
}

/// The type column of the help: "UINT in [1, 10000]", "FLOAT in (0, 1.2]"
/// instead of CLI11's "UINT:1..10000:POSITIVE" and "TEXT:RANGE". The bounds
/// krbms's own validators describe join the type name; other descriptions
/// (a choice's "{a,b}") stay as CLI11 shows them.
void readable_type(CLI::Option* opt) {
  const std::string full = opt->get_type_name();
  std::string type = full.substr(0, full.find(':'));
  const bool own_bounds = has_validator(opt, "between");  // narrower than the count limit: shown alone
  for (CLI::Validator* v : validators_of(opt)) {
    const std::string n = v->get_name();
    if (n == "count_limit" && own_bounds) v->description("");
    if (n != "range" && n != "between" && n != "count_limit" && n != "uint64" && n != "positive" &&
        n != "nonnegative" && n != "output_path")
      continue;
    const std::string d = v->get_description();
    if (!d.empty()) type += " " + d;
    v->description("");
  }
  opt->type_name(type);
}

/// "(default: <value>)" at the end of the help text: the value the option's
/// variable holds before parsing, as CLI11 would write it (a list without its
/// brackets). Nothing when the variable is empty (a file, an override: the
/// text says what applies then) or the text already names its default.
void state_default(CLI::Option* opt) {
  opt->capture_default_str();
  std::string d = opt->get_default_str();
  opt->default_str("");  // in the text, not as CLI11's "TYPE=value"
  if (d.size() >= 2 && d.front() == '[' && d.back() == ']') d = d.substr(1, d.size() - 2);
  const std::string text = opt->get_description();
  if (d.empty() || text.find("default") != std::string::npos) return;
  opt->description(text + " (default: " + d + ")");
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
      // issue 25: every --threads in [0, 1024] (limits::kMaxThreads); faults had its own bound.
      if (has("--threads") && !has_validator(opt, "between")) opt->check(between<unsigned>(0u, static_cast<unsigned>(limits::kMaxThreads)));
      if (has("--seed") || has("--base-seed") || has("--trial"))
        opt->check(CLI::Validator([](std::string& v) { return uint64_error(v); }, "in [0, 2^64)", "uint64"));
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
            "", "output_path"));
      // Appended: an option's own check (a schema range) speaks first.
      opt->check(CLI::Validator(
          [](std::string& v) -> std::string {
            if (v.empty()) return "an empty value is not accepted";
            if (non_finite_text(v)) return quote_input(v) + ": NaN and infinities are not accepted";
            for (const char ch : v)
              if (static_cast<unsigned char>(ch) < 0x20 || ch == 0x7f) return "control characters are not accepted";
            return {};
          },
          "", "hostile"));
      const std::string type = opt->get_type_name();
      replace_cli11_bounds(opt, type.rfind("INT", 0) == 0 || type.rfind("UINT", 0) == 0);
      readable_type(opt);
      state_default(opt);
    }
  }
}

std::vector<CellParams> builtin_cells() {
  std::vector<CellParams> cells;
  for (const auto& n : builtin_cell_names()) cells.push_back(builtin_cell(n));
  return cells;
}

}  // namespace krbms::cli
