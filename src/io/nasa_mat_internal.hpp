// Internals shared by the MAT level 5 and the MAT 7.3 (HDF5) readers of
// nasa_mat.cpp / nasa_mat_v73.cpp. Not installed; not part of the API.
#pragma once
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "krbms/io/nasa_mat.hpp"

namespace krbms::nasa::detail {

/// deflate cannot expand data by more than ~1032:1 (zlib FAQ, "What is the
/// maximum compression ratio?"): bounds what a compressed variable can hold
/// before either reader allocates for it.
inline constexpr std::uint64_t kMaxInflateRatio = 1032;

/// The fields every element of data.step must have, in the order of FieldId.
enum FieldId : int { kComment, kType, kRelativeTime, kTime, kVoltage, kCurrent, kTemperature, kDate, kFieldCount };
inline constexpr const char* kFieldNames[kFieldCount] = {"comment", "type",    "relativeTime", "time",
                                                         "voltage", "current", "temperature",  "date"};
inline bool is_channel(int f) { return f >= kRelativeTime && f <= kTemperature; }
/// The channel vector of a step for a channel FieldId.
std::vector<double>& channel(Step& s, int f);

/// A reader of one file format: fills the raw step (strings and vectors,
/// classes checked) and leaves the sample checks to validate_step().
class Backend {
 public:
  virtual ~Backend() = default;
  /// Reads the next element into `out` (`type_raw` receives data.step(k).type).
  /// Returns false after the last one.
  virtual bool read_step(Step& out, std::string& type_raw) = 0;
};

/// "data.step(13).voltage" (step > 0) or "data.<field>" (step == 0).
std::string element_name(std::size_t step, const char* field);

}  // namespace krbms::nasa::detail

namespace krbms::nasa {

struct StepReader::Impl {
  MatFileInfo info;
  ReaderLimits limits;
  std::vector<std::string> warnings;
  std::size_t warning_count = 0;
  std::size_t empty_steps = 0;
  std::size_t temperature_nan_steps = 0;
  std::size_t steps_read = 0;
  std::size_t largest_step_bytes = 0;
  bool finished = false;
  std::string type_raw;
  std::unique_ptr<detail::Backend> backend;

  void warn(const std::string& w) {
    ++warning_count;
    if (warnings.size() < limits.max_warnings) warnings.push_back(w);
  }
  /// "<file>: <what>" — every message starts with the file.
  std::string at(const std::string& what) const { return info.path + ": " + what; }
};

namespace detail {
/// Opens a MAT 7.3 file with libhdf5 (nasa_mat_v73.cpp); fills im.info.
std::unique_ptr<Backend> open_v73(StepReader::Impl& im);
/// Reads at most n bytes into dst; 0 only at the end.
using ByteReader = std::function<std::size_t(char* dst, std::size_t n)>;
/// The CSV backend (nasa_csv.cpp) over `read`, after the `head` bytes already
/// read from the start of the file; reads the metadata and header rows and fills im.info.
std::unique_ptr<Backend> open_csv(StepReader::Impl& im, std::string head, ByteReader read);
}  // namespace detail

}  // namespace krbms::nasa
