// Zero heap allocations in every controller's step: global operator new is
// replaced by a counting one (its own executable, so nothing else is affected).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <limits>
#include <memory>
#include <new>

#include "krbms/control/supervisor.hpp"
#include "krbms/sim/controller_factory.hpp"
#include "../test_support.hpp"

// The replaced operators pair new -> malloc with delete -> free, which GCC's
// -Wmismatched-new-delete cannot see through once they are inlined.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif

namespace {
std::atomic<long> g_allocs{0};
}

void* operator new(std::size_t n) {
  g_allocs.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  g_allocs.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new(std::size_t n, std::align_val_t a) {
  g_allocs.fetch_add(1, std::memory_order_relaxed);
  const std::size_t al = static_cast<std::size_t>(a);
  if (void* p = std::aligned_alloc(al, (n + al - 1) / al * al)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace krbms {
namespace {

template <class S>
void expect_no_allocation_in_step() {
  const EcmModel<S> m = convert_model<S>(test::model());
  const ChargeContext<S> ctx = convert_context<S>(test::context());
  for (const auto& info : methods()) {
    if (info.needs_plant) continue;  // the oracle reads the plant, not sensors
    auto c = make_controller<S>(info.name, m, ctx, test::params_for<S>(info.name));
    Measurement<S> x;
    x.temp_c = S(25);
    long before = g_allocs.load();
    std::uint32_t refits_seen = 0;
    for (int n = 0; n < 200; ++n) {  // 200 steps: 20 refits for the K-R family
      x.time_s = S(n);
      x.v_volt = S(3.9 + 0.0015 * n);
      x.soc = S(0.5 + 0.001 * n);
      const auto o = c->step(x);
      refits_seen += (o.flags & kFlagRefit) ? 1u : 0u;
    }
    c->reset();
    EXPECT_EQ(g_allocs.load() - before, 0) << info.name << " allocated in step/reset";
    if (info.name.rfind("kr", 0) == 0 && info.name != "kr_frozen") {
      EXPECT_EQ(refits_seen, 20u) << info.name;  // the refit path was exercised
    }
  }
}

/// The same with every controller inside the safety supervisor (issue 8),
/// through its checks, its derating and its latch.
template <class S>
void expect_no_allocation_in_supervised_step() {
  const EcmModel<S> m = convert_model<S>(test::model());
  const ChargeContext<S> ctx = convert_context<S>(test::context());
  const SupervisorConfig<S> cfg = supervisor_defaults(m, ctx, S(0.002), S(0.05), S(0.5), S(0.005));
  for (const auto& info : methods()) {
    if (info.needs_plant) continue;
    auto c = make_controller<S>(info.name, m, ctx, test::params_for<S>(info.name));
    auto sup = std::make_unique<Supervisor<S>>(*c, m, ctx, cfg);
    Measurement<S> x;
    S applied = 0;
    long before = g_allocs.load();
    for (int n = 0; n < 200; ++n) {
      x.time_s = S(n);
      x.v_volt = S(3.9 + 0.0015 * n);
      x.i_amp = applied + S(0.001 * (n % 3));
      x.temp_c = S(25 + 0.01 * (n % 2));
      x.soc = S(0.5 + 0.001 * n);
      if (n == 150) x.v_volt = S(4.6);  // one spike: held, not latched
      if (n == 190) x.temp_c = std::numeric_limits<S>::quiet_NaN();  // latched from here on
      applied = sup->step(x).current_a;
    }
    const bool latched = sup->status().latched;
    sup->reset();
    EXPECT_EQ(g_allocs.load() - before, 0) << info.name << " allocated in a supervised step/reset";
    EXPECT_TRUE(latched) << info.name << ": the latch path was exercised";
    EXPECT_FALSE(sup->status().latched);
  }
}

TEST(NoAllocation, CounterSeesAnAllocation) {
  const long before = g_allocs.load();
  auto* p = new int(3);
  EXPECT_EQ(g_allocs.load() - before, 1);
  delete p;
}

TEST(NoAllocation, EveryControllerStepDouble) { expect_no_allocation_in_step<double>(); }
TEST(NoAllocation, EveryControllerStepFloat) { expect_no_allocation_in_step<float>(); }
TEST(NoAllocation, EverySupervisedControllerStepDouble) { expect_no_allocation_in_supervised_step<double>(); }
TEST(NoAllocation, EverySupervisedControllerStepFloat) { expect_no_allocation_in_supervised_step<float>(); }

}  // namespace
}  // namespace krbms
