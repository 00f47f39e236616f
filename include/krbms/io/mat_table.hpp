// Tables as MATLAB files (issue 18: traces and runs for BMS engineers who
// live in MATLAB). One variable, a 1x1 struct whose fields are the table's
// columns, each an N x 1 double vector or an N x 1 cell array of char rows:
//   s = load('run.mat'); plot(s.trace.time_s, s.trace.v_true_V)
//   T = struct2table(s.runs);          % one row per run
// Written with libmatio as MAT v5 (readable by MATLAB, Octave and
// scipy.io.loadmat), atomically (io/atomic_file.hpp) and bit-reproducibly:
// the 116-byte header text is fixed (no creation date).
#pragma once
#include <cctype>
#include <string>
#include <vector>

namespace krbms {

struct MatColumn {
  std::string name;                 ///< a MATLAB field name: a letter, then letters, digits, '_'; <= 63 chars
  std::vector<double> numbers;      ///< the column when numeric
  std::vector<std::string> texts;   ///< the column when text (then `numbers` is empty)
  bool text = false;
};

/// True when this build writes MAT files (built with libmatio, KRBMS_WITH_MATIO).
bool mat_export_built();

/// True when `path` ends in ".mat" (case-insensitive): the file-name rule of --trace.
inline bool is_mat_path(const std::string& path) {
  if (path.size() < 4) return false;
  std::string ext = path.substr(path.size() - 4);
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".mat";
}

/// Writes the columns as struct `var` to `path`. Throws UsageError for an
/// invalid variable or field name or columns of unequal length, InputError
/// naming the path when it cannot be written (as write_file_atomic) or when
/// this build has no libmatio.
void write_mat_table(const std::string& path, const std::string& var, const std::vector<MatColumn>& columns);

}  // namespace krbms
