#include "krbms/io/fault_toml.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>
#include <toml++/toml.h>

#include "krbms/sim/error.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/validate.hpp"
#include "toml_guard.hpp"

namespace krbms {

namespace {

std::string line_of(const std::string& file, const toml::node& n) {
  return file + ":" + std::to_string(n.source().begin.line);
}

std::string type_name(const toml::node& n) {
  std::ostringstream o;
  o << n.type();
  return o.str();
}

double number(const std::string& file, const toml::node& n, const std::string& key) {
  if (const auto v = toml_number(n, line_of(file, n), key)) return *v;  // integers up to 2^53, exactly
  throw InputError(line_of(file, n) + ": key " + quote_input(key) + " must be a number, got " + type_name(n));
}

std::string string(const std::string& file, const toml::node& n, const std::string& key) {
  if (auto v = n.value<std::string>()) return *v;
  throw InputError(line_of(file, n) + ": key " + quote_input(key) + " must be a string, got " + type_name(n));
}

}  // namespace

FaultPlan parse_fault_plan_toml(const std::string& text, const std::string& file) {
  const toml::table root = parse_guarded_toml(text, file);
  FaultPlan plan;
  for (const auto& [k, node] : root) {
    const std::string key(k.str());
    if (key != "fault") throw InputError(line_of(file, node) + ": unknown key " + quote_input(key) + " (a fault file holds [[fault]] tables)");
    const toml::array* arr = node.as_array();
    if (!arr || !arr->is_array_of_tables())
      throw InputError(line_of(file, node) + ": key 'fault' must be an array of tables ([[fault]])");
    if (arr->size() > kMaxFaultsPerFile)
      throw InputError(line_of(file, node) + ": " + std::to_string(arr->size()) + " faults, at most " +
                       std::to_string(kMaxFaultsPerFile) + " per file");
    std::size_t idx = 0;
    for (const auto& el : *arr) {
      ++idx;
      const toml::table& t = *el.as_table();
      const std::string where = line_of(file, el) + ": fault " + std::to_string(idx);
      const std::string pre = "fault[" + std::to_string(idx) + "].";
      SensorFault f;
      bool have_kind = false, have_channel = false, have_onset = false, have_mag = false, have_rate = false,
           have_ramp = false;
      for (const auto& [kk, v] : t) {
        const std::string sub(kk.str());
        const std::string key = pre + sub;
        if (sub == "kind") {
          f.kind = parse_fault_kind(string(file, v, key), line_of(file, v) + ": " + key);
          have_kind = true;
        } else if (sub == "channel") {
          f.channel = parse_sensor_channel(string(file, v, key), line_of(file, v) + ": " + key);
          have_channel = true;
        } else if (sub == "onset_s") {
          f.onset_s = number(file, v, key);
          have_onset = true;
        } else if (sub == "duration_s") {
          f.duration_s = number(file, v, key);
        } else if (sub == "magnitude") {
          f.magnitude = number(file, v, key);
          if (!std::isfinite(f.magnitude))
            fail_field(line_of(file, v), key, f.magnitude, "must be finite (stuck: omit it to freeze the reading at the onset)");
          have_mag = true;
        } else if (sub == "rate_per_s") {
          f.rate_per_s = number(file, v, key);
          have_rate = true;
        } else if (sub == "ramp_s") {
          f.ramp_s = number(file, v, key);
          have_ramp = true;
        } else {
          throw InputError(line_of(file, v) + ": unknown key " + quote_input(key) +
                           " (keys: kind, channel, onset_s, duration_s, magnitude, rate_per_s, ramp_s)");
        }
      }
      if (!have_kind) throw InputError(where + ": missing key 'kind'");
      if (!have_onset) throw InputError(where + ": missing key 'onset_s'");
      if (!have_channel && f.kind != FaultKind::kFuzz) throw InputError(where + ": missing key 'channel'");
      const bool needs_mag = f.kind == FaultKind::kSpike || f.kind == FaultKind::kOffset || f.kind == FaultKind::kDrift;
      if (needs_mag && !have_mag) throw InputError(where + ": missing key 'magnitude' (a " + to_string(f.kind) + " fault needs it)");
      if (f.kind == FaultKind::kStuck && !have_mag) f.magnitude = std::nan("");  // the reading at the onset
      if ((f.kind == FaultKind::kSpike || f.kind == FaultKind::kFuzz) && !have_rate)
        throw InputError(where + ": missing key 'rate_per_s' (a " + to_string(f.kind) + " fault needs it)");
      if (f.kind == FaultKind::kDrift && !have_ramp) throw InputError(where + ": missing key 'ramp_s' (a drift fault needs it)");
      // Range errors point at the line of the offending key.
      try {
        validate(f, file + ": fault " + std::to_string(idx));
      } catch (const InputError& e) {
        const std::string msg = e.what();
        for (const auto& [kk, v] : t)
          if (msg.find(": " + std::string(kk.str()) + " ") != std::string::npos)
            throw InputError(line_of(file, v) + msg.substr(file.size()));
        throw InputError(where + msg.substr(file.size() + (": fault " + std::to_string(idx)).size()));
      }
      plan.faults.push_back(f);
    }
  }
  if (plan.faults.empty()) throw InputError(file + ": no [[fault]] table");
  return plan;
}

FaultPlan load_fault_plan_toml(const std::string& path) { return parse_fault_plan_toml(read_text_file(path), path); }

SupervisorOverrides parse_supervisor_toml(const std::string& text, const std::string& file) {
  const toml::table root = parse_guarded_toml(text, file);
  SupervisorOverrides o;
  o.source = file;
  std::map<std::string, int> lines;
  SupervisorConfig<double> probe;
  for (const auto& [k, node] : root) {
    const std::string key(k.str());
    double v = 0;
    if (key == "frozen_check") {
      if (!node.is_boolean()) throw InputError(line_of(file, node) + ": key 'frozen_check' must be a boolean, got " + type_name(node));
      v = *node.value<bool>() ? 1.0 : 0.0;
    } else {
      const auto& names = supervisor_field_names();
      if (std::find(names.begin(), names.end(), key) == names.end()) {
        std::string known;
        for (const auto& n : names) known += (known.empty() ? "" : ", ") + n;
        throw InputError(line_of(file, node) + ": unknown key " + quote_input(key) + " (supervisor fields: " + known + ")");
      }
      v = number(file, node, key);
      if (!std::isfinite(v)) fail_field(line_of(file, node), key, v, "must be a finite number");
    }
    set_supervisor_field(probe, key, v, line_of(file, node));
    o.values.emplace_back(key, v);
    lines[key] = static_cast<int>(node.source().begin.line);
  }
  // The ordering of the limits and every range, on the defaults with these values.
  try {
    validate(probe, file);
  } catch (const InputError& e) {
    const std::string msg = e.what();
    for (const auto& [key, v] : o.values)
      if (msg.find(key) != std::string::npos)
        throw InputError(file + ":" + std::to_string(lines[key]) + msg.substr(file.size()));
    throw;
  }
  return o;
}

SupervisorOverrides load_supervisor_toml(const std::string& path) {
  return parse_supervisor_toml(read_text_file(path), path);
}

}  // namespace krbms
