#include "krbms/io/toml_io.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/sim/limits.hpp"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <toml++/toml.h>

#include "krbms/sim/error.hpp"
#include "krbms/sim/validate.hpp"
#include "krbms/sim/schema.hpp"
#include "krbms/sim/text.hpp"
#include "toml_guard.hpp"

namespace krbms {

namespace {

std::string at(const std::string& file, const toml::node& n) {
  const auto& src = n.source();
  return file + ":" + std::to_string(src.begin.line);
}

double get_number(const std::string& file, const toml::node& n, const std::string& key) {
  if (const auto v = toml_number(n, at(file, n), key)) return *v;  // integers up to 2^53, exactly
  std::ostringstream type;
  type << n.type();
  throw InputError(at(file, n) + ": key " + quote_input(key) + " must be a number, got " + type.str());
}

std::string get_string(const std::string& file, const toml::node& n, const std::string& key) {
  if (auto v = n.value<std::string>()) return *v;
  throw InputError(at(file, n) + ": key " + quote_input(key) + " must be a string");
}

std::vector<double> get_array(const std::string& file, const toml::node& n, const std::string& key) {
  const toml::array* arr = n.as_array();
  if (!arr) throw InputError(at(file, n) + ": key " + quote_input(key) + " must be an array of numbers");
  std::vector<double> out;
  out.reserve(arr->size());
  size_t k = 0;
  for (const auto& el : *arr) {
    out.push_back(get_number(file, el, key + "[" + std::to_string(k) + "]"));
    ++k;
  }
  return out;
}

/// A TOML float that reads back as the same double (exact_number, with ".0"
/// when it would otherwise read as an integer).
std::string num(double v) {
  std::string s = exact_number(v);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

/// A TOML basic string, ASCII only (non-ASCII as \uXXXX escapes).
std::string str(const std::string& s) {
  std::string r = "\"";
  for (std::size_t pos = 0; pos < s.size(); ++pos) {
    const unsigned char ch = static_cast<unsigned char>(s[pos]);
    if (ch >= 0x80) {
      // Decode one UTF-8 sequence; an invalid one becomes U+FFFD.
      const int len = ch >= 0xF0 ? 4 : ch >= 0xE0 ? 3 : ch >= 0xC0 ? 2 : 0;
      std::uint32_t cp = 0xFFFD;
      if (len > 0 && pos + static_cast<std::size_t>(len) <= s.size()) {
        std::uint32_t v = ch & (0x7Fu >> len);
        bool ok = true;
        for (int k = 1; k < len; ++k) {
          const unsigned char cc = static_cast<unsigned char>(s[pos + static_cast<std::size_t>(k)]);
          ok = ok && (cc & 0xC0) == 0x80;
          v = (v << 6) | (cc & 0x3Fu);
        }
        static const std::uint32_t min_cp[5] = {0, 0, 0x80, 0x800, 0x10000};
        if (ok && v >= min_cp[len] && v <= 0x10FFFF && !(v >= 0xD800 && v <= 0xDFFF)) {
          cp = v;
          pos += static_cast<std::size_t>(len - 1);
        }
      }
      char buf[16];
      if (cp <= 0xFFFF) std::snprintf(buf, sizeof buf, "\\u%04X", static_cast<unsigned>(cp));
      else std::snprintf(buf, sizeof buf, "\\U%08X", static_cast<unsigned>(cp));
      r += buf;
      continue;
    }
    switch (ch) {
      case '"': r += "\\\""; break;
      case '\\': r += "\\\\"; break;
      case '\n': r += "\\n"; break;
      case '\r': r += "\\r"; break;
      case '\t': r += "\\t"; break;
      case '\b': r += "\\b"; break;
      case '\f': r += "\\f"; break;
      default:
        if (ch < 0x20 || ch == 0x7F) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04X", ch);
          r += buf;
        } else {
          r += static_cast<char>(ch);
        }
    }
  }
  return r + "\"";
}

/// Reads one key of a table into the field of that name (schema visitor).
struct TomlFieldReader {
  const std::string& file;
  const toml::node& node;
  const std::string& key;
  bool found = false;

  bool is(const char* name) {
    if (found || key != name) return false;
    return found = true;
  }
  template <class T>
  void number(const char* n, T& m, const char*, schema::Range, const char*) {
    if (is(n)) m = static_cast<T>(get_number(file, node, key));
  }
  template <class T>
  void integer(const char* n, T& m, const char*, schema::Range r, const char*) {
    if (!is(n)) return;
    const auto v = node.value_exact<std::int64_t>();
    if (!v) throw InputError(at(file, node) + ": key " + quote_input(key) + " must be an integer");
    // Checked before it is narrowed to the member's type.
    if (!r.contains(static_cast<double>(*v)))
      throw InputError(at(file, node) + ": " + key + " = " + std::to_string(*v) + ": must be " +
                       (std::isfinite(r.lo) && std::isfinite(r.hi) ? "in " : "") + schema::range_text(r, format_value));
    m = static_cast<T>(*v);
  }
  void flag(const char* n, bool& m, const char*) {
    if (!is(n)) return;
    const auto v = node.value_exact<bool>();
    if (!v) throw InputError(at(file, node) + ": key " + quote_input(key) + " must be true or false");
    m = *v;
  }
  template <class T, std::size_t N>
  void choice(const char* n, T& m, const schema::Choice<T> (&c)[N], const char*) {
    if (!is(n)) return;
    const std::string v = get_string(file, node, key);
    std::string known;
    for (std::size_t k = 0; k < N; ++k) {
      if (v == c[k].text) {
        m = c[k].value;
        return;
      }
      known += std::string(k == 0 ? "" : k + 1 == N ? " or " : ", ") + "\"" + c[k].text + "\"";
    }
    throw InputError(at(file, node) + ": key " + quote_input(key) + " = \"" + clip_input(v) + "\": must be " + known);
  }
  void text(const char* n, std::string& m, const char*) {
    if (is(n)) m = get_string(file, node, key);
  }
  void numbers(const char* n, std::vector<double>& m, const char*, const char*) {
    if (is(n)) m = get_array(file, node, key);
  }
};

/// Every field as a TOML line "name = value", in schema order.
struct TomlWriter {
  std::ostringstream& o;
  template <class T>
  void number(const char* n, const T& m, const char*, schema::Range, const char*) {
    o << n << " = " << num(static_cast<double>(m)) << "\n";
  }
  template <class T>
  void integer(const char* n, const T& m, const char*, schema::Range, const char*) {
    o << n << " = " << std::to_string(m + 0) << "\n";
  }
  void flag(const char* n, const bool& m, const char*) { o << n << " = " << (m ? "true" : "false") << "\n"; }
  template <class T, std::size_t N>
  void choice(const char* n, const T& m, const schema::Choice<T> (&c)[N], const char*) {
    for (const auto& x : c)
      if (x.value == m) o << n << " = " << str(x.text) << "\n";
  }
  void text(const char* n, const std::string& m, const char*) { o << n << " = " << str(m) << "\n"; }
  void numbers(const char* n, const std::vector<double>& m, const char*, const char*) {
    o << n << " = [";
    for (std::size_t k = 0; k < m.size(); ++k) o << (k ? ", " : "") << num(m[k]);
    o << "]\n";
  }
};

/// TomlWriter for a cell: the OCV arrays (fields "ocv.soc", "ocv.v_volt", the last) go in the [ocv] table.
struct CellWriter {
  std::ostringstream& o;
  TomlWriter w{o};
  bool in_ocv = false;
  template <class T>
  void number(const char* n, const T& m, const char* u, schema::Range r, const char* d) {
    // A cell without hysteresis (every paper cell) writes no hyst_* keys: its file is as before.
    if (std::string(n).rfind("hyst_", 0) == 0 && m == 0) return;
    // Nor a diff_* key at its default (no diffusion: tau 0; gain 1).
    if ((std::string(n) == "diff_tau_s" && m == 0) || (std::string(n) == "diff_gain" && m == 1)) return;
    w.number(n, m, u, r, d);
  }
  template <class T>
  void integer(const char* n, const T& m, const char* u, schema::Range r, const char* d) { w.integer(n, m, u, r, d); }
  void flag(const char* n, const bool& m, const char* d) { w.flag(n, m, d); }
  template <class T, std::size_t N>
  void choice(const char* n, const T& m, const schema::Choice<T> (&ch)[N], const char* d) { w.choice(n, m, ch, d); }
  void text(const char* n, const std::string& m, const char* d) { w.text(n, m, d); }
  void numbers(const char* n, const std::vector<double>& m, const char* u, const char* d) {
    const std::string name = n;
    if (m.empty()) return;  // the optional SOC tables (rsoc_*) of a cell without them
    if (name.rfind("ocv.", 0) != 0) return w.numbers(n, m, u, d);
    if (!in_ocv) o << "\n[ocv]\n";
    in_ocv = true;
    w.numbers(name.c_str() + 4, m, u, d);
  }
};

/// Applies every key of `tbl` but `skip` and `skip2` to `x` through the schema; unknown keys are an error.
template <class T>
void read_fields(const toml::table& tbl, const std::string& file, T& x, const char* skip,
                 const char* skip2 = nullptr) {
  for (const auto& [k, node] : tbl) {
    const std::string key(k.str());
    if ((skip && key == skip) || (skip2 && key == skip2)) continue;
    TomlFieldReader r{file, node, key};
    schema::describe(x, r);
    if (!r.found) throw InputError(at(file, node) + ": unknown key " + quote_input(key));
  }
}

/// Runs `check` and adds the line of the key a failure names ("<file>: <field> = ..." -> "<file>:<line>: ...").
template <class F>
void with_key_lines(const toml::table& tbl, const std::string& file, F&& check) {
  try {
    check();
  } catch (const InputError& e) {
    const std::string msg = e.what();
    const std::string field = msg.substr(file.size() + 2, msg.find(' ', file.size() + 2) - file.size() - 2);
    if (const toml::node* node = tbl.get(field.substr(0, field.find('['))))
      throw InputError(at(file, *node) + msg.substr(file.size()));
    throw;
  }
}

}  // namespace

std::string read_text_file(const std::string& path, unsigned long long max_bytes) {
  return read_regular_file(path, max_bytes, max_bytes == limits::kMaxTomlBytes ? "TOML file" : "file");
}

CellParams parse_cell_toml(const std::string& text, const std::string& file) {
  const toml::table tbl = parse_guarded_toml(text, file);
  CellParams c;
  bool have_ocv = false;
  // Every key through the schema; the [ocv] table's keys are its fields "ocv.soc" and "ocv.v_volt".
  auto read = [&](const toml::node& node, const std::string& key) {
    TomlFieldReader r{file, node, key};
    schema::describe(c, r);
    if (!r.found) throw InputError(at(file, node) + ": unknown key " + quote_input(key));
  };
  for (const auto& [k, node] : tbl) {
    const std::string key(k.str());
    if (key != "ocv") {
      if (key.rfind("ocv.", 0) == 0) throw InputError(at(file, node) + ": unknown key " + quote_input(key));
      read(node, key);
      continue;
    }
    const toml::table* t = node.as_table();
    if (!t) throw InputError(at(file, node) + ": key " + quote_input(key) + " must be a table with soc and v_volt");
    for (const auto& [kk, nn] : *t) read(nn, "ocv." + std::string(kk.str()));
    if (!t->contains("soc")) throw InputError(at(file, node) + ": missing key 'ocv.soc'");
    if (!t->contains("v_volt")) throw InputError(at(file, node) + ": missing key 'ocv.v_volt'");
    have_ocv = true;
  }
  for (const char* req : {"q_fresh_ah", "r0_ohm", "r1_ohm", "c1_farad", "r2_ohm", "c2_farad"})
    if (!tbl.contains(req)) throw InputError(file + ": missing required key '" + std::string(req) + "'");
  if (!have_ocv) throw InputError(file + ": missing required table [ocv] (soc, v_volt)");
  if (c.name.empty()) c.name = "custom";
  // Validation messages get the file name and the line of the key when known.
  try {
    validate(c, file);
  } catch (const InputError& e) {
    const std::string msg = e.what();
    // "<file>: <field> = ..." -> add the line of the field's key.
    const std::string field = msg.substr(file.size() + 2, msg.find(' ', file.size() + 2) - file.size() - 2);
    const std::string base = field.substr(0, field.find('['));
    const toml::node* node = nullptr;
    if (base.rfind("ocv.", 0) == 0) {
      if (auto* o = tbl.get_as<toml::table>("ocv")) node = o->get(base.substr(4));
    } else {
      node = tbl.get(base);
    }
    if (node) throw InputError(at(file, *node) + msg.substr(file.size()));
    throw;
  }
  return c;
}

CellParams load_cell_toml(const std::string& path) { return parse_cell_toml(read_text_file(path), path); }

std::string cell_to_toml(const CellParams& c) {
  // Every field in schema order, the OCV table last.
  std::ostringstream o;
  o << "# krbms cell file: units are in the key names; charge current is positive.\n";
  schema::describe(c, CellWriter{o});
  return o.str();
}

Scenario parse_scenario_toml(const std::string& text, const std::string& file) {
  const toml::table tbl = parse_guarded_toml(text, file);
  Scenario s;
  // `base` names a built-in scenario of `scenario_set` (default: the paper's protocol).
  std::string set = kPaperScenarioSet;
  if (const toml::node* n = tbl.get("scenario_set")) {
    set = get_string(file, *n, "scenario_set");
    try {
      builtin_scenarios(set);
    } catch (const UsageError& e) {
      throw InputError(at(file, *n) + ": scenario_set: " + e.what());
    }
  }
  if (const toml::node* b = tbl.get("base")) {
    try {
      s = builtin_scenario(get_string(file, *b, "base"), set);
    } catch (const UsageError& e) {
      throw InputError(at(file, *b) + ": base: " + e.what());
    }
  } else if (tbl.get("scenario_set")) {
    throw InputError(file + ": scenario_set needs base (the built-in scenario it selects)");
  }
  if (s.id.empty()) s.id = "custom";
  read_fields(tbl, file, s, "base", "scenario_set");
  with_key_lines(tbl, file, [&] { validate(s, file); });
  return s;
}

std::string scenario_to_toml(const Scenario& s) {
  std::ostringstream o;
  o << "# krbms scenario file: units are in the key names.\n";
  schema::describe(s, TomlWriter{o});
  return o.str();
}

MethodParams<double> parse_method_params_toml(const std::string& text, const std::string& file,
                                              MethodParams<double> base) {
  const toml::table tbl = parse_guarded_toml(text, file);
  read_fields(tbl, file, base, nullptr);
  with_key_lines(tbl, file, [&] { schema::check_fields(base, file); });
  return base;
}

std::string method_params_to_toml(const MethodParams<double>& p) {
  std::ostringstream o;
  o << "# krbms method parameters: units are in the key names.\n";
  schema::describe(p, TomlWriter{o});
  return o.str();
}

Scenario load_scenario_toml(const std::string& path) { return parse_scenario_toml(read_text_file(path), path); }

}  // namespace krbms
