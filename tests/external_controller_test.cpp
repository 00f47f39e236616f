// SimRequest::controller (the hook the Python bindings use): a caller-owned
// controller runs in simulate()'s own loop, so it sees exactly the readings a
// built-in method sees.
#include <gtest/gtest.h>

#include <cstring>

#include "krbms/control/konly.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "test_support.hpp"

namespace krbms {
namespace {

SimRequest external_request(const std::string& method) {
  SimRequest r;
  r.cell = builtin_cell("RW3");
  r.scenario = builtin_scenario("S5");
  r.method = method;
  r.noise_seed = 17;
  r.record_trace = true;
  return r;
}

/// Counts reset() calls around a real K-only.
class CountingKOnly final : public Controller<double> {
 public:
  CountingKOnly(const EcmModel<double>& m, const ChargeContext<double>& c) : inner_(m, c) {}
  void reset() noexcept override {
    ++resets;
    inner_.reset();
  }
  StepResult<double> step(const Measurement<double>& m) noexcept override { return inner_.step(m); }
  ControllerCounters counters() const noexcept override { return inner_.counters(); }
  Estimates<double> estimates() const noexcept override { return inner_.estimates(); }
  int resets = 0;

 private:
  KOnlyController<double> inner_;
};

using test::bit_identical;

TEST(ExternalController, RunsInTheSameLoopBitIdentically) {
  const SimRequest builtin = external_request("konly");
  CountingKOnly ext(believed_model(builtin.cell, builtin.scenario), charge_context(builtin.cell, builtin.scenario));
  SimRequest r = external_request("my-konly");  // only a label now
  r.controller = &ext;
  const SimResult a = simulate(builtin), b = simulate(r), c = simulate(r);
  ASSERT_EQ(a.trace.size(), b.trace.size());
  EXPECT_TRUE(bit_identical(a.trace, b.trace));
  EXPECT_EQ(a.record.ov_mv, b.record.ov_mv);
  EXPECT_EQ(a.record.t80_s, b.record.t80_s);
  EXPECT_EQ(b.record.method, "my-konly");
  // reset() before each charge: the reused controller replays the same charge.
  EXPECT_EQ(ext.resets, 2);
  EXPECT_TRUE(bit_identical(b.trace, c.trace));
}

TEST(ExternalController, RefusesSinglePrecision) {
  CountingKOnly ext(believed_model(builtin_cell("RW3"), builtin_scenario("S5")),
                    charge_context(builtin_cell("RW3"), builtin_scenario("S5")));
  SimRequest r = external_request("x");
  r.controller = &ext;
  r.scalar = Scalar::kFloat;
  EXPECT_THROW(simulate(r), UsageError);
}

}  // namespace
}  // namespace krbms
