#include "krbms/study/rw_data.hpp"

#include <cctype>

namespace krbms::nasa {

const char* to_string(MatVersion v) {
  switch (v) {
    case MatVersion::kV73: return "MAT 7.3 (HDF5)";
    case MatVersion::kCsv: return "CSV";
    default: return "MAT level 5";
  }
}

std::string normalized_comment(const std::string& comment) {
  std::string out;
  bool space = false;
  for (unsigned char ch : comment) {
    if (std::isspace(ch)) {
      space = !out.empty();
      continue;
    }
    if (space) out += ' ';
    space = false;
    out += static_cast<char>(std::tolower(ch));
  }
  return out;
}

double Step::duration_s() const {
  if (relative_time_s.size() < 2) return 0.0;
  return relative_time_s.back() - relative_time_s.front();
}

}  // namespace krbms::nasa
