// JSON of any struct with a schema (include/krbms/sim/schema.hpp): one key
// per field, the schema name; choices as their text. Used for grid.json and
// read back by krbms merge.
#pragma once
#include <nlohmann/json.hpp>
#include <string>

#include "krbms/sim/error.hpp"
#include "krbms/sim/schema.hpp"

namespace krbms::schema {

namespace detail {
struct JsonWriter {
  nlohmann::json& j;
  template <class T>
  void number(const char* n, const T& m, const char*, Range, const char*) { j[n] = static_cast<double>(m); }
  template <class T>
  void integer(const char* n, const T& m, const char*, Range, const char*) { j[n] = m + 0; }
  void flag(const char* n, const bool& m, const char*) { j[n] = m; }
  template <class T, std::size_t N>
  void choice(const char* n, const T& m, const Choice<T> (&c)[N], const char*) {
    for (const auto& x : c)
      if (x.value == m) j[n] = x.text;
  }
  void text(const char* n, const std::string& m, const char*) { j[n] = m; }
  void numbers(const char* n, const std::vector<double>& m, const char*, const char*) { j[n] = m; }
};

struct JsonReader {
  const nlohmann::json& j;
  const std::string& where;
  std::size_t used = 0;
  const nlohmann::json* get(const char* n) {
    if (!j.contains(n)) return nullptr;
    ++used;
    return &j.at(n);
  }
  [[noreturn]] void bad(const char* n, const char* what) {
    throw InputError(where + ": field '" + n + "' must be " + what);
  }
  template <class T>
  void number(const char* n, T& m, const char*, Range, const char*) {
    if (const auto* v = get(n)) {
      if (!v->is_number()) bad(n, "a number");
      m = static_cast<T>(v->get<double>());
    }
  }
  template <class T>
  void integer(const char* n, T& m, const char*, Range r, const char*) {
    if (const auto* v = get(n)) {
      if (!v->is_number_integer()) bad(n, "an integer");
      const double d = v->is_number_unsigned() ? static_cast<double>(v->get<std::uint64_t>())
                                               : static_cast<double>(v->get<std::int64_t>());
      if (!r.contains(d)) bad(n, "an integer in its range");
      m = v->is_number_unsigned() ? static_cast<T>(v->get<std::uint64_t>()) : static_cast<T>(v->get<std::int64_t>());
    }
  }
  void flag(const char* n, bool& m, const char*) {
    if (const auto* v = get(n)) {
      if (!v->is_boolean()) bad(n, "true or false");
      m = v->get<bool>();
    }
  }
  template <class T, std::size_t N>
  void choice(const char* n, T& m, const Choice<T> (&c)[N], const char*) {
    if (const auto* v = get(n)) {
      if (v->is_string())
        for (const auto& x : c)
          if (v->get<std::string>() == x.text) {
            m = x.value;
            return;
          }
      bad(n, "one of its choices");
    }
  }
  void text(const char* n, std::string& m, const char*) {
    if (const auto* v = get(n)) {
      if (!v->is_string()) bad(n, "a string");
      m = v->get<std::string>();
    }
  }
  void numbers(const char* n, std::vector<double>& m, const char*, const char*) {
    if (const auto* v = get(n)) {
      if (!v->is_array()) bad(n, "an array of numbers");
      m.clear();
      for (const auto& e : *v) {
        if (!e.is_number()) bad(n, "an array of numbers");
        m.push_back(e.get<double>());
      }
    }
  }
};
}  // namespace detail

/// Every field of x as a JSON object.
template <class T>
nlohmann::json to_json(const T& x) {
  nlohmann::json j = nlohmann::json::object();
  describe(x, detail::JsonWriter{j});
  return j;
}

/// Sets the fields `j` has (missing ones keep their value in x); a key that
/// is not a field, or a value of the wrong type, throws InputError naming `where`.
template <class T>
void from_json(const nlohmann::json& j, T& x, const std::string& where) {
  if (!j.is_object()) throw InputError(where + ": must be an object");
  detail::JsonReader r{j, where};
  describe(x, r);
  if (r.used != j.size())
    for (const auto& item : j.items()) {
      bool known = false;
      for (const auto& f : fields<T>()) known = known || f.name == item.key();
      if (!known) throw InputError(where + ": unknown field '" + item.key() + "'");
    }
}

}  // namespace krbms::schema
