// The controllers' sizes as the firmware core compiles them (core_layout.cpp).
#pragma once
#include <cstddef>

namespace core_layout {

/// sizeof of each controller class in the core's configuration: no AVX
/// dispatch (KRBMS_NO_AVX_DISPATCH, cmake/core.cmake), so without the host
/// library's cache-line alignment of the K-R state (KRBMS_HOT_ALIGN,
/// krbms/base/simd.hpp). The C API's krbms_state_bytes reports these.
struct Sizes {
  std::size_t kr = 0, kr_linear = 0, kr_f32 = 0;
  std::size_t kr_align = 0;  ///< alignof the K-R controller there
};
Sizes core_sizes() noexcept;

}  // namespace core_layout
