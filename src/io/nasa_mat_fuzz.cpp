// libFuzzer entry for the NASA RW .mat reader (MAT level 5, plain and
// zlib-compressed), dispatched by src/io/fuzz_main.cpp (krbms_fuzz,
// cmake/fuzz.cmake); seeds in tests/fuzz/mat (`krbms_nasa_bench corpus`). Any input
// must end in steps or an InputError: a crash, a sanitizer report, a leak or
// an allocation above -malloc_limit_mb is a bug. MAT 7.3 input is refused by
// the in-memory reader (it goes to libhdf5, which is not fuzzed here).
#include <cstddef>
#include <cstdint>

#include "krbms/sim/error.hpp"
#include "krbms/io/nasa_mat.hpp"

namespace {

int read_all(const std::uint8_t* data, std::size_t size, const char* name) {
  try {
    krbms::nasa::StepReader reader(data, size, name);
    krbms::nasa::Step step;
    std::size_t n = 0;
    while (reader.next(step) && ++n < 1000000) {
    }
  } catch (const krbms::InputError&) {
  }
  return 0;
}

}  // namespace

extern "C" int krbms_fuzz_mat(const std::uint8_t* data, std::size_t size) { return read_all(data, size, "fuzz.mat"); }
/// The CSV backend (a name ending in .csv; seeds in tests/fuzz/csv).
extern "C" int krbms_fuzz_csv(const std::uint8_t* data, std::size_t size) { return read_all(data, size, "fuzz.csv"); }
