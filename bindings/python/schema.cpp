// Keywords to schema fields and back (include/krbms/sim/schema.hpp): the
// Scenario and method-parameter keywords are the names of the TOML keys and
// CLI flags. Also krbms.schema().
#include <cstring>
#include <type_traits>

#include "common.hpp"
#include "krbms/sim/schema.hpp"
#include "krbms/sim/supervisor_config.hpp"
#include "krbms/sim/validate.hpp"

namespace krbms_py {

namespace {

/// Sets the field named `key` from a Python value (choices are kept in `choices`
/// and applied afterwards, when the object's id is known).
struct PySetter {
  const std::string& key;  ///< the field's Python name
  const py::handle& v;
  const std::string& fn;
  std::vector<std::pair<std::string, std::string>>& choices;
  bool found = false;
  bool is(const char* n) {
    if (found || key != py_name(n)) return false;
    return found = true;
  }
  std::string what() const { return fn + ": " + key; }
  template <class M>
  void number(const char* n, M& m, const char*, krbms::schema::Range, const char*) {
    if (is(n)) m = static_cast<M>(to_number(v, what()));
  }
  template <class M>
  void integer(const char* n, M& m, const char*, krbms::schema::Range r, const char*) {
    if (!is(n)) return;
    const py::object iv = as_int(v);  // an int or a NumPy integer scalar
    if (!iv) throw py::type_error(what() + " must be an int, got " + type_name(v));
    // Checked before it is narrowed to the member's type.
    double d = PyLong_AsDouble(iv.ptr());
    if (d == -1.0 && PyErr_Occurred()) {
      PyErr_Clear();
      d = krbms::schema::kInf;  // beyond a double: out of every range
    }
    if (!r.contains(d))
      throw InputError(what() + " = " + std::string(py::str(v)) + ": must be in " +
                       krbms::schema::range_text(r, krbms::format_value));
    if constexpr (std::is_same_v<M, std::uint64_t>) m = to_u64(iv, what());
    else m = static_cast<M>(PyLong_AsLongLong(iv.ptr()));
  }
  void flag(const char* n, bool& m, const char*) {
    if (!is(n)) return;
    if (!is_bool(v)) throw py::type_error(what() + " must be a bool, got " + type_name(v));
    m = PyObject_IsTrue(v.ptr()) == 1;  // True or numpy.True_
  }
  template <class M, std::size_t N>
  void choice(const char* n, M&, const krbms::schema::Choice<M> (&)[N], const char*) {
    if (is(n)) choices.emplace_back(n, to_string(v, what()));
  }
  void text(const char* n, std::string& m, const char*) {
    if (is(n)) m = to_string(v, what());
  }
  void numbers(const char* n, std::vector<double>& m, const char*, const char*) {
    if (is(n)) m = to_vector(v, what());
  }
};

/// Applies a choice given by its text; InputError "<where>: <field> = \"x\": must be \"a\" or \"b\"".
struct PyChoiceSetter {
  const std::string& key;
  const std::string& value;
  const std::string& where;
  template <class... A>
  void number(A&&...) {}
  template <class... A>
  void integer(A&&...) {}
  template <class... A>
  void flag(A&&...) {}
  template <class... A>
  void text(A&&...) {}
  template <class... A>
  void numbers(A&&...) {}
  template <class M, std::size_t N>
  void choice(const char* n, M& m, const krbms::schema::Choice<M> (&c)[N], const char*) {
    if (key != n) return;
    std::string known;
    for (std::size_t k = 0; k < N; ++k) {
      if (value == c[k].text) {
        m = c[k].value;
        return;
      }
      known += std::string(k == 0 ? "" : k + 1 == N ? " or " : ", ") + "\"" + c[k].text + "\"";
    }
    throw InputError(where + ": " + key + " = \"" + value + "\": must be " + known);
  }
};

/// Every field as a dict, in schema order.
/// Every field as a dict, in schema order, under its Python name; with
/// `only`, just that field (its value in `d[only]`).
struct PyDictWriter {
  py::dict& d;
  const char* only = nullptr;  ///< a schema name, or every field
  bool want(const char* n) const { return !only || std::strcmp(only, n) == 0; }
  template <class M>
  void number(const char* n, const M& m, const char*, krbms::schema::Range, const char*) {
    if (want(n)) d[py_name(n).c_str()] = static_cast<double>(m);
  }
  template <class M>
  void integer(const char* n, const M& m, const char*, krbms::schema::Range, const char*) {
    if (want(n)) d[py_name(n).c_str()] = m + 0;
  }
  void flag(const char* n, const bool& m, const char*) {
    if (want(n)) d[py_name(n).c_str()] = m;
  }
  template <class M, std::size_t N>
  void choice(const char* n, const M& m, const krbms::schema::Choice<M> (&c)[N], const char*) {
    if (!want(n)) return;
    for (const auto& x : c)
      if (x.value == m) d[py_name(n).c_str()] = x.text;
  }
  void text(const char* n, const std::string& m, const char*) {
    if (want(n)) d[py_name(n).c_str()] = m;
  }
  void numbers(const char* n, const std::vector<double>& m, const char*, const char*) {
    if (want(n)) d[py_name(n).c_str()] = m;
  }
};

}  // namespace

std::string py_name(const std::string& schema_name) {
  std::string n = schema_name;
  for (char& c : n)
    if (c == '.') c = '_';  // a cell's ocv.soc: ocv_soc
  return n;
}

template <class T>
std::string schema_fields_text() {
  std::string s;
  for (const auto& f : krbms::schema::fields<T>()) s += (s.empty() ? "" : ", ") + py_name(f.name);
  return s;
}

template <class T>
py::dict schema_dict(const T& x) {
  py::dict d;
  krbms::schema::describe(x, PyDictWriter{d});
  return d;
}

template <class T>
void add_schema_properties(py::class_<T>& cls) {
  for (const krbms::schema::FieldInfo& f : krbms::schema::fields<T>()) {
    const std::string name = py_name(f.name);
    std::string doc = f.doc + (f.unit.empty() ? std::string() : " [" + f.unit + "]");
    if (f.kind == krbms::schema::Kind::kNumbers) doc += " (a NumPy copy)";
    cls.def_property_readonly(
        name.c_str(),
        [schema_name = f.name, name, kind = f.kind](const T& x) -> py::object {
          py::dict d;
          krbms::schema::describe(x, PyDictWriter{d, schema_name.c_str()});
          py::object v = d[name.c_str()];
          if (kind != krbms::schema::Kind::kNumbers) return v;
          const auto xs = py::cast<std::vector<double>>(v);
          return to_array(xs.data(), xs.size());
        },
        doc.c_str());
  }
}

namespace {
/// The alias of `key` in T's table, or nullptr.
template <class T>
const krbms::schema::Alias* alias_of(const std::string& key) {
  for (const krbms::schema::Alias& a : krbms::schema::aliases<T>())
    if (key == a.name) return &a;
  return nullptr;
}

template <class T>
std::string aliases_text() {
  std::string s;
  for (const krbms::schema::Alias& a : krbms::schema::aliases<T>()) s += (s.empty() ? "" : ", ") + std::string(a.name);
  return s;
}
}  // namespace

template <class T>
std::vector<std::string> set_fields(T& x, const py::kwargs& kw, const std::string& fn, const std::string& fields_label,
                                    bool skip_none, std::vector<std::pair<std::string, std::string>>& choices) {
  std::vector<std::string> given;  // schema names, each once
  std::vector<std::string> spelled;  // the keyword each was given as
  for (const auto& [k, v] : kw) {
    const std::string key = py::cast<std::string>(k);
    if (skip_none && v.is_none()) continue;
    std::string field = key;  // the Python name of the field it sets
    py::object value = py::reinterpret_borrow<py::object>(v);
    if (const krbms::schema::Alias* a = alias_of<T>(key)) {
      field = py_name(a->field);
      if (a->value_if_flag) {  // e.g. kr_raw_ik=True: kr_saturate_ik_first = False
        if (!is_bool(v)) throw py::type_error(fn + ": " + key + " must be a bool, got " + type_name(v));
        if (PyObject_IsTrue(v.ptr()) != 1) continue;
        value = py::bool_(std::string(a->value_if_flag) == "true");
      }
    }
    for (std::size_t j = 0; j < given.size(); ++j)
      if (given[j] == field)
        throw py::type_error(fn + " got multiple values for '" + field + "' (given as '" + spelled[j] + "' and as '" +
                             key + "')");
    if (!set_field(x, field, value, fn, choices)) {
      const std::string also = aliases_text<T>();
      throw py::type_error(fn + " got an unexpected keyword argument '" + key + "' (" + fields_label + ": " +
                           schema_fields_text<T>() + (also.empty() ? "" : "; also " + also) + ")");
    }
    given.push_back(field);
    spelled.push_back(key);
  }
  return given;
}

/// Sets one keyword on x; false when `key` is not a field of T.
template <class T>
bool set_field(T& x, const std::string& key, const py::handle& v, const std::string& fn,
               std::vector<std::pair<std::string, std::string>>& choices) {
  PySetter set{key, v, fn, choices};
  krbms::schema::describe(x, set);
  return set.found;
}

template <class T>
void set_choice(T& x, const std::string& key, const std::string& value, const std::string& where) {
  krbms::schema::describe(x, PyChoiceSetter{key, value, where});
}

#define KRBMS_PY_SCHEMA_TYPE(T)                                                                                      \
  template std::string schema_fields_text<T>();                                                                     \
  template py::dict schema_dict<T>(const T&);                                                                       \
  template bool set_field<T>(T&, const std::string&, const py::handle&, const std::string&,                        \
                             std::vector<std::pair<std::string, std::string>>&);                                  \
  template std::vector<std::string> set_fields<T>(T&, const py::kwargs&, const std::string&, const std::string&,   \
                                                  bool, std::vector<std::pair<std::string, std::string>>&);       \
  template void set_choice<T>(T&, const std::string&, const std::string&, const std::string&);
KRBMS_PY_SCHEMA_TYPE(Scenario)
KRBMS_PY_SCHEMA_TYPE(krbms::MethodParams<double>)
KRBMS_PY_SCHEMA_TYPE(CellParams)
#undef KRBMS_PY_SCHEMA_TYPE
template void add_schema_properties<Scenario>(py::class_<Scenario>&);
template void add_schema_properties<CellParams>(py::class_<CellParams>&);

void bind_schema(py::module_& m) {
  m.def(
      "schema",
      [](const std::string& what) {
        const std::vector<krbms::schema::FieldInfo>* fs = nullptr;
        if (what == "scenario") fs = &krbms::schema::fields<Scenario>();
        else if (what == "method") fs = &krbms::schema::fields<krbms::MethodParams<double>>();
        else if (what == "cell") fs = &krbms::schema::fields<CellParams>();
        else if (what == "supervisor") fs = &krbms::schema::fields<krbms::SupervisorConfig<double>>();
        else throw UsageError("schema: unknown struct '" + what + "' (scenario, method, cell, supervisor)");
        static const char* kinds[] = {"number", "integer", "flag", "choice", "text", "numbers"};
        py::list out;
        for (const auto& f : *fs) {
          py::dict d;
          d["name"] = py_name(f.name);
          d["kind"] = kinds[static_cast<int>(f.kind)];
          d["unit"] = f.unit;
          d["doc"] = f.doc;
          if (f.kind == krbms::schema::Kind::kNumber || f.kind == krbms::schema::Kind::kInteger) {
            d["lo"] = f.range.lo;
            d["hi"] = f.range.hi;
            d["lo_open"] = f.range.lo_open;
            d["hi_open"] = f.range.hi_open;
          }
          if (f.kind == krbms::schema::Kind::kChoice) d["choices"] = f.choices;
          py::list aliases;  // the older names of the one alias table (the CLI's --lambda, ... too)
          auto add_aliases = [&](auto tag) {
            for (const krbms::schema::Alias& a : krbms::schema::aliases<decltype(tag)>())
              if (f.name == a.field) aliases.append(a.name);
          };
          if (what == "scenario") add_aliases(Scenario{});
          if (what == "method") add_aliases(krbms::MethodParams<double>{});
          if (!aliases.empty()) d["aliases"] = aliases;
          out.append(d);
        }
        return out;
      },
      py::arg("what"),
      "schema(what) -> list of dicts: the fields of 'scenario', 'method' (parameters), 'cell' or\n"
      "'supervisor' (a supervisor TOML file's keys) with name, kind, unit, doc and, for numbers, lo, hi,\n"
      "lo_open, hi_open, and aliases (the older names, deprecated: ridge_lambda, ...) where it has any.\n"
      "The names are the keywords and attributes (a cell's OCV table: ocv_soc, ocv_v_volt), the TOML\n"
      "keys and, with '_' written '-', the CLI flags (the aliases too: --lambda, --ridge-lambda).");
}

}  // namespace krbms_py
