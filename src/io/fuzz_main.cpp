// krbms_fuzz: the libFuzzer targets in one binary (issue 25; cmake/fuzz.cmake
// builds it with clang++, sources compiled once for all four), the target
// chosen by the environment variable KRBMS_FUZZ_TARGET:
//   toml         the cell, scenario, fault and supervisor TOML loaders (src/io/toml_fuzz.cpp)
//   protocol     the charge-protocol parser (src/sim/protocol_fuzz.cpp)
//   drive_cycle  the drive-cycle CSV reader (src/sim/protocol_fuzz.cpp)
//   mat          the NASA RW MAT v5 reader (src/io/nasa_mat_fuzz.cpp)
//   csv          the NASA RW reader's CSV backend (src/io/nasa_mat_fuzz.cpp)
//   KRBMS_FUZZ_TARGET=mat build/fuzz/krbms_fuzz -max_total_time=60 CORPUS tests/fuzz/mat
// `make test` runs each for a short fixed time (ctest -R fuzz), `make fuzz`
// for FUZZ_SECONDS (docs/safety.md "Fuzzing").
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>

extern "C" int krbms_fuzz_toml(const std::uint8_t* data, std::size_t size);
extern "C" int krbms_fuzz_protocol(const std::uint8_t* data, std::size_t size);
extern "C" int krbms_fuzz_drive_cycle(const std::uint8_t* data, std::size_t size);
extern "C" int krbms_fuzz_mat(const std::uint8_t* data, std::size_t size);
extern "C" int krbms_fuzz_csv(const std::uint8_t* data, std::size_t size);

namespace {

struct Target {
  const char* name;
  int (*run)(const std::uint8_t*, std::size_t);
};
constexpr Target kTargets[] = {{"toml", krbms_fuzz_toml},
                               {"protocol", krbms_fuzz_protocol},
                               {"drive_cycle", krbms_fuzz_drive_cycle},
                               {"mat", krbms_fuzz_mat},
                               {"csv", krbms_fuzz_csv}};
int (*g_run)(const std::uint8_t*, std::size_t) = nullptr;

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  const char* want = std::getenv("KRBMS_FUZZ_TARGET");
  for (const Target& t : kTargets)
    if (want && std::strcmp(want, t.name) == 0) g_run = t.run;
  if (!g_run) {
    std::fprintf(stderr, "krbms_fuzz: set KRBMS_FUZZ_TARGET to one of toml, protocol, drive_cycle, mat, csv (it is %s%s%s)\n",
                 want ? "'" : "", want ? want : "unset", want ? "'" : "");
    std::exit(2);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) { return g_run(data, size); }
