// Issue 26 item 3: every front end takes cells, scenarios and method
// parameters through the schema. The CLI's commands are walked from its own
// help (`krbms --help` lists them, `krbms <cmd> --help` their flags) and held
// to one rule set; the flags the schema gives are derived from
// schema::fields<T>() and schema::aliases<T>(), never copied. Then the
// commands that used to pick cells and scenarios by hand are run with a
// non-default cell set, scenario set and overrides, against the library and
// against `simulate`.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/scenario.hpp"
#include "krbms/sim/schema.hpp"
#include "cli_fixture.hpp"
#include "temp_dir.hpp"
#include "text_files.hpp"

#ifndef KRBMS_CLI
#error "KRBMS_CLI must be defined as the path of the built krbms binary"
#endif

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using krbms::test::lines_of;
using krbms::test::quote;
using krbms::test::slurp;

/// The CLI under test: KRBMS_CLI, or the binary named by
/// KRBMS_FRONT_ENDS_TEST_CLI (to hold another build, e.g. an older one, to
/// the same rules by hand).
std::string front_cli() {
  const char* other = std::getenv("KRBMS_FRONT_ENDS_TEST_CLI");
  return other && *other ? other : KRBMS_CLI;
}

class FrontEndsTest : public krbms::test::CliFixture {
 protected:
  FrontEndsTest() : CliFixture("krbms_front_ends_test", front_cli()) {}

  json ok_json(const std::string& args) {
    const std::string out = ok(args);
    try {
      return json::parse(out);
    } catch (const std::exception& e) {
      ADD_FAILURE() << "krbms " << args << ": stdout is not JSON: " << e.what() << "\n" << out;
      return json::object();
    }
  }
};

/// What `krbms <cmd> --help` offers: the option names (every spelling) and
/// the positionals with their help text.
struct CommandHelp {
  std::set<std::string> flags;
  std::map<std::string, std::string> positionals;  ///< name -> the rest of its line
  bool has(const std::string& f) const { return flags.count(f) > 0; }
};

/// The words of `s` separated by any of `seps`.
std::vector<std::string> help_words(const std::string& s, const std::string& seps) {
  std::vector<std::string> out;
  std::string w;
  for (const char c : s) {
    if (seps.find(c) != std::string::npos) {
      if (!w.empty()) out.push_back(w);
      w.clear();
    } else {
      w += c;
    }
  }
  if (!w.empty()) out.push_back(w);
  return out;
}

/// CLI11's help: "Positionals:" and "Options:" sections whose entries are
/// lines "  <names> <TYPE ...> <help>"; an option's names are its first word
/// ("-h,--help", "--cell"), comma-separated. Continuation lines start with
/// more spaces and no '-'.
CommandHelp parse_help(const std::string& text) {
  CommandHelp h;
  std::string section;
  for (const std::string& line : lines_of(text)) {
    if (!line.empty() && line[0] != ' ') {
      section = line;
      continue;
    }
    if (line.size() < 3 || line[0] != ' ' || line[1] != ' ' || line[2] == ' ') continue;  // not an entry
    const std::vector<std::string> w = help_words(line, " ");
    if (w.empty()) continue;
    if (section.rfind("Options", 0) == 0) {
      for (const std::string& name : help_words(w[0], ","))
        if (name.rfind("--", 0) == 0) h.flags.insert(name.substr(0, name.find('=')));
    } else if (section.rfind("Positionals", 0) == 0) {
      h.positionals[w[0]] = line;
    }
  }
  return h;
}

/// The subcommands `krbms --help` lists.
std::vector<std::string> subcommands_of(const std::string& text) {
  std::vector<std::string> out;
  bool in = false;
  for (const std::string& line : lines_of(text)) {
    if (!line.empty() && line[0] != ' ') {
      in = line.rfind("Subcommands", 0) == 0;
      continue;
    }
    if (in && line.size() > 2 && line[2] != ' ') out.push_back(help_words(line, " ").front());
  }
  return out;
}

std::string schema_flag_of(const std::string& schema_name) {
  std::string f = "--" + schema_name;
  for (char& c : f)
    if (c == '_') c = '-';
  return f;
}

/// Every flag the schema gives T's fields on the command line, and the flags
/// of its alias table. A scenario's identity (id, name) is not overridden:
/// it enters the trial seeds; a list of numbers (kr_frozen_w2) has no flag.
template <class T>
std::vector<std::string> schema_flags() {
  std::vector<std::string> out;
  for (const auto& f : krbms::schema::fields<T>()) {
    if (f.kind == krbms::schema::Kind::kNumbers) continue;
    if (f.kind == krbms::schema::Kind::kText && (f.name == "id" || f.name == "name" || f.name == "source")) continue;
    out.push_back(schema_flag_of(f.name));
  }
  for (const krbms::schema::Alias& a : krbms::schema::aliases<T>()) out.push_back(schema_flag_of(a.name));
  return out;
}

/// Rule text -> the flags a command lacks.
std::vector<std::string> lacking_flags(const CommandHelp& h, const std::vector<std::string>& need) {
  std::vector<std::string> out;
  for (const auto& f : need)
    if (!h.has(f)) out.push_back(f);
  return out;
}

TEST_F(FrontEndsTest, EveryCommandTakesCellsScenariosAndParametersThroughTheSameSchemaFlags) {
  const std::vector<std::string> commands = subcommands_of(ok("--help"));
  ASSERT_GE(commands.size(), 20u) << "the parser found too few subcommands in krbms --help";
  for (const char* known : {"simulate", "grid", "faults", "fault-run", "firmware-trace", "validate", "cell"})
    ASSERT_NE(std::find(commands.begin(), commands.end(), known), commands.end()) << known;

  const std::vector<std::string> scenario_flags = schema_flags<krbms::Scenario>();
  const std::vector<std::string> method_flags = schema_flags<krbms::MethodParams<double>>();
  ASSERT_GT(scenario_flags.size(), 20u);
  ASSERT_GT(method_flags.size(), 40u);

  std::map<std::string, std::vector<std::string>> failures;  // command -> what it lacks
  std::size_t cell_commands = 0, scenario_commands = 0, campaign_commands = 0;
  for (const std::string& cmd : commands) {
    const CommandHelp h = parse_help(ok(cmd + " --help"));
    ASSERT_TRUE(h.has("--help")) << cmd << ": the help parser found no options";
    auto need = [&](bool when, const std::string& why, const std::vector<std::string>& flags) {
      if (!when) return;
      for (const auto& f : lacking_flags(h, flags)) failures[cmd].push_back(f + " (" + why + ")");
    };
    // A command that takes one cell: --cell, or a positional that is one.
    bool cell_positional = false;
    for (const auto& [name, line] : h.positionals)
      if (line.find("built-in cell") != std::string::npos) cell_positional = true;
    const bool takes_cell = h.has("--cell") || cell_positional;
    need(takes_cell, "takes a cell", {"--cell", "--cell-file", "--cell-set"});
    std::vector<std::string> one_scenario = {"--scenario-file", "--scenario-set"};
    one_scenario.insert(one_scenario.end(), scenario_flags.begin(), scenario_flags.end());
    need(h.has("--scenario"), "takes a scenario", one_scenario);
    need(h.has("--cells"), "takes cells", {"--cell-set"});
    need(h.has("--scenarios"), "takes scenarios", {"--scenario-set"});
    // Any method parameter on the command line: every one, and the older spellings.
    bool any_method_flag = false;
    for (const auto& f : method_flags) any_method_flag = any_method_flag || h.has(f);
    need(any_method_flag, "takes method parameters", method_flags);
    cell_commands += takes_cell;
    scenario_commands += h.has("--scenario");
    campaign_commands += h.has("--cells");
  }
  std::string report;
  for (const auto& [cmd, lacks] : failures) {
    report += "krbms " + cmd + " lacks:";
    for (const auto& l : lacks) report += " " + l;
    report += "\n";
  }
  EXPECT_TRUE(failures.empty()) << report;
  // The walk saw the commands it is about (a parser that found nothing would pass).
  EXPECT_GE(cell_commands, 6u);      // simulate, compare, fault-run, firmware-trace, validate, cell
  EXPECT_GE(scenario_commands, 4u);  // simulate, compare, fault-run, firmware-trace
  EXPECT_GE(campaign_commands, 3u);  // grid, faults, fit-paper
}

// The help parser itself: it must see what a command offers and nothing else.
TEST(FrontEndsHelpParser, ReadsOptionNamesAndPositionalsOfCli11Help) {
  const std::string help =
      "print a cell\nUsage: krbms cell [OPTIONS] [name]\n\nPositionals:\n"
      "  name TEXT                   built-in cell (or --cell)\n\nOptions:\n"
      "  -h,--help                   Print this help message and exit\n"
      "  --horizon-s FLOAT in (0, 2.592e+06]\n"
      "                              override: longest charge; see --not-an-option\n"
      "  --noise-known               a flag (--noise-known=false to clear)\n"
      "  --lambda FLOAT Excludes: --kr-lambda\n";
  const CommandHelp h = parse_help(help);
  EXPECT_EQ(h.flags, (std::set<std::string>{"--help", "--horizon-s", "--noise-known", "--lambda"}));
  EXPECT_EQ(h.positionals.count("name"), 1u);
  EXPECT_EQ(subcommands_of("x\nSubcommands:\n  list     show\n  simulate run one\n                 wrapped\n"),
            (std::vector<std::string>{"list", "simulate"}));
}

// `krbms cell RW9 --cell-set literature --out x.toml` writes the literature
// set's RW9, value for value; --cell and a cell file work as in simulate.
TEST_F(FrontEndsTest, CellWritesACellOfEitherSet) {
  ok("cell RW9 --cell-set literature --out " + quote(file("lit.toml")));
  const krbms::CellParams lit = krbms::load_cell_toml(file("lit.toml"));
  EXPECT_TRUE(krbms::schema::equal(lit, krbms::builtin_cell("RW9", krbms::kLiteratureCellSet)));
  EXPECT_FALSE(krbms::schema::equal(lit, krbms::builtin_cell("RW9", krbms::kPaperFitCellSet)));
  EXPECT_NE(slurp(file("lit.toml")).find("literature cell set"), std::string::npos) << "the file states its set";
  ok("cell --cell RW9 --out " + quote(file("fit.toml")));
  EXPECT_TRUE(krbms::schema::equal(krbms::load_cell_toml(file("fit.toml")), krbms::builtin_cell("RW9")));
  EXPECT_EQ(slurp(file("fit.toml")), krbms::cell_to_toml(krbms::builtin_cell("RW9")));  // the default, as before
  EXPECT_EQ(ok("cell --cell-file " + quote(file("lit.toml"))),
            krbms::cell_to_toml(krbms::builtin_cell("RW9", krbms::kLiteratureCellSet)));
  EXPECT_EQ(cli("cell").code, 2);
  EXPECT_EQ(cli("cell RW9 --cell RW3").code, 2);
  EXPECT_EQ(cli("cell RW9 --cell-set nope").code, 2);
}

// fault-run with a set, a scenario set and overrides is simulate's charge of
// the same flags (no fault, no supervisor), and states its sets.
TEST_F(FrontEndsTest, FaultRunTakesSimulatesSelectionAndTuning) {
  const std::string sel =
      " --cell RW3 --cell-set literature --scenario S5 --scenario-set fixed-window --soh 0.9 --t-amb-c 15 "
      "--horizon-s 900 --mpc-gain 0.3 --trial 1 --method ";
  for (const char* method : {"mpc", "kdo"}) {
    const json fr = ok_json("fault-run --json" + sel + method);
    const json sim = ok_json("simulate --json" + sel + method);
    for (const char* k : {"cell", "scenario", "method", "trial", "seed", "ov_mV", "t80_s", "peak_temp_c", "steps"})
      EXPECT_EQ(fr.at(k), sim.at(k)) << method << " " << k;
    EXPECT_EQ(fr.at("cell_set"), "literature");
    EXPECT_EQ(fr.at("scenario_set"), "fixed-window");
    // The flags matter: the default sets give another charge.
    const json plain = ok_json("fault-run --json --cell RW3 --scenario S5 --horizon-s 900 --trial 1 --method " +
                               std::string(method));
    EXPECT_NE(plain.at("peak_temp_c"), fr.at("peak_temp_c")) << method;
    EXPECT_FALSE(plain.contains("cell_set"));
  }
}

// firmware-trace: the believed model it writes is the library's for the cell
// of the chosen set and the overridden scenario.
TEST_F(FrontEndsTest, FirmwareTraceTakesSimulatesSelection) {
  const std::string out = ok("firmware-trace --cell RW9 --cell-set literature --scenario S3 --mismatch 0.5 "
                             "--horizon-s 300 --method kdo --kdo-margin-v 0.02 --out-dir " + quote(file("fw")));
  krbms::Scenario sc = krbms::builtin_scenario("S3");
  sc.mismatch = 0.5;
  const auto believed = krbms::believed_model(krbms::builtin_cell("RW9", krbms::kLiteratureCellSet), sc);
  std::map<std::string, std::string> params;
  const std::string text = slurp(file("fw/params.txt"));
  for (const std::string& line : lines_of(text)) {
    const auto w = help_words(line, " ");
    if (w.size() == 2) params[w[0]] = w[1];
  }
  EXPECT_EQ(std::strtod(params.at("r0_ohm").c_str(), nullptr), believed.r0_ohm);
  EXPECT_EQ(std::strtod(params.at("q_ah").c_str(), nullptr), believed.q_ah);
  EXPECT_EQ(std::strtod(params.at("kdo_margin_v").c_str(), nullptr), 0.02);
  EXPECT_EQ(lines_of(slurp(file("fw/measurements.csv"))).size(), 301u);  // header + the 300 s window
  EXPECT_NE(text.find("literature cell set"), std::string::npos) << text.substr(0, 200);
  EXPECT_NE(out.find("literature cell set"), std::string::npos) << out;
}

// validate --cell of a set is the twin of that cell: the same as its TOML file.
TEST_F(FrontEndsTest, ValidateTakesTheCellSet) {
  const std::string mat = std::string(KRBMS_SOURCE_DIR) + "/data/nasa/RW26_extract.mat";
  ok("cell RW9 --cell-set literature --out " + quote(file("lit.toml")));
  const json by_set = ok_json("validate " + quote(mat) + " --cell RW9 --cell-set literature --json");
  const json by_file = ok_json("validate " + quote(mat) + " --cell-file " + quote(file("lit.toml")) + " --json");
  const json fitted = ok_json("validate " + quote(mat) + " --cell RW9 --json");
  EXPECT_EQ(by_set.at("rmse_mV"), by_file.at("rmse_mV"));
  EXPECT_NE(by_set.at("rmse_mV"), fitted.at("rmse_mV"));
  EXPECT_EQ(by_set.at("cell_set"), "literature");
  EXPECT_FALSE(by_file.contains("cell_set"));  // a file is its own record
  EXPECT_FALSE(fitted.contains("cell_set"));   // the default set, as before
  EXPECT_EQ(cli("validate " + quote(mat) + " --cell RW9 --cell-file " + quote(file("lit.toml"))).code, 2);
}

// faults: the sets and the overrides reach every charge, faults.json states
// them, and fault-run with the same flags replays a record exactly.
TEST_F(FrontEndsTest, FaultsTakesGridsSelectionAndTheOverrides) {
  ok("faults --quick --quiet --out " + quote(file("f")) +
     " --cells RW3 --cell-set literature --scenarios S1 --scenario-set fixed-window --soh 0.95 --horizon-s 600 "
     "--methods konly,kdo --faults none,v_spike --fuzz-sequences 0 --kdo-margin-v 0.02");
  json faults;
  {
    const std::string text = slurp(file("f/faults.json"));
    faults = json::parse(text);
  }
  const json& cfg = faults.at("config");
  EXPECT_EQ(cfg.at("cell_set"), "literature");
  EXPECT_EQ(cfg.at("scenario_set"), "fixed-window");
  ASSERT_EQ(cfg.at("scenarios").size(), 1u);
  const json& sc = cfg.at("scenarios")[0].at("fields");  // overridden: recorded whole
  EXPECT_EQ(sc.at("soh"), 0.95);
  EXPECT_EQ(sc.at("soc0"), krbms::builtin_scenario("S1", krbms::kFixedWindowScenarioSet).soc0);
  const json& runs = faults.at("runs");
  ASSERT_GE(runs.size(), 4u);
  for (const json& run : runs) {
    if (run.at("supervised").get<bool>()) continue;
    const json one = ok_json("fault-run --json --cell RW3 --cell-set literature --scenario S1 --scenario-set "
                             "fixed-window --soh 0.95 --horizon-s 600 --kdo-margin-v 0.02 --method " +
                             run.at("method").get<std::string>() + " --fault " + run.at("fault").get<std::string>() +
                             " --trial " + std::to_string(run.at("trial").get<std::uint64_t>()));
    for (const auto& [k, v] : run.items()) EXPECT_EQ(one.at(k), v) << run.at("method") << " " << run.at("fault") << " " << k;
  }
  // Without the flags the campaign's cells are the paper-fit ones: another charge.
  const json plain = ok_json("fault-run --json --cell RW3 --scenario S1 --horizon-s 600 --method konly");
  bool differs = false;
  for (const json& run : runs)
    if (run.at("method") == "konly" && run.at("fault") == "none" && !run.at("supervised").get<bool>())
      differs = run.at("peak_temp_c") != plain.at("peak_temp_c");
  EXPECT_TRUE(differs);
}

// tune-ekf runs on the built-in cells and scenarios: of the sets given, named
// in its JSON when they are not the defaults.
TEST_F(FrontEndsTest, TuneEkfTakesTheSets) {
  ok("tune-ekf --quiet --heldout-trials 1 --out " + quote(file("d.json")));
  ok("tune-ekf --quiet --heldout-trials 1 --cell-set literature --scenario-set fixed-window --out " +
     quote(file("l.json")));
  const json d = json::parse(slurp(file("d.json"))), l = json::parse(slurp(file("l.json")));
  EXPECT_FALSE(d.contains("cell_set") || d.contains("scenario_set"));
  EXPECT_EQ(l.at("cell_set"), "literature");
  EXPECT_EQ(l.at("scenario_set"), "fixed-window");
  EXPECT_NE(l.at("cccv_t80_s"), d.at("cccv_t80_s"));  // other cells and scenarios ran
}

// fit-paper takes --cell-set like every command with --cells (the start of
// the fit); refused names are usage errors before any work.
TEST_F(FrontEndsTest, FitPaperTakesTheCellSet) {
  EXPECT_EQ(cli("fit-paper --out " + quote(file("p.toml")) + " --cells RW9 --cell-set nope").code, 2);
  EXPECT_EQ(cli("fit-paper --out " + quote(file("p.toml")) + " --cells RW99 --cell-set paper-fit").code, 2);
}

}  // namespace
