#include "krbms/study/rw_data.hpp"

namespace krbms::nasa {

const char* to_string(MatVersion v) { return v == MatVersion::kV73 ? "MAT 7.3 (HDF5)" : "MAT level 5"; }

double Step::duration_s() const {
  if (relative_time_s.size() < 2) return 0.0;
  return relative_time_s.back() - relative_time_s.front();
}

}  // namespace krbms::nasa
