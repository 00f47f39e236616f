// TOML cell and scenario files. Errors name the file, the line and the key.
#pragma once
#include <string>

#include "krbms/sim/methods.hpp"
#include "krbms/sim/scenario.hpp"
#include "krbms/sim/cell.hpp"
#include "krbms/sim/limits.hpp"

namespace krbms {

/// Parses a cell from TOML text; `file` names the source in messages.
/// Required: q_fresh_ah, r0_ohm, r1_ohm, c1_farad, r2_ohm, c2_farad and
/// [ocv] soc / v_volt arrays; every other field of CellParams is optional.
/// Unknown keys are rejected (a misspelt key would otherwise be ignored).
CellParams parse_cell_toml(const std::string& text, const std::string& file);
CellParams load_cell_toml(const std::string& path);
/// A cell as TOML that parse_cell_toml reads back exactly (17 significant digits).
std::string cell_to_toml(const CellParams& cell);

/// Parses a scenario: optional `base = "S5"` starts from a built-in; every
/// Scenario field may be given. Validated after parsing.
Scenario parse_scenario_toml(const std::string& text, const std::string& file);
Scenario load_scenario_toml(const std::string& path);
/// A scenario as TOML that parse_scenario_toml reads back exactly (every schema field).
std::string scenario_to_toml(const Scenario& s);

/// Method parameters from TOML: every key is a schema name (kr_lambda,
/// mpc_gain, ...; include/krbms/sim/schema.hpp), applied over `base`, then
/// range-checked. Unknown keys are rejected.
MethodParams<double> parse_method_params_toml(const std::string& text, const std::string& file,
                                              MethodParams<double> base = {});
/// Every method parameter as TOML that parse_method_params_toml reads back exactly.
std::string method_params_to_toml(const MethodParams<double>& p);

/// Reads a whole regular file of at most `max_bytes` (io/atomic_file.hpp
/// read_regular_file); throws InputError "<path>: ..." when it cannot.
std::string read_text_file(const std::string& path, unsigned long long max_bytes = limits::kMaxTomlBytes);

}  // namespace krbms
