// One translation unit compiled as the firmware core compiles the
// controllers (KRBMS_NO_AVX_DISPATCH; tests/CMakeLists.txt), in a namespace of
// its own so that its classes never meet the host library's of the same name
// (bindings/c/krbms_core.cpp does the same).
#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "core_layout.hpp"

#define krbms krbms_core_layout_test
#include "krbms/control/controllers.hpp"
#undef krbms

namespace core_layout {

Sizes core_sizes() noexcept {
  namespace k = krbms_core_layout_test;
  static_assert(!KRBMS_AVX_DISPATCH, "compiled as the core is: no AVX dispatch");
  Sizes s;
  s.kr = sizeof(k::KrController<double, k::KrHead::kReservoir>);
  s.kr_linear = sizeof(k::KrController<double, k::KrHead::kLinear>);
  s.kr_f32 = sizeof(k::KrController<float, k::KrHead::kReservoir>);
  s.kr_align = alignof(k::KrController<double, k::KrHead::kReservoir>);
  return s;
}

}  // namespace core_layout
