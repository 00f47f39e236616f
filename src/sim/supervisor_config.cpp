// Host-side supervisor configuration: field table, validation with named
// fields and values, and the defaults krbms derives per cell and scenario.
#include <algorithm>
#include <cmath>
#include <fmt/format.h>

#include "krbms/sim/error.hpp"
#include "krbms/sim/supervisor_config.hpp"
#include "krbms/sim/validate.hpp"

namespace krbms {

// ------------------------------------------------------------ supervisor --

namespace {

struct DoubleField {
  const char* name;
  double SupervisorConfig<double>::*ptr;
};
constexpr DoubleField kDoubleFields[] = {
    {"v_operating_volt", &SupervisorConfig<double>::v_operating_volt},
    {"v_recommended_volt", &SupervisorConfig<double>::v_recommended_volt},
    {"v_maximum_volt", &SupervisorConfig<double>::v_maximum_volt},
    {"derate_ohm", &SupervisorConfig<double>::derate_ohm},
    {"t_min_charge_c", &SupervisorConfig<double>::t_min_charge_c},
    {"t_max_charge_c", &SupervisorConfig<double>::t_max_charge_c},
    {"v_min_plaus_volt", &SupervisorConfig<double>::v_min_plaus_volt},
    {"v_max_plaus_volt", &SupervisorConfig<double>::v_max_plaus_volt},
    {"i_abs_max_plaus_amp", &SupervisorConfig<double>::i_abs_max_plaus_amp},
    {"t_min_plaus_c", &SupervisorConfig<double>::t_min_plaus_c},
    {"t_max_plaus_c", &SupervisorConfig<double>::t_max_plaus_c},
    {"soc_min_plaus", &SupervisorConfig<double>::soc_min_plaus},
    {"soc_max_plaus", &SupervisorConfig<double>::soc_max_plaus},
    {"r_jump_ohm", &SupervisorConfig<double>::r_jump_ohm},
    {"dv_rate_volt_per_s", &SupervisorConfig<double>::dv_rate_volt_per_s},
    {"dt_rate_k_per_s", &SupervisorConfig<double>::dt_rate_k_per_s},
    {"i_tol_amp", &SupervisorConfig<double>::i_tol_amp},
    {"soc_tol", &SupervisorConfig<double>::soc_tol},
    {"sigma_v_volt", &SupervisorConfig<double>::sigma_v_volt},
    {"sigma_i_amp", &SupervisorConfig<double>::sigma_i_amp},
    {"sigma_t_c", &SupervisorConfig<double>::sigma_t_c},
    {"sigma_soc", &SupervisorConfig<double>::sigma_soc},
    {"noise_k", &SupervisorConfig<double>::noise_k},
    {"model_tol_volt", &SupervisorConfig<double>::model_tol_volt},
    {"model_r_ohm", &SupervisorConfig<double>::model_r_ohm},
};

[[noreturn]] void out_of_order(const std::string& where, const char* a, double va, const char* b, double vb,
                               const std::string& what) {
  throw InputError(fmt::format("{}: {} = {} must be below {} = {} ({})", where, a, format_value(va), b,
                               format_value(vb), what));
}

}  // namespace

const std::vector<std::string>& supervisor_field_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const auto& f : kDoubleFields) v.push_back(f.name);
    v.push_back("debounce");
    v.push_back("model_debounce");
    v.push_back("frozen_check");
    return v;
  }();
  return names;
}

void set_supervisor_field(SupervisorConfig<double>& c, const std::string& name, double value,
                          const std::string& where) {
  for (const auto& f : kDoubleFields)
    if (name == f.name) {
      c.*f.ptr = value;
      return;
    }
  if (name == "debounce" || name == "model_debounce") {
    if (!(value >= 1.0 && value <= 65535.0) || value != std::floor(value))
      fail_field(where, name, value, "must be a whole number of steps in [1, 65535]");
    (name == "debounce" ? c.debounce : c.model_debounce) = static_cast<int>(value);
    return;
  }
  if (name == "frozen_check") {
    if (value != 0.0 && value != 1.0) fail_field(where, name, value, "must be true or false");
    c.frozen_check = value != 0.0;
    return;
  }
  std::string known;
  for (const auto& n : supervisor_field_names()) known += (known.empty() ? "" : ", ") + n;
  throw InputError(where + ": unknown supervisor field '" + name + "' (fields: " + known + ")");
}

void validate(const SupervisorConfig<double>& c, const std::string& where) {
  for (const auto& f : kDoubleFields) require_finite(where, f.name, c.*f.ptr);
  // The graded limits: operating < recommended < maximum (named in the message).
  const char* levels = "voltage levels must be ordered operating < recommended < maximum";
  if (!(c.v_operating_volt < c.v_recommended_volt))
    out_of_order(where, "v_operating_volt", c.v_operating_volt, "v_recommended_volt", c.v_recommended_volt, levels);
  if (!(c.v_recommended_volt < c.v_maximum_volt))
    out_of_order(where, "v_recommended_volt", c.v_recommended_volt, "v_maximum_volt", c.v_maximum_volt, levels);
  if (!(c.v_min_plaus_volt < c.v_operating_volt))
    out_of_order(where, "v_min_plaus_volt", c.v_min_plaus_volt, "v_operating_volt", c.v_operating_volt,
                 "the plausible range must contain the levels");
  if (!(c.v_maximum_volt < c.v_max_plaus_volt))
    out_of_order(where, "v_maximum_volt", c.v_maximum_volt, "v_max_plaus_volt", c.v_max_plaus_volt,
                 "the plausible range must contain the levels");
  if (!(c.t_min_charge_c < c.t_max_charge_c))
    out_of_order(where, "t_min_charge_c", c.t_min_charge_c, "t_max_charge_c", c.t_max_charge_c,
                 "the charge temperature window must not be empty");
  if (!(c.t_min_plaus_c < c.t_min_charge_c))
    out_of_order(where, "t_min_plaus_c", c.t_min_plaus_c, "t_min_charge_c", c.t_min_charge_c,
                 "the plausible range must contain the charge window");
  if (!(c.t_max_charge_c < c.t_max_plaus_c))
    out_of_order(where, "t_max_charge_c", c.t_max_charge_c, "t_max_plaus_c", c.t_max_plaus_c,
                 "the plausible range must contain the charge window");
  if (!(c.soc_min_plaus < 0.0)) fail_field(where, "soc_min_plaus", c.soc_min_plaus, "must be < 0 (noise around empty)");
  if (!(c.soc_max_plaus > 1.0)) fail_field(where, "soc_max_plaus", c.soc_max_plaus, "must be > 1 (noise around full)");
  for (const char* n : {"derate_ohm", "r_jump_ohm", "dv_rate_volt_per_s", "dt_rate_k_per_s", "i_tol_amp", "soc_tol",
                        "model_tol_volt", "i_abs_max_plaus_amp"})
    for (const auto& f : kDoubleFields)
      if (std::string(n) == f.name) require_positive(where, n, c.*f.ptr);
  for (const char* n : {"model_r_ohm", "sigma_v_volt", "sigma_i_amp", "sigma_t_c", "sigma_soc", "noise_k"})
    for (const auto& f : kDoubleFields)
      if (std::string(n) == f.name) require_nonnegative(where, n, c.*f.ptr);
  require_range(where, "debounce", c.debounce, 1, 65535);
  require_range(where, "model_debounce", c.model_debounce, 1, 65535);
  const SupervisorConfigError e = check_supervisor_config(c);
  if (e != SupervisorConfigError::kOk) throw InputError(where + ": " + to_cstring(e));
}

SupervisorConfig<double> default_supervisor_config(const CellParams& cell, const Scenario& s) {
  const SensorNoise n = sensor_noise(s);
  return supervisor_defaults(believed_model(cell, s), charge_context(cell, s), n.scale * n.sigma_v_volt,
                             n.scale * n.sigma_i_amp, n.scale * n.sigma_t_c, n.scale * n.sigma_soc);
}

SupervisorConfig<double> supervisor_config_for(const CellParams& cell, const Scenario& s,
                                               const std::optional<SupervisorOverrides>& ov) {
  SupervisorConfig<double> c = default_supervisor_config(cell, s);
  std::string where = "supervisor for " + cell.name + " " + s.id;
  if (ov) {
    where = ov->source + " (" + cell.name + " " + s.id + ")";
    for (const auto& [k, v] : ov->values) set_supervisor_field(c, k, v, ov->source);
  }
  validate(c, where);
  return c;
}

}  // namespace krbms
