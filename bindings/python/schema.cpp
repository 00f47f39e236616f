// Keywords to schema fields and back (include/krbms/sim/schema.hpp): the
// Scenario and method-parameter keywords are the names of the TOML keys and
// CLI flags. Also krbms.schema().
#include <type_traits>

#include "common.hpp"
#include "krbms/sim/schema.hpp"
#include "krbms/sim/validate.hpp"

namespace krbms_py {

namespace {

/// Sets the field named `key` from a Python value (choices are kept in `choices`
/// and applied afterwards, when the object's id is known).
struct PySetter {
  const std::string& key;
  const py::handle& v;
  const std::string& fn;
  std::vector<std::pair<std::string, std::string>>& choices;
  bool found = false;
  bool is(const char* n) {
    if (found || key != n) return false;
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
    if (is(n)) choices.emplace_back(key, to_string(v, what()));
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
struct PyDictWriter {
  py::dict& d;
  template <class M>
  void number(const char* n, const M& m, const char*, krbms::schema::Range, const char*) { d[n] = static_cast<double>(m); }
  template <class M>
  void integer(const char* n, const M& m, const char*, krbms::schema::Range, const char*) { d[n] = m + 0; }
  void flag(const char* n, const bool& m, const char*) { d[n] = m; }
  template <class M, std::size_t N>
  void choice(const char* n, const M& m, const krbms::schema::Choice<M> (&c)[N], const char*) {
    for (const auto& x : c)
      if (x.value == m) d[n] = x.text;
  }
  void text(const char* n, const std::string& m, const char*) { d[n] = m; }
  void numbers(const char* n, const std::vector<double>& m, const char*, const char*) { d[n] = m; }
};

}  // namespace

template <class T>
std::string schema_fields_text() {
  std::string s;
  for (const auto& f : krbms::schema::fields<T>()) s += (s.empty() ? "" : ", ") + f.name;
  return s;
}

template <class T>
py::dict schema_dict(const T& x) {
  py::dict d;
  krbms::schema::describe(x, PyDictWriter{d});
  return d;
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

template std::string schema_fields_text<Scenario>();
template py::dict schema_dict<Scenario>(const Scenario&);
template bool set_field<Scenario>(Scenario&, const std::string&, const py::handle&, const std::string&,
                                  std::vector<std::pair<std::string, std::string>>&);
template void set_choice<Scenario>(Scenario&, const std::string&, const std::string&, const std::string&);
template std::string schema_fields_text<krbms::MethodParams<double>>();
template py::dict schema_dict<krbms::MethodParams<double>>(const krbms::MethodParams<double>&);
template bool set_field<krbms::MethodParams<double>>(krbms::MethodParams<double>&, const std::string&,
                                                     const py::handle&, const std::string&,
                                                     std::vector<std::pair<std::string, std::string>>&);
template void set_choice<krbms::MethodParams<double>>(krbms::MethodParams<double>&, const std::string&,
                                                      const std::string&, const std::string&);

void bind_schema(py::module_& m) {
  m.def(
      "schema",
      [](const std::string& what) {
        const std::vector<krbms::schema::FieldInfo>* fs = nullptr;
        if (what == "scenario") fs = &krbms::schema::fields<Scenario>();
        else if (what == "method") fs = &krbms::schema::fields<krbms::MethodParams<double>>();
        else throw UsageError("schema: unknown struct '" + what + "' (scenario, method)");
        static const char* kinds[] = {"number", "integer", "flag", "choice", "text", "numbers"};
        py::list out;
        for (const auto& f : *fs) {
          py::dict d;
          d["name"] = f.name;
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
          out.append(d);
        }
        return out;
      },
      py::arg("what"),
      "schema(what) -> list of dicts: the fields of 'scenario' or 'method' (parameters) with name, kind,\n"
      "unit, doc and, for numbers, lo, hi, lo_open, hi_open. The names are the keywords, TOML keys and,\n"
      "with '_' written '-', the CLI flags.");
}

}  // namespace krbms_py
