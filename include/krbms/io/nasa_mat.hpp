// Reader for the NASA Randomized Battery Usage (RW) MATLAB files (spec §6;
// Bole, Kulkarni & Daigle 2014): a top-level struct `data` with `procedure`
// and `description` strings and a 1xN struct array `step` whose elements hold
// `comment`, `type` ('C', 'D', 'R'), `relativeTime`, `time`, `voltage`,
// `current`, `temperature` (1xn double rows) and `date` (string).
//
// The reader streams: it walks data.step one element at a time and holds only
// the element it is returning (buffers are reused between calls), so its
// memory is bounded by the largest step, never by the file (docs/nasa.md).
//   * MAT level 5 (uncompressed and zlib-compressed "-v7" variables): parsed
//     here from the MathWorks "MAT-File Format" layout, inflating with zlib;
//   * MAT 7.3 (HDF5 with a 512-byte MAT user block): read with libhdf5, one
//     referenced dataset at a time.
// libmatio 1.5.23 (the Debian build) reads both formats, but only by building
// the whole struct-array tree first (v5: ~2 KB of metadata per step, v7.3:
// quadratic time; a compressed v5 struct array comes back with missing
// fields), so it is used to *write* RW files (nasa_mat_writer.hpp) and as an
// independent oracle in the tests, not to read them. See docs/nasa.md.
//
// Every problem is an InputError whose message names the file, the element
// (MATLAB notation, 1-based: data.step(13).voltage) and what is wrong.
#pragma once
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "krbms/study/rw_data.hpp"

namespace krbms::nasa {

/// Streams data.step of an RW file. Not copyable; one pass.
class StepReader {
 public:
  /// Opens `path`, checks the MAT header (version, byte order), finds `data`
  /// and `data.step` and checks its fields. Throws InputError otherwise.
  explicit StepReader(const std::string& path, ReaderLimits limits = {});
  /// The same over bytes in memory (tests and the fuzzer; MAT level 5 only).
  StepReader(const void* data, std::size_t size, const std::string& name, ReaderLimits limits = {});
  ~StepReader();
  StepReader(const StepReader&) = delete;
  StepReader& operator=(const StepReader&) = delete;

  const MatFileInfo& info() const;

  /// Reads the next element of data.step into `out` (its buffers are reused)
  /// and validates it: every channel a real double vector, all of one length,
  /// finite (a temperature channel that is NaN throughout is accepted with a
  /// warning), relativeTime and time non-decreasing. A step whose channels are
  /// all empty is returned with samples() == 0 (a known quirk of the files).
  /// Returns false after the last step. Throws InputError naming the step.
  bool next(Step& out);

  /// Warnings so far (at most limits.max_warnings; warning_count() counts all).
  const std::vector<std::string>& warnings() const;
  std::size_t warning_count() const;
  /// Steps returned so far whose channels were all empty.
  std::size_t empty_steps() const;
  /// Bytes of the largest step returned so far (5 channels x 8 bytes x samples).
  std::size_t largest_step_bytes() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace krbms::nasa
