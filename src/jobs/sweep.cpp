#include "krbms/jobs/sweep.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <variant>

#include "krbms/jobs/parse.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/schema.hpp"
#include "krbms/sim/text.hpp"

namespace krbms {

namespace {

bool swept_field(const schema::FieldInfo& f) {
  return f.name != "id" && f.name != "name" && f.kind != schema::Kind::kNumbers;
}

const schema::FieldInfo* scenario_field(const std::string& name) {
  for (const auto& f : schema::fields<Scenario>())
    if (f.name == name && swept_field(f)) return &f;
  return nullptr;
}

/// The level `text` of field `f` as a schema value; UsageError "<what> <field>=<text>: ..." otherwise.
schema::Value level_value(const schema::FieldInfo& f, const std::string& text, const std::string& what) {
  const std::string at = what + " " + f.name + "=" + quote_input(text) + ": ";
  auto range = [&](double v) {
    if (!f.range.contains(v))
      throw UsageError(at + "outside the field's range " + schema::range_text(f.range, [](double b) { return format_value(b); }));
  };
  switch (f.kind) {
    case schema::Kind::kNumber: {
      char* end = nullptr;
      errno = 0;
      const double v = std::strtod(text.c_str(), &end);
      if (text.empty() || *end != '\0' || errno == ERANGE || !std::isfinite(v)) throw UsageError(at + "not a finite number");
      range(v);
      return v;
    }
    case schema::Kind::kInteger: {
      if (text.empty() || text.find_first_not_of("0123456789") != std::string::npos)
        throw UsageError(at + "not a non-negative integer");
      errno = 0;
      const unsigned long long v = std::strtoull(text.c_str(), nullptr, 10);
      if (errno == ERANGE) throw UsageError(at + "too large");
      range(static_cast<double>(v));
      return static_cast<std::int64_t>(v);
    }
    case schema::Kind::kFlag:
      if (text == "true") return true;
      if (text == "false") return false;
      throw UsageError(at + "must be true or false");
    case schema::Kind::kChoice:
      if (std::find(f.choices.begin(), f.choices.end(), text) == f.choices.end()) {
        std::string known;
        for (const auto& c : f.choices) known += (known.empty() ? "" : ", ") + c;
        throw UsageError(at + "not one of " + known);
      }
      return text;
    case schema::Kind::kText:
      return text;
    case schema::Kind::kNumbers:
      break;
  }
  throw UsageError(at + "this field cannot be swept");
}

}  // namespace

ScenarioSweep parse_sweep(const std::string& text, const std::string& what) {
  const std::size_t eq = text.find('=');
  if (eq == std::string::npos || eq == 0)
    throw UsageError(what + " " + quote_input(text) + ": write FIELD=v1,v2,... (e.g. t_amb_c=0,5,10)");
  ScenarioSweep s;
  s.field = text.substr(0, eq);
  std::replace(s.field.begin(), s.field.end(), '-', '_');  // the flag's spelling works too (t-amb-c)
  if (!scenario_field(s.field)) {
    std::string known;
    for (const auto& f : schema::fields<Scenario>())
      if (swept_field(f)) known += (known.empty() ? "" : ", ") + f.name;
    throw UsageError(what + " " + quote_input(text) + ": " + quote_input(s.field) +
                     " is not a scenario field that can be swept (fields: " + known + ")");
  }
  s.values = split_list(text.substr(eq + 1));
  if (s.values.empty()) throw UsageError(what + " " + quote_input(text) + ": no values after '='");
  for (std::size_t k = 0; k < s.values.size(); ++k)
    for (std::size_t j = 0; j < k; ++j)
      if (s.values[j] == s.values[k])
        throw UsageError(what + " " + quote_input(text) + ": the value " + quote_input(s.values[k]) + " is given twice");
  return s;
}

std::vector<Scenario> sweep_scenarios(const std::vector<Scenario>& bases, const std::vector<ScenarioSweep>& sweeps,
                                      const std::string& what) {
  for (std::size_t k = 0; k < sweeps.size(); ++k)
    for (std::size_t j = 0; j < k; ++j)
      if (sweeps[j].field == sweeps[k].field) throw UsageError(what + ": the field " + sweeps[k].field + " is swept twice");
  // The levels of each sweep as values, checked once.
  std::vector<std::size_t> index;
  std::vector<std::vector<schema::Value>> levels;
  const auto& fields = schema::fields<Scenario>();
  for (const auto& s : sweeps) {
    const schema::FieldInfo* f = scenario_field(s.field);
    if (!f) throw UsageError(what + ": " + quote_input(s.field) + " is not a scenario field that can be swept");
    index.push_back(static_cast<std::size_t>(f - fields.data()));
    levels.emplace_back();
    for (const auto& v : s.values) levels.back().push_back(level_value(*f, v, what));
  }
  if (sweeps.empty()) return bases;
  std::vector<Scenario> out;
  for (const Scenario& base : bases) {
    std::vector<std::size_t> at(sweeps.size(), 0);  // the combination, first sweep outermost
    for (bool more = true; more;) {
      std::vector<schema::Value> v = schema::values(base);
      std::string suffix, levels_text;
      for (std::size_t k = 0; k < sweeps.size(); ++k) {
        schema::Value level = levels[k][at[k]];
        if (std::holds_alternative<std::uint64_t>(v[index[k]]) && std::holds_alternative<std::int64_t>(level))
          level = static_cast<std::uint64_t>(std::get<std::int64_t>(level));  // the member's own integer type
        v[index[k]] = level;
        const std::string part = sweeps[k].field + "=" + sweeps[k].values[at[k]];
        suffix += "-" + part;
        levels_text += (levels_text.empty() ? "" : ", ") + part;
      }
      Scenario s = base;
      schema::assign(s, v);
      s.id = base.id + suffix;
      s.name = base.name.empty() ? levels_text : base.name + ", " + levels_text;
      try {
        validate(s, "scenario " + clip_input(s.id));
      } catch (const InputError& e) {
        throw UsageError(what + ": " + e.what());
      }
      out.push_back(std::move(s));
      more = false;
      for (std::size_t k = sweeps.size(); k-- > 0;) {  // the next combination, last sweep fastest
        if (++at[k] < levels[k].size()) {
          more = true;
          break;
        }
        at[k] = 0;
      }
    }
  }
  return out;
}

}  // namespace krbms
