// Real NASA data (issue 16): the pulse and average OCV, the dynamic fit of
// R0..C2, `krbms validate`, against the digital twin (known truth) and, when
// ../shared/data/nasa/RW26.mat exists, against the real file and its README.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "krbms/io/nasa_mat.hpp"
#include "krbms/io/nasa_mat_writer.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/report/calibration_report.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/plant.hpp"
#include "krbms/study/calibrate.hpp"
#include "krbms/study/calibrate_fit.hpp"
#include "krbms/study/calibrate_twin.hpp"
#include "krbms/study/twin_validation.hpp"
#include "test_support.hpp"

#ifndef KRBMS_CLI
#error "KRBMS_CLI must be defined as the path of the built krbms binary"
#endif
#ifndef KRBMS_SOURCE_DIR
#error "KRBMS_SOURCE_DIR must be defined as the project's source folder"
#endif

namespace {

namespace fs = std::filesystem;
using krbms::nasa::Step;

/// The full RW26 file, relative to the repository root (docs/nasa.md).
std::string rw26_path() { return (fs::path(KRBMS_SOURCE_DIR) / ".." / "shared" / "data" / "nasa" / "RW26.mat").string(); }
bool have_rw26() { return fs::exists(rw26_path()); }
std::string repo_file(const std::string& rel) { return (fs::path(KRBMS_SOURCE_DIR) / rel).string(); }
#define SKIP_WITHOUT_RW26() \
  if (!have_rw26()) GTEST_SKIP() << "../shared/data/nasa/RW26.mat is not present (a fresh clone): full-file test skipped"

double rms_diff(const krbms::OcvTable& a, const krbms::OcvTable& b, double lo = 0.05, double hi = 0.95) {
  double s = 0;
  int n = 0;
  for (int k = 0; k <= 90; ++k, ++n) {
    const double x = lo + (hi - lo) * k / 90.0;
    const double d = krbms::ocv_at(a, x) - krbms::ocv_at(b, x);
    s += d * d;
  }
  return std::sqrt(s / n);
}

class RealDataTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = ::testing::TempDir();
    if (tmpl.empty() || tmpl.back() != '/') tmpl += '/';
    tmpl += "krbms_realdata_test_XXXXXX";
    std::vector<char> buf(tmpl.begin(), tmpl.end());
    buf.push_back('\0');
    ASSERT_NE(::mkdtemp(buf.data()), nullptr);
    dir_ = buf.data();
  }
  void TearDown() override {
    std::error_code ec;
    if (!dir_.empty()) fs::remove_all(dir_, ec);
  }
  std::string file(const std::string& name) const { return (dir_ / name).string(); }

  /// A twin file with a pulsed-load test after the first reference cycle.
  std::string pulse_twin(double sigma_v, krbms::TwinTruth* truth = nullptr, std::uint64_t seed = 7,
                         const krbms::CellParams* cell = nullptr) {
    krbms::TwinProtocol p;
    if (cell) p.cell = *cell;
    p.cycle_soh = {1.0, 0.99, 0.98};
    p.random_walk_steps = 24;
    p.pulsed_load_test = true;
    p.sigma_v_v = sigma_v;
    p.seed = seed;
    krbms::nasa::RwFile f;
    const krbms::TwinTruth t = krbms::generate_twin_steps(p, [&](const Step& s) { f.steps.push_back(s); });
    if (truth) *truth = t;
    const std::string path = file("pulse_twin.mat");
    krbms::nasa::write_rw_mat(path, f, krbms::nasa::MatWriteFormat::kV5Compressed);
    return path;
  }

  fs::path dir_;
};

struct CliRun {
  int code = -1;
  std::string out;
};

CliRun run_cli(const std::string& args) {
  const std::string cmd = std::string(KRBMS_CLI) + " " + args + " 2>&1";
  CliRun r;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int st = ::pclose(p);
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

// ============================================================== the plant takes both signs
TEST(RealDataPlant, DischargeCurrentIsIntegratedNotClamped) {
  const krbms::CellParams cell = krbms::twin_test_cell();
  krbms::PlantConditions cond;
  const krbms::TheveninPlant plant(cell, cond);
  krbms::PlantState x = plant.initial_state(0.6);
  const double i = -3.0, dt = 10.0;  // discharge
  const krbms::Resistances r = plant.resistances(x);
  plant.step(x, i, dt);
  // Closed forms: SOC falls by |I| dt / (3600 Q); V1 = R1 I (1 - exp(-dt / (R1 C1))).
  EXPECT_NEAR(x.soc, 0.6 + i * dt / (3600.0 * cell.q_fresh_ah), 1e-12);
  EXPECT_NEAR(x.v1_volt, r.r1_ohm * i * (1 - std::exp(-dt / (r.r1_ohm * cell.c1_farad))), 1e-12);
  EXPECT_LT(x.v2_volt, 0.0);
  const double v = plant.terminal_voltage(x, i);
  EXPECT_LT(v, plant.ocv(x.soc));  // below the OCV under discharge
}

// ============================================================== pulse OCV on the twin
TEST_F(RealDataTest, PulseOcvRecoversTheTwinsOcv) {
  const std::string path = pulse_twin(0.001);
  const krbms::CalibrationResult r = krbms::calibrate_nasa_file(path);
  ASSERT_FALSE(r.ocv_pulse.soc.empty());
  EXPECT_EQ(r.ocv_method, krbms::OcvMethod::kPulse) << "auto must pick pulse when the file has a pulsed-load test";
  EXPECT_EQ(r.cell.ocv.v_volt, r.ocv_pulse.v_volt);
  const krbms::OcvTable truth = krbms::twin_test_cell().ocv;
  const double rms = rms_diff(r.ocv_pulse, truth);
  std::printf("[ twin pulse ] %zu rests, OCV rms %.2f mV; average %.2f mV, rc %.2f mV, paper %.2f mV\n", r.pulse.points.size(),
              rms * 1e3, rms_diff(r.ocv_average, truth) * 1e3, rms_diff(r.ocv_rc, truth) * 1e3,
              rms_diff(r.ocv_paper, truth) * 1e3);
  EXPECT_LT(rms, 0.003);
}

TEST(RealDataPulse, RestExtrapolationFindsTheAsymptoteOfAnExponentialTail) {
  // v = 3.8 - 20 mV exp(-t / 600 s), 20 min at 10 s: the last sample is
  // 2.7 mV short of 3.8 V; the tail fit must land within 0.2 mV.
  std::vector<double> t, v;
  for (int k = 0; k <= 120; ++k) {
    t.push_back(10.0 * k);
    v.push_back(3.8 - 0.020 * std::exp(-t.back() / 600.0));
  }
  double tau = 0;
  const double e = krbms::extrapolate_rest(t, v, &tau);
  EXPECT_GT(3.8 - v.back(), 0.0025);
  EXPECT_NEAR(e, 3.8, 2e-4);
  EXPECT_NEAR(tau, 600.0, 60.0);
  // A flat tail is left as it is.
  std::vector<double> flat(t.size(), 3.7);
  EXPECT_DOUBLE_EQ(krbms::extrapolate_rest(t, flat, &tau), 3.7);
}

TEST_F(RealDataTest, DynamicFitRecoversTheTwinsResistances) {
  // The built-in RW9 (no OCV knee: the pulses end on a smooth OCV).
  const krbms::CellParams c = krbms::builtin_cell("RW9", krbms::kLiteratureCellSet);
  krbms::TwinTruth truth;
  const std::string path = pulse_twin(0.001, &truth, 7, &c);
  const krbms::CalibrationResult r = krbms::calibrate_nasa_file(path);
  ASSERT_TRUE(r.dynamic.fitted) << r.dynamic.note;
  std::printf("[ twin fit ] R0 %+.2f %%, R1 %+.2f %%, C1 %+.2f %%, R2 %+.2f %%, C2 %+.2f %%, RMSE %.3f mV\n",
              100 * (r.dynamic.r0_ohm / c.r0_ohm - 1), 100 * (r.dynamic.r1_ohm / c.r1_ohm - 1),
              100 * (r.dynamic.c1_farad / c.c1_farad - 1), 100 * (r.dynamic.r2_ohm / c.r2_ohm - 1),
              100 * (r.dynamic.c2_farad / c.c2_farad - 1), r.dynamic.rmse_v * 1e3);
  EXPECT_NEAR(r.dynamic.r0_ohm, c.r0_ohm, 0.03 * c.r0_ohm);
  EXPECT_NEAR(r.dynamic.r1_ohm + r.dynamic.r2_ohm, c.r1_ohm + c.r2_ohm, 0.10 * (c.r1_ohm + c.r2_ohm));
  // 1 mV noise plus the pulse OCV between its 14 rests (PCHIP, 1.1 mV RMS on the knee cell, more on RW9).
  EXPECT_LT(r.dynamic.rmse_v, 0.005);
  // The cell holds fresh values: the fit's, divided by the twin's ageing
  // factor at the SOH of the pulsed-load test's cycle (A2).
  const double soh_fit = r.pulse.capacity_ah / r.q_fresh_ah;
  EXPECT_NEAR(r.cell.r0_ohm * (1 + r.cell.r0_growth_at_soh80 * (1 - soh_fit) / 0.2), r.dynamic.r0_ohm, 1e-12);
  EXPECT_NEAR(r.cell.r2_ohm * (1 + r.cell.rrc_growth_at_soh80 * (1 - soh_fit) / 0.2), r.dynamic.r2_ohm, 1e-12);
}

// ============================================================== validate on the twin
TEST_F(RealDataTest, ValidateOnTheTwinsOwnFileIsBelowItsVoltageNoise) {
  // The built-in RW9 (no OCV knee at SOC 0, where the window starts), at
  // its known SOH 1 (a reference discharge of RW9 does not reach SOC 0).
  const double sigma = 0.002;
  const krbms::CellParams truth = krbms::builtin_cell("RW9", krbms::kLiteratureCellSet);
  const std::string path = pulse_twin(sigma, nullptr, 11, &truth);
  krbms::ValidationOptions o;
  o.soh = 1.0;
  const krbms::ValidationResult v = krbms::validate_nasa_file(path, truth, o);
  std::printf("[ twin validate ] data.step(%zu..%zu), %zu samples, rmse %.3f mV, max %.2f mV (noise %.1f mV)\n", v.first_step,
              v.last_step, v.samples, v.rmse_v * 1e3, v.max_abs_v * 1e3, sigma * 1e3);
  ASSERT_GT(v.samples, 1000u);
  EXPECT_GT(v.charge_out_ah, 0.1);
  EXPECT_GT(v.charge_in_ah, 0.1);  // the twin's random walk charges too: both signs are driven
  EXPECT_LT(v.rmse_v, 1.05 * sigma);
  // A wrong twin (R0 + 30 %) is seen.
  krbms::CellParams wrong = truth;
  wrong.r0_ohm *= 1.3;
  const krbms::ValidationResult w = krbms::validate_nasa_file(path, wrong, o);
  EXPECT_GT(w.rmse_v, 2 * sigma);
}

TEST_F(RealDataTest, ValidateDrivesATwinsHysteresisAndSocTablesFromTheBranchItRestsOn) {
  // issue 28 item 1: a twin file written by a plant with hysteresis and
  // SOC-dependent resistances validates at its noise against the same cell
  // (the validator starts on the branch the last step left and takes the
  // SOC from the rest voltage minus M h), and is seen to differ without them.
  const double sigma = 0.002;
  krbms::CellParams truth = krbms::builtin_cell("RW9", krbms::kLiteratureCellSet);
  truth.hyst_m_volt = 0.015;
  truth.hyst_gamma = 60.0;  // a branch is reached within ~0.05 SOC (Plett 2015 fits LFP/NMC at 10-100)
  truth.rsoc_soc = {0.0, 0.3, 1.0};
  truth.rsoc_r0_factor = {1.6, 1.0, 1.2};
  truth.rsoc_r1_factor = {2.0, 1.0, 1.0};
  truth.rsoc_r2_factor = {1.5, 1.0, 1.3};
  const std::string path = pulse_twin(sigma, nullptr, 11, &truth);
  krbms::ValidationOptions o;
  o.soh = 1.0;
  const krbms::ValidationResult v = krbms::validate_nasa_file(path, truth, o);
  std::printf("[ hysteresis twin ] rmse %.3f mV against its own cell (noise %.1f mV)\n", v.rmse_v * 1e3, sigma * 1e3);
  EXPECT_LT(v.rmse_v, 1.05 * sigma);
  // The rest / load split: the rest samples are the window's samples at |I| <= 10 mA, counted here
  // from the file, and the two RMSEs recombine into the whole.
  std::size_t rest = 0, all = 0;
  {
    krbms::nasa::StepReader reader(path);
    Step s;
    while (reader.next(s))
      if (s.number >= v.first_step && s.number <= v.last_step)
        for (double i : s.current_a) rest += std::fabs(i) <= 0.01, ++all;
  }
  EXPECT_EQ(v.samples, all);
  EXPECT_EQ(v.rest_samples, rest);
  EXPECT_GT(v.rest_samples, 100u);
  EXPECT_EQ(v.rest_samples + v.load_samples, v.samples);
  EXPECT_NEAR(std::hypot(v.rmse_rest_v * std::sqrt(double(v.rest_samples)), v.rmse_load_v * std::sqrt(double(v.load_samples))),
              v.rmse_v * std::sqrt(double(v.samples)), 1e-9);
  krbms::CellParams no_hyst = truth;
  no_hyst.hyst_m_volt = 0.0;
  no_hyst.hyst_gamma = 0.0;
  EXPECT_GT(krbms::validate_nasa_file(path, no_hyst, o).rmse_v, 2 * sigma);
  krbms::CellParams no_tables = truth;
  no_tables.rsoc_soc.clear(), no_tables.rsoc_r0_factor.clear(), no_tables.rsoc_r1_factor.clear(),
      no_tables.rsoc_r2_factor.clear();
  EXPECT_GT(krbms::validate_nasa_file(path, no_tables, o).rmse_v, 1.5 * sigma);
}

// issue 28: calibrate --fit-steps (the declared-window fit).
/// The fit's windows from a twin whose truth is `truth`: each random-walk run
/// of three cycles (SOH 1, 0.99, 0.98) after a 6-h rest, 1 mV of voltage noise,
/// built as krbms validate builds its window (SOC from the rest's last five
/// voltages, the branch of the last step with current, the ageing factors).
std::vector<krbms::FitSegment> twin_random_walk_windows(const krbms::CellParams& truth, double sigma) {
  krbms::TwinProtocol p;
  p.cell = truth;
  p.cycle_soh = {1.0, 0.99, 0.98};
  p.random_walk_steps = 24;
  p.rest_post_discharge_s = 6 * 3600.0;  // relaxed (tau2 of the test cell ~ 1 h) as validate's start assumes
  p.discharge_positive = false;  // charge positive, as the fit takes it
  p.sigma_v_v = sigma;
  p.seed = 5;
  std::vector<Step> steps;
  krbms::generate_twin_steps(p, [&](const Step& s) { steps.push_back(s); });
  std::vector<krbms::FitSegment> segs;
  int branch = 0;
  for (std::size_t k = 1; k < steps.size(); ++k) {
    const bool rw = steps[k].comment.find("random walk") != std::string::npos;
    if (rw && steps[k - 1].comment.find("random walk") == std::string::npos && steps[k - 1].type == 'R') {
      krbms::FitSegment seg;
      const Step& rest = steps[k - 1];
      double v = 0;
      for (std::size_t j = rest.samples() - 5; j < rest.samples(); ++j) v += rest.voltage_v[j] / 5;
      seg.v_rest_v = v;
      seg.hyst_branch = branch;
      const double soh = p.cycle_soh[segs.size()];
      seg.capacity_ah = truth.q_fresh_ah * soh;
      seg.r0_age = 1 + truth.r0_growth_at_soh80 * (1 - soh) / 0.2;  // A2, as TheveninPlant
      seg.rrc_age = 1 + truth.rrc_growth_at_soh80 * (1 - soh) / 0.2;
      segs.push_back(seg);
    }
    if (rw && !segs.empty()) segs.back().steps.push_back(steps[k]);
    if (steps[k].type == 'C') branch = 1;
    else if (steps[k].type == 'D') branch = -1;
  }
  return segs;
}

/// The declared-window fit of a structured twin, on twin_random_walk_windows
/// of it: with the structure `st` in the model and without it (both started
/// at R0 + 30 %).
struct StructureFits {
  std::size_t windows = 0;
  krbms::TheveninFit fit, plain;
};
StructureFits fit_twin_structure(const krbms::CellParams& truth, const krbms::FitStructure& st, double sigma) {
  const std::vector<krbms::FitSegment> segs = twin_random_walk_windows(truth, sigma);
  StructureFits out;
  out.windows = segs.size();
  if (segs.empty()) return out;
  out.fit = krbms::fit_thevenin(segs, truth, truth.r0_ohm * 1.3, st);
  out.plain = krbms::fit_thevenin(segs, truth, truth.r0_ohm * 1.3);
  return out;
}

TEST_F(RealDataTest, DeclaredWindowFitRecoversATwinsHysteresis) {
  // The fit alone (fit_thevenin on windows built here, the truth's OCV): a
  // twin whose truth has hysteresis; M, gamma and R0 come back.
  const double sigma = 0.001;
  krbms::CellParams truth = krbms::TwinProtocol{}.cell;
  truth.hyst_m_volt = 0.015;
  truth.hyst_gamma = 40.0;
  krbms::FitStructure st;
  st.hysteresis = true;
  const StructureFits fits = fit_twin_structure(truth, st, sigma);
  ASSERT_EQ(fits.windows, 3u);
  const krbms::TheveninFit& fit = fits.fit;
  ASSERT_TRUE(fit.fitted) << fit.note;
  std::printf("[ declared fit ] RMSE %.3f mV; M %.2f mV (truth 15), gamma %.1f (truth 40); R0 %+.2f %%, R1 %+.1f %%\n",
              fit.rmse_v * 1e3, fit.hyst_m_volt * 1e3, fit.hyst_gamma, 100 * (fit.r0_ohm / truth.r0_ohm - 1),
              100 * (fit.r1_ohm / truth.r1_ohm - 1));
  // 2.0 mV here against 1 mV of noise: every run starts at SOC ~0.001, in the
  // test cell's OCV knee, where the twin's SOC leaves [0, 1] and validate's
  // (and so the fit's) is clamped; the truth itself scores 1.3 mV there without hysteresis.
  EXPECT_LT(fit.rmse_v, 2.5 * sigma);
  EXPECT_NEAR(fit.hyst_m_volt, truth.hyst_m_volt, 0.1 * truth.hyst_m_volt);
  EXPECT_NEAR(std::log(fit.hyst_gamma), std::log(truth.hyst_gamma), std::log(1.3));
  EXPECT_NEAR(fit.r0_ohm, truth.r0_ohm, 0.03 * truth.r0_ohm);
  // The same windows without the hysteresis in the model leave the band in the residual.
  EXPECT_GT(fits.plain.rmse_v, 3 * sigma);
}

TEST_F(RealDataTest, DeclaredWindowFitRecoversATwinsSolidDiffusion) {
  // The same with solid diffusion in the truth (tau_d 2000 s, g 0.5: up to
  // ~40 mV of surface-SOC overpotential in the OCV knee): tau_d, g and R0
  // come back, and without the modes in the model the residual stays.
  const double sigma = 0.001;
  krbms::CellParams truth = krbms::TwinProtocol{}.cell;
  truth.diff_tau_s = 2000.0;
  truth.diff_gain = 0.5;
  krbms::FitStructure st;
  st.diffusion = true;
  const StructureFits fits = fit_twin_structure(truth, st, sigma);
  ASSERT_EQ(fits.windows, 3u);
  const krbms::TheveninFit& fit = fits.fit;
  ASSERT_TRUE(fit.fitted) << fit.note;
  const krbms::TheveninFit& plain = fits.plain;
  std::printf("[ declared fit ] RMSE %.3f mV (without diffusion %.3f); tau_d %.0f s (truth 2000), g %.3f (truth 0.5); "
              "R0 %+.2f %%\n",
              fit.rmse_v * 1e3, plain.rmse_v * 1e3, fit.diff_tau_s, fit.diff_gain, 100 * (fit.r0_ohm / truth.r0_ohm - 1));
  EXPECT_LT(fit.rmse_v, 2.5 * sigma);
  EXPECT_NEAR(std::log(fit.diff_tau_s), std::log(truth.diff_tau_s), std::log(1.3));
  EXPECT_NEAR(fit.diff_gain, truth.diff_gain, 0.2 * truth.diff_gain);
  // R0 +3.1 % (measured): the runs start in the OCV knee where validate's SOC
  // is clamped (the hysteresis test above: the same 2.0 mV RMSE floor).
  EXPECT_NEAR(fit.r0_ohm, truth.r0_ohm, 0.05 * truth.r0_ohm);
  EXPECT_GT(plain.rmse_v, 1.5 * fit.rmse_v);
}

/// A declared window written by the plant itself: a relaxed rest at SOC 0.5,
/// then 1-min steps of random current at 1 Hz (the fit's model exactly:
/// the current held across a step boundary, temperatures the plant's),
/// voltage noise sigma from `seed`.
krbms::FitSegment plant_window(const krbms::CellParams& cell, double sigma, std::uint64_t seed) {
  const krbms::TheveninPlant plant(cell, krbms::PlantConditions{});
  krbms::PlantState x = plant.initial_state(0.5);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  std::mt19937_64 profile(7);  // the same current profile for every seed
  std::uniform_real_distribution<double> amps(0.5, 3.0);
  krbms::FitSegment seg;
  seg.capacity_ah = cell.q_fresh_ah;
  seg.v_rest_v = plant.ocv(0.5);
  double t = 0.0;
  for (int k = 0; k < 180; ++k) {
    Step st;
    st.number = static_cast<std::size_t>(k + 2);
    st.type = 'D';
    const double i = (x.soc > 0.5 ? -1.0 : 1.0) * amps(profile);  // SOC stays near 0.5
    for (int n = 0; n < 60; ++n) {
      if (n > 0 || k > 0) plant.step(x, st.current_a.empty() && k > 0 ? seg.steps.back().current_a.back() : i, 1.0), t += 1.0;
      st.relative_time_s.push_back(n);
      st.time_s.push_back(t);
      st.current_a.push_back(i);
      st.voltage_v.push_back(plant.terminal_voltage(x, i) + noise(rng));
      st.temperature_c.push_back(x.temp_k - 273.15);
    }
    seg.steps.push_back(std::move(st));
  }
  return seg;
}

TEST(FitUncertainty, MatchesTheSpreadOverNoiseSeedsWhereTheModelIsExact) {
  // issue 28: each fitted parameter's standard error. On windows that differ
  // only in their noise seed, the spread of the fitted log R0 and log R1 over
  // the seeds estimates the true standard error; the reported one must be of its size.
  const double sigma = 0.002;
  const krbms::CellParams truth = krbms::builtin_cell("RW9", krbms::kLiteratureCellSet);
  std::vector<double> l0, l1, se0, se1;
  double rho = 0.0;
  for (std::uint64_t seed = 21; seed < 41; ++seed) {
    const krbms::TheveninFit fit = krbms::fit_thevenin({plant_window(truth, sigma, seed)}, truth, truth.r0_ohm);
    ASSERT_TRUE(fit.fitted) << fit.note;
    ASSERT_GE(fit.uncertainty.size(), 6u);
    EXPECT_EQ(fit.uncertainty[0].name, "R0 [Ohm]");
    EXPECT_DOUBLE_EQ(fit.uncertainty[0].value, fit.r0_ohm_at_temp);
    EXPECT_LT(fit.rmse_v, 1.05 * sigma);  // the model is exact: the residual is the noise
    l0.push_back(std::log(fit.r0_ohm_at_temp));
    l1.push_back(std::log(fit.r1_ohm_at_temp));
    se0.push_back(fit.uncertainty[0].rel_se);
    se1.push_back(fit.uncertainty[1].rel_se);
    rho = std::max(rho, std::fabs(fit.residual_rho));
  }
  auto mean = [](const std::vector<double>& v) {
    double m = 0;
    for (double x : v) m += x / static_cast<double>(v.size());
    return m;
  };
  auto sd = [&](const std::vector<double>& v) {
    const double m = mean(v);
    double s = 0;
    for (double x : v) s += (x - m) * (x - m);
    return std::sqrt(s / static_cast<double>(v.size() - 1));
  };
  std::printf("[ uncertainty ] R0: spread %.3g %%, reported %.3g %%; R1: spread %.3g %%, reported %.3g %%; |rho| <= %.3f\n",
              100 * sd(l0), 100 * mean(se0), 100 * sd(l1), 100 * mean(se1), rho);
  EXPECT_LT(rho, 0.1);  // white noise: no inflation to speak of
  // 20 seeds: the sample SD lies within a factor 1.5 of the true one with > 99 % probability (chi-square, 19 dof).
  EXPECT_GT(mean(se0), sd(l0) / 1.5);
  EXPECT_LT(mean(se0), sd(l0) * 1.5);
  EXPECT_GT(mean(se1), sd(l1) / 1.5);
  EXPECT_LT(mean(se1), sd(l1) * 1.5);
}

TEST(TrainingDays, AreTheSecondRandomWalkDayAfterEachPulsedLoadTest) {
  // A hand-made index: two pulsed-load tests; after the first, three days of
  // random walk (1-h rests between 2-h blocks); after the second, one day and
  // then a reference discharge before any second day.
  krbms::StepIndex index;
  double t = 0.0;
  auto add = [&](char type, const std::string& comment, double dur) {
    krbms::StepIndexEntry e;
    e.number = index.steps.size() + 1;
    e.type = type;
    e.comment = comment;
    e.t_start_s = t;
    e.duration_s = dur;
    e.t_end_s = t + dur;
    e.samples = 10;
    index.steps.push_back(e);
    t += dur;
  };
  auto day = [&](int blocks) {
    for (int b = 0; b < blocks; ++b) {
      add('D', "discharge (random walk)", 3600.0);
      add('R', "rest post random walk discharge", 3600.0);
    }
  };
  add('D', "pulsed load (discharge)", 600.0);
  add('R', "rest post pulsed load", 7200.0);  // step 2
  day(36);                                      // steps 3..74: 72 h
  add('D', "pulsed load (discharge)", 600.0);   // 75
  add('R', "rest post pulsed load", 7200.0);    // 76
  day(12);                                      // 77..100: 24 h
  add('D', "reference discharge", 3600.0);      // 101
  add('R', "rest post reference discharge", 5400.0);
  day(12);
  const auto days = krbms::random_walk_training_days(index);
  // Day 1 after test 1: steps 3..26 (24 h from step 3's start); day 2 starts
  // after the next rest of >= 20 min (step 26, a 1-h rest): steps 27..50.
  ASSERT_EQ(days.size(), 1u);
  EXPECT_EQ(days[0], std::make_pair(std::size_t{27}, std::size_t{50}));
  // And day 1 is the default validation window, which is never a training day.
  krbms::ValidationOptions vo;
  EXPECT_EQ(krbms::default_validation_window(index, vo, "index"), std::make_pair(std::size_t{3}, std::size_t{26}));
}

TEST_F(RealDataTest, DeclaredStepsAreRefusedWhenTheyDoNotFollowARest) {
  const std::string path = pulse_twin(0.0);
  krbms::CalibrationOptions opt;
  opt.fit_windows = {{4, 6}};  // data.step(3) is the reference discharge
  try {
    krbms::calibrate_nasa_file(path, opt);
    ADD_FAILURE() << "accepted a window after a discharge";
  } catch (const krbms::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--fit-steps 4-6: data.step(3)"), std::string::npos) << e.what();
  }
  EXPECT_EQ(run_cli("calibrate " + path + " --out " + file("x.toml") + " --fit-steps 4-").code, 2);
  EXPECT_EQ(run_cli("calibrate " + path + " --out " + file("x.toml") + " --fit-steps 9-3").code, 2);
  EXPECT_EQ(run_cli("calibrate " + path + " --out " + file("x.toml") + " --fit-hysteresis").code, 2);
  const CliRun diffusion_alone = run_cli("calibrate " + path + " --out " + file("x.toml") + " --fit-diffusion");
  EXPECT_EQ(diffusion_alone.code, 2);
  EXPECT_NE(diffusion_alone.out.find("--fit-diffusion"), std::string::npos) << diffusion_alone.out;
  EXPECT_EQ(run_cli("calibrate " + path + " --out " + file("x.toml") + " --fit-steps 4-6").code, 3);
  EXPECT_EQ(run_cli("calibrate " + path + " --out " + file("x.toml") + " --from-step 4 --to-step 6").code, 3);  // the same window
  EXPECT_EQ(run_cli("calibrate " + path + " --out " + file("x.toml") + " --from-step 4").code, 2);
  // A bound on what the declared windows may hold in memory, named.
  krbms::CalibrationOptions small;
  small.fit_windows = {{10, 20}};
  small.max_fit_samples = 100;
  try {
    krbms::calibrate_nasa_file(path, small);
    ADD_FAILURE() << "accepted windows over the sample bound";
  } catch (const krbms::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--fit-steps: the windows hold more than 100 samples"), std::string::npos) << e.what();
  }
  // The extract holds one random-walk day after its pulsed-load test, no second one.
  const CliRun rw = run_cli("calibrate " + repo_file("data/nasa/RW26_extract.mat") + " --out " + file("x.toml") +
                            " --fit-steps random-walk");
  EXPECT_EQ(rw.code, 3);
  EXPECT_NE(rw.out.find("no second random-walk day"), std::string::npos) << rw.out;
  EXPECT_FALSE(fs::exists(file("x.toml")));
}

TEST_F(RealDataTest, ValidateWithSohKeepsTheDefaultWindowAndSaysTheSohWasGiven) {
  // issue 28 item 3: --soh changes the plant's SOH, not which window is validated.
  const std::string path = pulse_twin(0.0);
  const CliRun plain = run_cli("validate " + path + " --cell RW9 --json");
  const CliRun given = run_cli("validate " + path + " --cell RW9 --soh 0.9 --json");
  ASSERT_EQ(plain.code, 0) << plain.out;
  ASSERT_EQ(given.code, 0) << given.out;
  const auto a = nlohmann::json::parse(plain.out), b = nlohmann::json::parse(given.out);
  EXPECT_EQ(a["first_step"], b["first_step"]);
  EXPECT_EQ(a["last_step"], b["last_step"]);
  EXPECT_EQ(b["soh"].get<double>(), 0.9);
  const CliRun text = run_cli("validate " + path + " --cell RW9 --soh 0.9");
  EXPECT_NE(text.out.find("SOH 0.9000 (--soh)"), std::string::npos) << text.out;
}

TEST_F(RealDataTest, ValidateRejectsAWindowNotAfterARest) {
  const std::string path = pulse_twin(0.0);
  krbms::ValidationOptions o;
  o.from_step = 4;  // data.step(3) is the reference discharge
  o.to_step = 6;
  try {
    krbms::validate_nasa_file(path, krbms::twin_test_cell(), o);
    FAIL() << "expected InputError";
  } catch (const krbms::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("data.step(3)"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not a rest"), std::string::npos) << e.what();
  }
  const CliRun run = run_cli("validate " + path + " --cell RW9 --from-step 4 --to-step 6");
  EXPECT_EQ(run.code, 3) << run.out;
  EXPECT_EQ(run_cli("validate " + path).code, 2);
}

// ============================================================== the real file
TEST(RealDataRw26, ReadsWithTheCountsOfItsReadme) {
  SKIP_WITHOUT_RW26();
  krbms::nasa::StepReader reader(rw26_path());
  Step s;
  std::size_t steps = 0, samples = 0;
  std::map<std::string, std::size_t> by_comment;
  std::map<char, std::size_t> by_type;
  while (reader.next(s)) {
    ++steps;
    samples += s.samples();
    ++by_comment[s.comment];
    ++by_type[s.type];
  }
  // ../shared/data/nasa/README.md: 16 666 steps, 697 936 samples; 14 reference
  // charges, 14 reference discharges, 14 reference power discharges, 173
  // pulsed-load discharge/rest pairs, 7 447 random-walk discharges with their
  // rests, 664 charges after random-walk discharge.
  EXPECT_EQ(steps, 16666u);
  EXPECT_EQ(samples, 697936u);
  EXPECT_EQ(by_comment["reference charge"], 14u);
  EXPECT_EQ(by_comment["reference discharge"], 14u);
  EXPECT_EQ(by_comment["reference power discharge"], 14u);
  EXPECT_EQ(by_comment["pulsed load (discharge)"], 173u);
  EXPECT_EQ(by_comment["pulsed load (rest)"], 173u);
  EXPECT_EQ(by_comment["discharge (random walk)"], 7447u);
  EXPECT_EQ(by_comment["rest (random walk)"], 7447u);
  EXPECT_EQ(by_comment["charge (after random walk discharge)"], 664u);
  EXPECT_EQ(by_type['C'], 14u + 664u);
  EXPECT_EQ(by_type['D'], 14u + 14u + 173u + 7447u);
  EXPECT_EQ(by_type['R'], steps - by_type['C'] - by_type['D']);
}

TEST(RealDataRw26, CapacitiesEqualAnIndependentTrapezoid) {
  SKIP_WITHOUT_RW26();
  // Independent: trapezoid of |I| over relativeTime of every reference discharge.
  std::vector<double> caps;
  {
    krbms::nasa::StepReader reader(rw26_path());
    Step s;
    while (reader.next(s))
      if (s.type == 'D' && s.comment == "reference discharge") {
        double q = 0;
        for (std::size_t k = 1; k < s.samples(); ++k)
          q += 0.5 * (s.current_a[k] + s.current_a[k - 1]) * (s.relative_time_s[k] - s.relative_time_s[k - 1]);
        caps.push_back(std::fabs(q) / 3600.0);
      }
  }
  ASSERT_EQ(caps.size(), 14u);
  const krbms::CalibrationResult r = krbms::calibrate_nasa_file(rw26_path());
  ASSERT_EQ(r.references.size(), 14u);
  for (std::size_t k = 0; k < 14; ++k) EXPECT_NEAR(r.references[k].capacity_ah, caps[k], 1e-9) << "reference discharge " << k + 1;
  EXPECT_NEAR(r.q_fresh_ah, (caps[0] + caps[1] + caps[2]) / 3, 1e-9);
  // Item 7: the real layout ('rest prior reference discharge') is accepted without a warning.
  for (const auto& w : r.warnings) EXPECT_EQ(w.find("not 'rest post reference charge'"), std::string::npos) << w;
}

TEST(RealDataRw26, PulseOcvAtHalfLiesOnTheRestEndVoltages) {
  SKIP_WITHOUT_RW26();
  // Independent: the rest-end voltages of the first pulsed-load test, SOC by
  // coulomb counting from full over the first reference discharge's capacity,
  // linearly interpolated at SOC 0.5.
  double cap = 0, q = 0;
  std::vector<std::pair<double, double>> pts;  // (charge discharged before the rest, v_end)
  bool in_test = false, done = false;
  {
    krbms::nasa::StepReader reader(rw26_path());
    Step s;
    while (!done && reader.next(s)) {
      if (cap == 0 && s.comment == "reference discharge") {
        for (std::size_t k = 1; k < s.samples(); ++k)
          cap += 0.5 * (s.current_a[k] + s.current_a[k - 1]) * (s.relative_time_s[k] - s.relative_time_s[k - 1]) / 3600;
      }
      const bool pl = s.comment.rfind("pulsed load", 0) == 0;
      if (pl) in_test = true;
      if (!in_test) continue;
      if (!pl && s.comment != "rest post pulsed load") break;
      if (s.type == 'R') pts.emplace_back(q, s.voltage_v.back());
      for (std::size_t k = 1; k < s.samples(); ++k)
        q += 0.5 * (s.current_a[k] + s.current_a[k - 1]) * (s.relative_time_s[k] - s.relative_time_s[k - 1]) / 3600;
      if (s.comment == "rest post pulsed load") done = true;
    }
  }
  ASSERT_GE(pts.size(), 10u);
  double v_half = NAN;
  for (std::size_t k = 1; k < pts.size(); ++k) {
    const double s0 = 1 - pts[k - 1].first / cap, s1 = 1 - pts[k].first / cap;
    if (s0 >= 0.5 && s1 <= 0.5) v_half = pts[k - 1].second + (pts[k].second - pts[k - 1].second) * (s0 - 0.5) / (s0 - s1);
  }
  ASSERT_TRUE(std::isfinite(v_half));
  const krbms::CalibrationResult r = krbms::calibrate_nasa_file(rw26_path());
  ASSERT_FALSE(r.ocv_pulse.soc.empty());
  std::printf("[ RW26 ] rest-end voltage at SOC 0.5 %.4f V, pulse OCV(0.5) %.4f V\n", v_half, krbms::ocv_at(r.ocv_pulse, 0.5));
  EXPECT_NEAR(krbms::ocv_at(r.ocv_pulse, 0.5), v_half, 0.010);
}

// ============================================================== the built-in cell RW26 and the extract
using krbms::test::expect_same_cell;


TEST(RealDataRw26, BuiltinCellIsTheCheckedInToml) {
  expect_same_cell(krbms::builtin_cell("RW26"), krbms::load_cell_toml(repo_file("data/cells/RW26.toml")));
}

TEST(RealDataRw26, BuiltinCellRegeneratesFromTheFile) {
  SKIP_WITHOUT_RW26();
  // The command of docs/nasa.md: krbms calibrate ../shared/data/nasa/RW26.mat --name RW26 --fit-steps random-walk
  // --out data/cells/RW26.toml ...
  krbms::CalibrationOptions opt;
  opt.cell_name = "RW26";
  opt.fit_random_walk_days = true;
  const krbms::CalibrationResult r = krbms::calibrate_nasa_file(rw26_path(), opt);
  expect_same_cell(krbms::parse_cell_toml(krbms::calibrated_cell_toml(r), "regenerated"),
                   krbms::load_cell_toml(repo_file("data/cells/RW26.toml")));
}

TEST(RealDataRw26, VendoredExtractIsTheFirstStepsOfTheFile) {
  SKIP_WITHOUT_RW26();
  krbms::nasa::StepReader full(rw26_path()), ext(repo_file("data/nasa/RW26_extract.mat"));
  Step a, b;
  std::size_t n = 0;
  while (ext.next(b)) {
    ASSERT_TRUE(full.next(a));
    ++n;
    ASSERT_EQ(a.number, b.number);
    EXPECT_EQ(a.comment, b.comment);
    EXPECT_EQ(a.type, b.type);
    EXPECT_EQ(a.date, b.date);
    EXPECT_EQ(a.relative_time_s, b.relative_time_s);
    EXPECT_EQ(a.time_s, b.time_s);
    EXPECT_EQ(a.voltage_v, b.voltage_v);
    EXPECT_EQ(a.current_a, b.current_a);
    EXPECT_EQ(a.temperature_c, b.temperature_c);
  }
  EXPECT_EQ(n, 273u);  // data/nasa/README.md
}

TEST(RealDataRw26, ExtractCalibratesAndValidatesWithoutTheFullFile) {
  // What a fresh clone can run (data/nasa/README.md).
  const std::string ext = repo_file("data/nasa/RW26_extract.mat");
  const krbms::CalibrationResult r = krbms::calibrate_nasa_file(ext);
  EXPECT_EQ(r.ocv_method, krbms::OcvMethod::kPulse);
  EXPECT_EQ(r.references.size(), 1u);
  EXPECT_TRUE(r.dynamic.fitted) << r.dynamic.note;
  const krbms::ValidationResult v = krbms::validate_nasa_file(ext, r.cell);
  // The default window (docs/nasa.md): after the first rest of >= 20 min
  // following 'rest post pulsed load' (data.step(35)), to the end of the 24 h.
  EXPECT_EQ(v.first_step, 36u);
  EXPECT_EQ(v.last_step, 273u);
  EXPECT_EQ(v.rest_step, 35u);
}

}  // namespace
