// Runtime choice of the x86-64 vector width for the K-R kernels (ridge.hpp).
//
// The build targets the baseline x86-64 (SSE2, no -march): the binary runs,
// and gives the same results, on every x86-64 machine. A few kernels also
// have an AVX form (256-bit vectors), chosen at run time when the CPU and
// the OS support AVX. Both forms do the same IEEE operations on every entry
// in the same order -- only more lanes at a time; AVX alone has no fused
// multiply-add (that is FMA, never enabled here), and reductions keep their
// order -- so the results are bit-identical whichever runs (tested: the
// kernels against the plain loop and Eigen, and whole K-R charges traced with
// AVX on and off). Set KRBMS_NO_AVX=1 in the environment to
// force the baseline form (the check a user can run: the outputs must not
// change).
#pragma once

#if !defined(EIGEN_DONT_VECTORIZE) && defined(__x86_64__) && defined(__GNUC__) && !defined(__AVX__) && \
    !defined(KRBMS_NO_AVX_DISPATCH)
#define KRBMS_AVX_DISPATCH 1
#include <atomic>
#include <cstdlib>
#include <cstring>
#define KRBMS_TARGET_AVX __attribute__((target("avx")))
/// The K-R state the AVX kernels stream through (the window's statistics,
/// the reservoir, the weights) on cache-line boundaries: 32-byte accesses
/// then split a line only where the packed layout puts them off a 32-byte
/// boundary, the same few on every run. Without it the split count, and the
/// step's time, depended on where the heap put the controller (98-131 ns a
/// step over the four 16-byte offsets of a 64-byte line).
#define KRBMS_HOT_ALIGN alignas(64)
#else
#define KRBMS_AVX_DISPATCH 0
#define KRBMS_HOT_ALIGN
#endif

namespace krbms::simd {

#if KRBMS_AVX_DISPATCH
/// -1 not decided yet, 0 baseline, 1 AVX (constant-initialized: no guard).
inline std::atomic<int>& avx_state() noexcept {
  static std::atomic<int> state{-1};
  return state;
}

/// Whether the AVX kernels run: the CPU and OS support AVX (libgcc checks
/// the CPUID bit and that the OS saves the 256-bit registers) and
/// KRBMS_NO_AVX is unset or "0". Decided once; a relaxed load afterwards.
inline bool avx() noexcept {
  int s = avx_state().load(std::memory_order_relaxed);
  if (s < 0) {
    __builtin_cpu_init();
    const char* off = std::getenv("KRBMS_NO_AVX");
    const bool forced_off = off != nullptr && off[0] != '\0' && std::strcmp(off, "0") != 0;
    s = __builtin_cpu_supports("avx") && !forced_off ? 1 : 0;
    avx_state().store(s, std::memory_order_relaxed);
  }
  return s == 1;
}

/// Tests: turn the AVX kernels off or back on (on only where supported).
/// Not for use while another thread steps a controller.
inline void set_avx(bool on) noexcept {
  __builtin_cpu_init();
  avx_state().store(on && __builtin_cpu_supports("avx") ? 1 : 0, std::memory_order_relaxed);
}
/// Whether this CPU could run the AVX kernels at all.
inline bool avx_supported() noexcept {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx");
}
#else
inline bool avx() noexcept { return false; }
inline void set_avx(bool) noexcept {}
inline bool avx_supported() noexcept { return false; }
#endif

}  // namespace krbms::simd
