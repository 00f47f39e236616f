// Command-line options produced from the schema (include/krbms/sim/schema.hpp):
// one option per field, the schema name with '_' written '-' (kr_lambda:
// --kr-lambda), plus the older spellings of the schema's alias table
// (schema::aliases, which Python reads too: --lambda, --ridge-lambda,
// --ambient-c, ...).
#pragma once
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <string>
#include <vector>

#include "krbms/sim/schema.hpp"

namespace krbms::cli {

/// The CLI flag of a schema name: "--" and '_' written '-'.
inline std::string flag_of(const std::string& name) {
  std::string f = "--" + name;
  for (char& c : f)
    if (c == '_') c = '-';
  return f;
}

/// The range as the help shows it: "in (0, 1.2]", "> 0", "any number".
inline std::string range_help(schema::Range r) {
  const std::string t = schema::range_text(r, [](double b) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", b);
    return std::string(buf);
  });
  if (std::isfinite(r.lo) && std::isfinite(r.hi)) return "in " + t;
  return t == "a finite number" ? "finite" : t;
}

/// A finite number in the range (CLI11's PositiveNumber lets NaN and Inf through);
/// `integer`: also a whole number. check = false: any number (NaN and Inf
/// included: the library's validation names them). Named "range"; its
/// description is range_help (cli.cpp harden_options puts it in the type
/// column: "FLOAT in (0, 1.2]").
inline CLI::Validator in_range(schema::Range r, bool integer, bool check = true) {
  return CLI::Validator(
      [r, integer, check](std::string& s) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(s.c_str(), &end);
        const bool parsed = !s.empty() && *end == '\0';
        if (!check) return parsed ? std::string() : "value " + s + " must be a number";
        if (!parsed || !r.contains(v) || (integer && v != std::floor(v)))
          return "value " + s + " must be a finite " + (integer ? "integer" : "number") + " " + range_help(r);
        return {};
      },
      range_help(r), "range");
}

/// Overrides of T's fields given on the command line.
template <class T>
class SchemaOptions {
 public:
  /// prefix_help starts every option's help text; check_ranges: refuse a value
  /// outside the field's range at parse time (a usage error naming the flag);
  /// show_defaults: end each help text with "(default: <T{}'s value>)" (method
  /// parameters; a scenario override's default is the chosen scenario's).
  SchemaOptions(std::string prefix_help, bool check_ranges, bool show_defaults = false)
      : help_(std::move(prefix_help)), check_(check_ranges), defaults_(show_defaults) {}

  /// One option per field, and one per older spelling of the schema's alias
  /// table (schema::aliases<T>(), shared with Python): "--lambda" for
  /// kr_lambda. The spellings of one field exclude each other.
  void add_to(CLI::App* app) {
    T def{};
    schema::describe(def, Adder{*this, app});
    const std::size_t primaries = slots_.size();
    for (const schema::Alias& a : schema::aliases<T>()) {
      Slot* primary = find(a.field);
      if (!primary) continue;
      slots_.push_back(*primary);
      Slot& s = slots_.back();
      s.alias = true;
      s.value_if_flag = a.value_if_flag;
      const std::string help = a.help ? std::string(a.help) : "alias of " + flag_of(a.field);
      if (a.value_if_flag) {
        s.opt = app->add_flag(flag_of(a.name), s.flag, help);
      } else {
        s.opt = app->add_option(flag_of(a.name), s.text, help);
        if (s.info.kind == schema::Kind::kNumber || s.info.kind == schema::Kind::kInteger) {
          s.opt->type_name(s.info.kind == schema::Kind::kInteger ? "INT" : "FLOAT");
          s.opt->check(in_range(s.info.range, s.info.kind == schema::Kind::kInteger, check_));
        }
      }
      s.opt->excludes(primary->opt);
      for (std::size_t k = primaries; k + 1 < slots_.size(); ++k)
        if (slots_[k].info.name == s.info.name) s.opt->excludes(slots_[k].opt);
    }
  }

  /// Sets every field that was given (an alias before the primary spelling).
  void apply(T& x) const {
    for (const Slot& s : slots_)
      if (s.opt->count() > 0) schema::describe(x, Setter{s});
  }
  T applied(T x) const {
    apply(x);
    return x;
  }

  /// The field was given, under any spelling.
  bool given(const std::string& field) const {
    for (const Slot& s : slots_)
      if (s.info.name == field && s.opt->count() > 0) return true;
    return false;
  }

 private:
  struct Slot {
    schema::FieldInfo info;
    CLI::Option* opt = nullptr;
    std::string text;
    bool flag = false;
    bool alias = false;
    const char* value_if_flag = nullptr;
  };

  Slot* find(const std::string& field) {
    for (Slot& s : slots_)
      if (!s.alias && s.info.name == field) return &s;
    return nullptr;
  }

  /// The range is in the type column ("FLOAT in (0, 1.2]").
  std::string help_of(const char* doc, const char* unit) const {
    std::string h = help_ + doc;
    if (*unit) h += std::string(" [") + unit + "]";
    return h;
  }
  /// " (default: x)" when defaults are shown, else "".
  std::string default_of(const std::string& value) const { return defaults_ ? " (default: " + value + ")" : ""; }
  static std::string number_text(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
  }

  struct Adder {
    SchemaOptions& o;
    CLI::App* app;
    Slot& add(const char* n) {
      o.slots_.emplace_back();
      Slot& s = o.slots_.back();
      for (const auto& f : schema::fields<T>())
        if (f.name == n) s.info = f;
      return s;
    }
    void numeric(const char* n, const char* unit, const char* doc, bool integer, double def) {
      Slot& s = add(n);
      s.opt = app->add_option(flag_of(n), s.text, o.help_of(doc, unit) + o.default_of(number_text(def)));
      s.opt->type_name(integer ? "INT" : "FLOAT");
      s.opt->check(in_range(s.info.range, integer, o.check_));
    }
    template <class M>
    void number(const char* n, M& m, const char* unit, schema::Range, const char* doc) {
      numeric(n, unit, doc, false, static_cast<double>(m));
    }
    template <class M>
    void integer(const char* n, M& m, const char* unit, schema::Range, const char* doc) {
      numeric(n, unit, doc, true, static_cast<double>(m));
    }
    template <class M>
    void flag(const char* n, M& m, const char* doc) {
      Slot& s = add(n);
      s.opt = app->add_flag(flag_of(n), s.flag,
                            o.help_ + doc + " (--" + std::string(flag_of(n)).substr(2) + "=false to clear)" +
                                o.default_of(m ? "true" : "false"));
    }
    template <class M, class C, std::size_t N>
    void choice(const char* n, M& m, const schema::Choice<C> (&c)[N], const char* doc) {
      Slot& s = add(n);
      std::vector<std::string> texts;
      std::string def;
      for (const auto& x : c) {
        texts.emplace_back(x.text);
        if (x.value == m) def = x.text;
      }
      s.opt = app->add_option(flag_of(n), s.text, o.help_ + doc + o.default_of(def))->check(CLI::IsMember(texts));
    }
    /// Ids and names are not overridden on the command line; other text
    /// fields (a scenario's belief_cell) are.
    template <class M>
    void text(const char* n, M&, const char* doc) {
      if (std::string(n) == "id" || std::string(n) == "name" || std::string(n) == "source") return;
      Slot& s = add(n);
      s.opt = app->add_option(flag_of(n), s.text, o.help_ + doc);
    }
    template <class M>
    void numbers(const char*, M&, const char*, const char*) {}
  };

  /// Sets the one field of the slot from its text.
  struct Setter {
    const Slot& s;
    bool is(const char* n) const { return s.info.name == n; }
    template <class M>
    void number(const char* n, M& m, const char*, schema::Range, const char*) {
      if (is(n)) m = static_cast<M>(std::strtod(s.text.c_str(), nullptr));
    }
    template <class M>
    void integer(const char* n, M& m, const char*, schema::Range, const char*) {
      if (!is(n)) return;
      if constexpr (std::is_same_v<M, std::uint64_t>) m = std::strtoull(s.text.c_str(), nullptr, 10);
      else m = static_cast<M>(std::strtoll(s.text.c_str(), nullptr, 10));
    }
    void flag(const char* n, bool& m, const char*) {
      if (is(n)) m = s.value_if_flag ? std::string(s.value_if_flag) == "true" : s.flag;
    }
    template <class M, std::size_t N>
    void choice(const char* n, M& m, const schema::Choice<M> (&c)[N], const char*) {
      if (!is(n)) return;
      for (const auto& x : c)
        if (s.text == x.text) m = x.value;
    }
    void text(const char* n, std::string& m, const char*) {
      if (is(n)) m = s.text;
    }
    void numbers(const char*, std::vector<double>&, const char*, const char*) {}
  };

  std::string help_;
  bool check_;
  bool defaults_;
  std::deque<Slot> slots_;  // stable addresses: CLI11 writes into them
};

}  // namespace krbms::cli
