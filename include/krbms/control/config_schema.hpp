// The vocabulary of a configuration's description (issue 26 item 2): a
// field's range, and the X-macro field kinds each controller's config header
// (control/<name>_config.h) lists its fields with. From that one list come the
// C++ struct with its defaults, its schema description (describe(), read by
// every host interface through sim/schema.hpp), the C API's krbms_params
// fields, the C API's params_default and init, the firmware trace's parameter
// file and the float/double conversion.
//
// Part of the embeddable core: constexpr data only, no heap, no exceptions.
#pragma once
#include <limits>

#include "krbms/base/fmath.hpp"

namespace krbms::schema {

inline constexpr double kInf = std::numeric_limits<double>::infinity();

/// The values a field accepts: finite, lo <= v (lo < v when lo_open), v <= hi
/// (v < hi when hi_open). An infinite bound means "no bound on that side".
struct Range {
  double lo = -kInf;
  double hi = kInf;
  bool lo_open = false;
  bool hi_open = false;
  bool contains(double v) const noexcept {
    return fm::isfinite(v) && (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  }
};
constexpr Range closed(double lo, double hi) { return {lo, hi, false, false}; }
constexpr Range lo_open(double lo, double hi) { return {lo, hi, true, false}; }
constexpr Range open(double lo, double hi) { return {lo, hi, true, true}; }
constexpr Range positive() { return {0.0, kInf, true, false}; }
constexpr Range finite() { return {}; }

}  // namespace krbms::schema

// A config header defines KRBMS_<NAME>_FIELDS(REAL, INT, FLAG, HOST_FLAG) as
// one line per field, in schema order (the order of TOML keys, CLI options,
// Python keywords and the C struct):
//   REAL(name, member, default, unit, range, doc)
//   INT(name, member, cxx_type, c_type, default, unit, range, doc)
//   FLAG(name, member, default, doc)        (bool; an int in the C API)
//   HOST_FLAG(name, member, default, doc)   (bool the method sets; not in the C API)
// `name` is the schema name (TOML key, Python keyword, C field); `range` is a
// parenthesized expression over krbms::schema (used in C++ only).

// C++ expansions: the struct's members and defaults, and describe().
#define KRBMS_CFG_MEMBER_REAL(name, member, def, unit, range, doc) S member = S(def);
#define KRBMS_CFG_MEMBER_INT(name, member, cxx_type, c_type, def, unit, range, doc) cxx_type member = def;
#define KRBMS_CFG_MEMBER_FLAG(name, member, def, doc) bool member = def;
#define KRBMS_CFG_MEMBERS(FIELDS) \
  FIELDS(KRBMS_CFG_MEMBER_REAL, KRBMS_CFG_MEMBER_INT, KRBMS_CFG_MEMBER_FLAG, KRBMS_CFG_MEMBER_FLAG)

#define KRBMS_CFG_DESCRIBE_REAL(name, member, def, unit, range, doc) \
  v.number(#name, c.member, unit, ::krbms::schema::Range range, doc);
#define KRBMS_CFG_DESCRIBE_INT(name, member, cxx_type, c_type, def, unit, range, doc) \
  v.integer(#name, c.member, unit, ::krbms::schema::Range range, doc);
#define KRBMS_CFG_DESCRIBE_FLAG(name, member, def, doc) v.flag(#name, c.member, doc);
/// The body of `template <class C, class V> void describe_fields(C& c, V& v)`.
#define KRBMS_CFG_DESCRIBE(FIELDS) \
  FIELDS(KRBMS_CFG_DESCRIBE_REAL, KRBMS_CFG_DESCRIBE_INT, KRBMS_CFG_DESCRIBE_FLAG, KRBMS_CFG_DESCRIBE_FLAG)

/// A config without members beyond its fields: the struct template `Config<S>`
/// and `schema::describe_fn(c, v)`, both from FIELDS.
#define KRBMS_DEFINE_CONFIG(Config, FIELDS, describe_fn) \
  template <class S>                                     \
  struct Config {                                        \
    KRBMS_CFG_MEMBERS(FIELDS)                            \
  };                                                     \
  namespace schema {                                     \
  template <class C, class V>                            \
  void describe_fn(C& c, V& v) {                         \
    KRBMS_CFG_DESCRIBE(FIELDS)                           \
  }                                                      \
  }
