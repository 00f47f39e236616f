#include "krbms/sim/schema.hpp"

#include <cmath>

#include "krbms/sim/validate.hpp"

namespace krbms::schema {

namespace {
void check_number(const std::string& where, const std::string& name, const Range& r, double x) {
  require_finite(where, name, x);
  if (!r.contains(x)) fail_field(where, name, x, "must be " + std::string(std::isfinite(r.lo) && std::isfinite(r.hi) ? "in " : "") + range_text(r, format_value));
}
}  // namespace

void check_value(const std::string& where, const FieldInfo& f, const Value& v) {
  switch (f.kind) {
    case Kind::kNumber: check_number(where, f.name, f.range, std::get<double>(v)); break;
    case Kind::kInteger: {
      const double x = std::holds_alternative<std::uint64_t>(v) ? static_cast<double>(std::get<std::uint64_t>(v))
                                                                : static_cast<double>(std::get<std::int64_t>(v));
      check_number(where, f.name, f.range, x);
      break;
    }
    case Kind::kNumbers: {
      const auto& xs = std::get<std::vector<double>>(v);
      for (std::size_t k = 0; k < xs.size(); ++k) require_finite(where, f.name + "[" + std::to_string(k) + "]", xs[k]);
      break;
    }
    case Kind::kFlag:
    case Kind::kChoice:
    case Kind::kText: break;
  }
}

}  // namespace krbms::schema

namespace krbms {

template <class To>
MethodParams<To> convert_params(const MethodParams<double>& p) {
  MethodParams<To> o;
  schema::assign(o, schema::values(p));
  return o;
}
template MethodParams<float> convert_params<float>(const MethodParams<double>&);
template MethodParams<double> convert_params<double>(const MethodParams<double>&);

}  // namespace krbms
