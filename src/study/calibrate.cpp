#include "krbms/study/calibrate.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <sstream>

#include "krbms/base/constants.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/plant.hpp"
#include "krbms/study/twin_validation.hpp"

namespace krbms {

const char* to_string(OcvMethod m) {
  switch (m) {
    case OcvMethod::kPaper: return "paper";
    case OcvMethod::kRc: return "rc";
    case OcvMethod::kPulse: return "pulse";
    case OcvMethod::kAverage: return "average";
    case OcvMethod::kAuto: return "auto";
  }
  return "?";
}

OcvMethod parse_ocv_method(const std::string& s) {
  if (s == "paper") return OcvMethod::kPaper;
  if (s == "rc") return OcvMethod::kRc;
  if (s == "pulse") return OcvMethod::kPulse;
  if (s == "average") return OcvMethod::kAverage;
  if (s == "auto") return OcvMethod::kAuto;
  throw UsageError("OCV method " + quote_input(s) + ": expected 'pulse' (pulsed-load rests), 'average' (mean of the reference charge and "
                   "discharge), 'rc' (ohmic + RC compensation), 'paper' (ohmic drop only, as in the paper) or 'auto'");
}

int FileSummary::sign_factor(char type) const {
  for (const auto& t : types)
    if (t.type == type) return t.sign_factor;
  return 1;
}

std::vector<double> CalibrationResult::soh() const {
  std::vector<double> v;
  for (const auto& r : references) v.push_back(r.soh);
  return v;
}

namespace {

/// Distinct (type, comment) pairs tracked by the statistics; more are counted.
constexpr std::size_t kMaxGroups = 256;
/// Ties of the resampled OCV table are broken by this much (it must be
/// strictly increasing for the controller's table).
constexpr double kOcvTieStep_v = 1e-6;

bool is_reference_discharge(const nasa::Step& s) {
  return s.type == 'D' && nasa::normalized_comment(s.comment) == "reference discharge";
}

// The step comments of the RW files the calibration reads (docs/nasa.md):
/// 'pulsed load (rest)', 'pulsed load (discharge)'.
bool is_pulsed_load(const nasa::Step& s) { return starts_with(nasa::normalized_comment(s.comment), "pulsed load"); }
/// 'rest post pulsed load': the rest that closes a pulsed-load test.
bool is_rest_post_pulsed_load(const nasa::Step& s) {
  return s.type == 'R' && nasa::normalized_comment(s.comment) == "rest post pulsed load";
}
bool is_reference_power_discharge(const nasa::Step& s) {
  return s.type == 'D' && nasa::normalized_comment(s.comment) == "reference power discharge";
}
bool is_reference_charge(const nasa::Step& s) { return s.type == 'C' && nasa::normalized_comment(s.comment) == "reference charge"; }
/// Rests a reference discharge may follow: 'rest post reference charge'
/// (NASA's RW9-style layout, and the twin's) or 'rest prior reference
/// discharge' (RW26's).
bool is_rest_before_reference(const std::string& comment) {
  const std::string c = nasa::normalized_comment(comment);
  return c == "rest post reference charge" || c == "rest prior reference discharge";
}

/// Sign factor that makes a step of the given direction (discharge: true)
/// carry the project's sign (charge positive), from its own stored charge.
int own_factor(const nasa::Step& s, bool discharge) {
  double q = 0.0;
  for (std::size_t k = 1; k < s.samples(); ++k)
    q += 0.5 * (s.current_a[k] + s.current_a[k - 1]) * (s.relative_time_s[k] - s.relative_time_s[k - 1]);
  return discharge ? (q > 0 ? -1 : 1) : (q < 0 ? -1 : 1);
}

void scale_current(nasa::Step& s, int f) {
  if (f != 1)
    for (double& i : s.current_a) i *= f;
}

/// Trapezoidal integral of y over t.
double trapz(const std::vector<double>& t, const std::vector<double>& y) {
  double a = 0.0;
  for (std::size_t k = 1; k < t.size(); ++k) a += 0.5 * (y[k] + y[k - 1]) * (t[k] - t[k - 1]);
  return a;
}

/// exp(Ea/R (1/T - 1/T_ref)): the twin's resistance factor at temp_c (spec §2).
double arrhenius(const CellParams& c, double temp_c) {
  if (!std::isfinite(temp_c)) return 1.0;
  return std::exp(c.ea_j_per_mol / phys::kGasConstant_j_per_mol_k *
                  (1.0 / (temp_c + phys::kCelsiusToKelvin) - 1.0 / c.t_ref_k));
}

std::string step_label(const nasa::Step& s) {
  return "data.step(" + std::to_string(s.number) + ") (" + quote_input(s.comment) + ")";
}

/// Samples on each side of the rest-to-discharge step that R_int averages:
/// a line through the last ones of the rest and through the first ones of the
/// discharge, each evaluated at its boundary sample (noise / sqrt(k)).
constexpr std::size_t kStepFitSamples = 5;

}  // namespace

// Named, not anonymous: Calibrator::State holds a Tail and RefSummaries, and a
// class may not hold a type of the anonymous namespace from another file (GCC's
// -Wsubobject-linkage, which a unity build would trip).
namespace calibrator_detail {

/// The end of a step (what R_int needs of the rest before a discharge).
struct Tail {
  bool valid = false;
  std::size_t number = 0;
  char type = '?';
  std::string comment;
  std::size_t n = 0;                                        ///< samples kept (<= kStepFitSamples)
  double t[kStepFitSamples] = {}, v[kStepFitSamples] = {}, i[kStepFitSamples] = {};  ///< relativeTime, V, I
  double temp_c = kNaN;                                     ///< last temperature sample
};

struct RefSummary {
  ReferenceDischarge r;
  double raw_charge_ah = 0.0;  ///< integral of the stored current
};

/// One pulsed-load test as it streams by (its capacity for a file without a
/// reference discharge, docs/assumptions.md A46): the charge it discharged
/// summed as pulse_ocv() sums it (trapezoid within steps, the last current
/// held across the gap after a non-rest step), in the stored sign.
struct PulseTestSummary {
  ReferenceDischarge r;
  double q_raw_as = 0.0;
  int factor = 0;                      ///< sign factor of its first discharge pulse (0: none yet)
  std::size_t pulses = 0;
  double longest_pulse_s = 0.0, last_pulse_s = 0.0, last_pulse_v_end = 0.0;
  double v_min = std::numeric_limits<double>::infinity();  ///< lowest voltage of its discharge pulses
  bool gap_pending = false;
  double gap_t = 0.0, gap_i = 0.0;
  /// Ran down to the cut-off: its last pulse ends at the lowest voltage of its pulses and
  /// was cut short (under 95 % of its longest pulse: stopped by the voltage
  /// limit, not the pulse timer).
  bool complete() const {
    return pulses >= 2 && last_pulse_s < 0.95 * longest_pulse_s && !(last_pulse_v_end > v_min);
  }
  double charge_ah() const { return (factor ? factor : 1) * q_raw_as / phys::kSecondsPerHour; }
};

}  // namespace calibrator_detail

namespace {

using calibrator_detail::RefSummary;
using calibrator_detail::PulseTestSummary;
using calibrator_detail::Tail;

/// Least-squares line through (t, v), evaluated at t_eval (the mean for one point).
double line_at(const double* t, const double* v, std::size_t n, double t_eval) {
  double st = 0, sv = 0;
  for (std::size_t k = 0; k < n; ++k) st += t[k], sv += v[k];
  const double tm = st / static_cast<double>(n), vm = sv / static_cast<double>(n);
  double stt = 0, stv = 0;
  for (std::size_t k = 0; k < n; ++k) stt += (t[k] - tm) * (t[k] - tm), stv += (t[k] - tm) * (v[k] - vm);
  return stt > 0 ? vm + stv / stt * (t_eval - tm) : vm;
}

double mean_of(const double* v, std::size_t n) {
  double s = 0;
  for (std::size_t k = 0; k < n; ++k) s += v[k];
  return s / static_cast<double>(n);
}

// ------------------------------------------------------------ two-exponential fit
struct Exp2 {
  double sse = std::numeric_limits<double>::infinity();
  double e = 0.0, a1 = 0.0, a2 = 0.0;
  double tau1 = 0.0, tau2 = 0.0;
};

/// Least squares of v = e + a1 exp(-t/tau1) + a2 exp(-t/tau2) for fixed taus
/// (variable projection: the amplitudes are linear). v is centred by vm.
Exp2 lsq2(const std::vector<double>& t, const std::vector<double>& v, double vm, double tau1, double tau2) {
  Exp2 r;
  r.tau1 = tau1;
  r.tau2 = tau2;
  double s[3][3] = {}, b[3] = {};
  const std::size_t n = t.size();
  for (std::size_t k = 0; k < n; ++k) {
    const double f[3] = {1.0, std::exp(-t[k] / tau1), std::exp(-t[k] / tau2)};
    const double y = v[k] - vm;
    for (int i = 0; i < 3; ++i) {
      b[i] += f[i] * y;
      for (int j = 0; j < 3; ++j) s[i][j] += f[i] * f[j];
    }
  }
  // Gaussian elimination with partial pivoting on the 3x3 normal equations.
  double m[3][4];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m[i][j] = s[i][j];
    m[i][3] = b[i];
  }
  for (int c = 0; c < 3; ++c) {
    int p = c;
    for (int i = c + 1; i < 3; ++i)
      if (std::fabs(m[i][c]) > std::fabs(m[p][c])) p = i;
    if (std::fabs(m[p][c]) < 1e-12 * (1.0 + std::fabs(s[0][0]))) return r;  // singular: sse stays infinite
    for (int j = 0; j < 4; ++j) std::swap(m[c][j], m[p][j]);
    for (int i = c + 1; i < 3; ++i) {
      const double q = m[i][c] / m[c][c];
      for (int j = c; j < 4; ++j) m[i][j] -= q * m[c][j];
    }
  }
  double x[3];
  for (int i = 2; i >= 0; --i) {
    double a = m[i][3];
    for (int j = i + 1; j < 3; ++j) a -= m[i][j] * x[j];
    x[i] = a / m[i][i];
  }
  double sse = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double d = v[k] - vm - x[0] - x[1] * std::exp(-t[k] / tau1) - x[2] * std::exp(-t[k] / tau2);
    sse += d * d;
  }
  r.sse = sse;
  r.e = x[0] + vm;
  r.a1 = x[1];
  r.a2 = x[2];
  return r;
}

/// Grid search in (log tau1, log tau2), then Nelder-Mead.
Exp2 fit_exp2(const std::vector<double>& t, const std::vector<double>& v, double tau_min, double tau_max) {
  double vm = 0.0;
  for (double x : v) vm += x;
  vm /= static_cast<double>(v.size());
  constexpr int kGrid = 28;
  const double l0 = std::log(tau_min), l1 = std::log(tau_max);
  Exp2 best;
  for (int i = 0; i < kGrid; ++i)
    for (int j = i + 1; j < kGrid; ++j) {
      const double t1 = std::exp(l0 + (l1 - l0) * i / (kGrid - 1));
      const double t2 = std::exp(l0 + (l1 - l0) * j / (kGrid - 1));
      const Exp2 f = lsq2(t, v, vm, t1, t2);
      if (f.sse < best.sse) best = f;
    }
  if (!std::isfinite(best.sse)) return best;
  auto cost = [&](const double p[2]) {
    const double t1 = std::exp(p[0]), t2 = std::exp(p[1]);
    if (t1 < tau_min * 0.5 || t2 > tau_max * 2.0 || t2 < 1.05 * t1) return std::numeric_limits<double>::infinity();
    return lsq2(t, v, vm, t1, t2).sse;
  };
  double simplex[3][2] = {{std::log(best.tau1), std::log(best.tau2)},
                          {std::log(best.tau1) + 0.15, std::log(best.tau2)},
                          {std::log(best.tau1), std::log(best.tau2) + 0.15}};
  double fv[3];
  for (int k = 0; k < 3; ++k) fv[k] = cost(simplex[k]);
  for (int it = 0; it < 300; ++it) {
    int o[3] = {0, 1, 2};
    std::sort(o, o + 3, [&](int a, int b) { return fv[a] < fv[b]; });
    const int lo = o[0], mid = o[1], hi = o[2];
    if (std::fabs(simplex[hi][0] - simplex[lo][0]) + std::fabs(simplex[hi][1] - simplex[lo][1]) < 1e-7) break;
    double c[2] = {(simplex[lo][0] + simplex[mid][0]) / 2, (simplex[lo][1] + simplex[mid][1]) / 2};
    double xr[2] = {2 * c[0] - simplex[hi][0], 2 * c[1] - simplex[hi][1]};
    const double fr = cost(xr);
    if (fr < fv[lo]) {
      double xe[2] = {3 * c[0] - 2 * simplex[hi][0], 3 * c[1] - 2 * simplex[hi][1]};
      const double fe = cost(xe);
      if (fe < fr) { simplex[hi][0] = xe[0]; simplex[hi][1] = xe[1]; fv[hi] = fe; }
      else { simplex[hi][0] = xr[0]; simplex[hi][1] = xr[1]; fv[hi] = fr; }
    } else if (fr < fv[mid]) {
      simplex[hi][0] = xr[0]; simplex[hi][1] = xr[1]; fv[hi] = fr;
    } else {
      double xc[2] = {(c[0] + simplex[hi][0]) / 2, (c[1] + simplex[hi][1]) / 2};
      const double fc = cost(xc);
      if (fc < fv[hi]) { simplex[hi][0] = xc[0]; simplex[hi][1] = xc[1]; fv[hi] = fc; }
      else {
        for (int k : {mid, hi}) {
          simplex[k][0] = (simplex[k][0] + simplex[lo][0]) / 2;
          simplex[k][1] = (simplex[k][1] + simplex[lo][1]) / 2;
          fv[k] = cost(simplex[k]);
        }
      }
    }
  }
  int b = 0;
  for (int k = 1; k < 3; ++k)
    if (fv[k] < fv[b]) b = k;
  if (fv[b] < best.sse) best = lsq2(t, v, vm, std::exp(simplex[b][0]), std::exp(simplex[b][1]));
  return best;
}

double median_dt(const std::vector<double>& t) {
  if (t.size() < 2) return 1.0;
  return (t.back() - t.front()) / static_cast<double>(t.size() - 1);
}

}  // namespace

// ------------------------------------------------------------ resampling
OcvTable resample_ocv(const std::vector<double>& soc, const std::vector<double>& v, std::size_t points,
                      const std::string& where) {
  const std::size_t n = soc.size();
  if (n < 2 || v.size() != n) throw InputError(where + ": too few OCV samples (" + std::to_string(n) + ")");
  // View the samples in ascending SOC without copying them when they are
  // monotonic (a discharge: SOC falls with time); sort a copy otherwise.
  bool desc = true, asc = true;
  for (std::size_t k = 1; k < n; ++k) {
    desc = desc && soc[k] <= soc[k - 1];
    asc = asc && soc[k] >= soc[k - 1];
  }
  std::vector<std::pair<double, double>> sorted;
  if (!desc && !asc) {
    sorted.reserve(n);
    for (std::size_t k = 0; k < n; ++k) sorted.emplace_back(soc[k], v[k]);
    std::sort(sorted.begin(), sorted.end());
  }
  auto s_at = [&](std::size_t i) { return !sorted.empty() ? sorted[i].first : (desc ? soc[n - 1 - i] : soc[i]); };
  auto v_at = [&](std::size_t i) { return !sorted.empty() ? sorted[i].second : (desc ? v[n - 1 - i] : v[i]); };
  const double lo_s = s_at(0), hi_s = s_at(n - 1);
  if (!(lo_s <= 0.01 && hi_s >= 0.99))
    throw InputError(where + ": the OCV samples span SOC " + printf_number("%.3f", lo_s) + "-" + printf_number("%.3f", hi_s) + ", not 0-1");
  const std::size_t m = std::clamp<std::size_t>(points, 2, 64);
  const std::vector<double> grid = ocv_grid(m);  // cosine-spaced, 0 and 1 exact
  std::vector<double> val(m);
  const double mean_gap = (hi_s - lo_s) / static_cast<double>(n - 1);
  auto lower = [&](double x) {  // first index with s >= x
    std::size_t a = 0, b = n;
    while (a < b) {
      const std::size_t c = (a + b) / 2;
      if (s_at(c) < x) a = c + 1;
      else b = c;
    }
    return a;
  };
  for (std::size_t k = 0; k < m; ++k) {
    const double left = k > 0 ? grid[k] - grid[k - 1] : grid[1] - grid[0];
    const double right = k + 1 < m ? grid[k + 1] - grid[k] : grid[k] - grid[k - 1];
    double h = std::max(0.5 * (left + right) * 0.5, 2.5 * mean_gap);
    for (int tries = 0;; ++tries) {
      const std::size_t a = lower(grid[k] - h), b = lower(grid[k] + h + 1e-15);
      if (b - a >= 3 || tries > 40) {
        // Local linear fit v = alpha + beta (s - grid[k]); alpha is the value.
        double sw = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
        for (std::size_t i = a; i < b; ++i) {
          const double x = s_at(i) - grid[k], y = v_at(i);
          sw += 1;
          sx += x;
          sy += y;
          sxx += x * x;
          sxy += x * y;
        }
        const double det = sw * sxx - sx * sx;
        if (sw >= 2 && det > 1e-18 * sw * sw) val[k] = (sy * sxx - sx * sxy) / det;
        else if (sw >= 1) val[k] = sy / sw;
        else val[k] = v_at(std::min(a, n - 1));
        break;
      }
      h *= 1.5;
    }
  }
  // Pool-adjacent-violators: the closest non-decreasing sequence.
  std::vector<double> bv, bw;
  std::vector<std::size_t> bn;
  for (std::size_t k = 0; k < m; ++k) {
    bv.push_back(val[k]);
    bw.push_back(1.0);
    bn.push_back(1);
    while (bv.size() > 1 && bv[bv.size() - 2] > bv.back()) {
      const double w = bw[bw.size() - 2] + bw.back();
      const double x = (bv[bv.size() - 2] * bw[bw.size() - 2] + bv.back() * bw.back()) / w;
      const std::size_t c = bn[bn.size() - 2] + bn.back();
      bv.pop_back(), bw.pop_back(), bn.pop_back();
      bv.back() = x, bw.back() = w, bn.back() = c;
    }
  }
  OcvTable t;
  for (std::size_t b = 0, k = 0; b < bv.size(); ++b)
    for (std::size_t j = 0; j < bn[b]; ++j, ++k) {
      t.soc.push_back(grid[k]);
      double x = bv[b];
      if (!t.v_volt.empty()) x = std::max(x, t.v_volt.back() + kOcvTieStep_v);
      t.v_volt.push_back(x);
    }
  return t;
}

// ------------------------------------------------------------ the calibrator
struct Calibrator::State {
  CalibrationOptions opt;
  std::string source;
  CellParams base = builtin_cell("RW9", kLiteratureCellSet);
  std::map<char, StepTypeStats> types;
  std::map<std::pair<char, std::string>, StepGroupStats> groups;
  std::size_t other_groups = 0, steps = 0, empty = 0, temp_missing = 0, largest = 0;
  Tail prev;
  std::vector<RefSummary> refs;
  std::vector<std::string> warnings;
  // The OCV reference discharge, kept until the step after it is seen.
  bool ocv_pending = false, ocv_done = false;
  nasa::Step stored;
  Tail rest_before;
  int ocv_factor = 1;
  CalibrationResult part;  // OCV, R_int, RC of the OCV reference discharge
  // Issue 16: the first pulsed-load test, reference power discharge and
  // reference charge, kept (current normalized) for the pulse and average
  // OCV and the dynamic fit; the OCV reference discharge itself, normalized.
  int pulse_state = 0;     // 0 not seen, 1 collecting, 2 done
  int pulse_factor = 1;
  std::vector<nasa::Step> pulse_steps;
  double pulse_capacity_ah = 0.0;
  int power_state = 0;     // 0 not seen, 1 discharge kept (waiting for its rest), 2 done
  std::vector<nasa::Step> power_steps;
  int power_factor = 1;
  bool have_ref_charge = false;
  nasa::Step ref_charge, ocv_discharge;
  std::string prev_prev_comment;
  // Ageing: R0 at the first pulse of every pulsed-load test.
  bool in_pulse_test = false;
  bool in_test_summary = false;
  std::vector<PulseTestSummary> tests;  // every pulsed-load test (A46)
  std::vector<PulseResistance> pulse_r;
  std::vector<std::size_t> pulse_r_ref;  // index into refs of the reference discharge before it (SIZE_MAX: none)
  // Issue 28: the declared fit windows (opt.fit_windows), as stored (sign normalized in finish).
  struct Window {
    nasa::Step rest;                     // data.step(first - 1)
    bool have_rest = false;
    int branch = 0;                      // hysteresis branch: the last step with current before the rest
    std::vector<nasa::Step> steps;
  };
  std::vector<Window> windows;
  int last_branch = 0;
  std::size_t declared_samples = 0;

  void warn(const std::string& w) { warnings.push_back(source + ": " + w); }
  [[noreturn]] void fail(const std::string& w) const { throw InputError(source + ": " + w); }

  void add(const nasa::Step& s);
  void process_ocv(const nasa::Step* rest);
  RcFit fit_rc(const nasa::Step& d, const nasa::Step& rest, double mean_i);
  void collect(const nasa::Step& s);
  FileSummary summary() const;

  // Calibrator::finish, phase by phase.
  void check_signs(FileSummary& file);
  std::size_t select_references(CalibrationResult& r, const FileSummary& file, double& soh_min, double& soh_max);
  std::size_t select_pulse_tests(CalibrationResult& r, double& soh_min, double& soh_max);
  void set_q_fresh(CalibrationResult& r, std::size_t n_fresh, double& soh_min, double& soh_max) const;
  void fit_ocvs_and_dynamics(CalibrationResult& r);
  void fit_ageing(CalibrationResult& r) const;
  void fit_declared(CalibrationResult& r, const FileSummary& file);
  CellParams build_cell(const CalibrationResult& r, double soh_min, double soh_max, std::string& resistances_from,
                        bool& use_dynamic, bool& use_fit,
                        bool& use_ageing) const;
  std::string provenance(const CalibrationResult& r, const FileSummary& file, std::size_t n_fresh, bool use_dynamic,
                         bool use_fit, bool use_ageing) const;
};

void Calibrator::State::add(const nasa::Step& s) {
  ++steps;
  StepTypeStats& ts = types[s.type];
  ts.type = s.type;
  ++ts.count;
  auto key = std::make_pair(s.type, s.comment);
  auto git = groups.find(key);
  if (git == groups.end() && groups.size() < kMaxGroups) {
    git = groups.emplace(key, StepGroupStats{}).first;
    git->second.type = s.type;
    git->second.comment = s.comment;
    git->second.min_duration_s = std::numeric_limits<double>::infinity();
  }
  const double dur = s.duration_s();
  if (git != groups.end()) {
    StepGroupStats& g = git->second;
    ++g.count;
    g.samples += s.samples();
    g.total_duration_s += dur;
    g.min_duration_s = std::min(g.min_duration_s, dur);
    g.max_duration_s = std::max(g.max_duration_s, dur);
  } else {
    ++other_groups;
  }
  if (s.empty()) {
    ++empty;
    return;  // transparent: the step before it stays "the previous step"
  }
  if (s.temperature_missing) ++temp_missing;
  largest = std::max(largest, s.samples() * 5 * sizeof(double));
  const double q_ah = trapz(s.relative_time_s, s.current_a) / phys::kSecondsPerHour;
  ts.samples += s.samples();
  ts.duration_s += dur;
  ts.charge_raw_ah += q_ah;
  if (q_ah > 0) ++ts.positive_current;
  else if (q_ah < 0) ++ts.negative_current;

  if (ocv_pending) process_ocv(s.type == 'R' ? &s : nullptr);
  if (!opt.statistics_only) collect(s);
  if (!opt.statistics_only && !opt.fit_windows.empty()) {
    for (std::size_t w = 0; w < windows.size(); ++w) {
      const auto [first, last] = opt.fit_windows[w];
      if (s.number + 1 == first) {
        windows[w].rest = s;
        windows[w].have_rest = true;
        windows[w].branch = last_branch;
      } else if (s.number >= first && s.number <= last) {
        // A bound on what the fit holds in memory (the samples, the fit's per-sample
        // inputs and the uncertainty's Jacobian: ~300 bytes a sample at 20 parameters).
        declared_samples += s.samples();
        if (declared_samples > opt.max_fit_samples)
          fail("--fit-steps: the windows hold more than " + std::to_string(opt.max_fit_samples) +
               " samples (RW26's 13 random-walk days hold 83 156; the whole file 697 936): declare fewer steps");
        windows[w].steps.push_back(s);
      }
    }
  }
  if (s.type == 'C') last_branch = 1;
  else if (s.type == 'D') last_branch = -1;

  if (!opt.statistics_only && is_reference_discharge(s)) {
    RefSummary rs;
    rs.r.step = s.number;
    rs.r.date = s.date;
    rs.r.samples = s.samples();
    rs.r.duration_s = dur;
    rs.r.v_start_v = s.voltage_v.front();
    rs.r.v_end_v = s.voltage_v.back();
    rs.r.capacity_ah = std::fabs(q_ah);
    rs.raw_charge_ah = q_ah;
    double im = 0.0;
    for (double i : s.current_a) im += i;
    im /= static_cast<double>(s.samples());
    rs.r.mean_current_a = -std::fabs(im);
    if (s.samples() >= opt.min_reference_samples && !(rs.r.v_end_v < rs.r.v_start_v))
      fail(step_label(s) + ": does not discharge: the voltage rises from " + printf_number("%.4f", rs.r.v_start_v) + " V to " +
           printf_number("%.4f", rs.r.v_end_v) + " V (stored net charge " + printf_number("%+.4f", q_ah) + " Ah)");
    refs.push_back(rs);
    if (!ocv_done && !ocv_pending && s.samples() >= opt.min_ocv_samples) {
      if (prev.valid && prev.type == 'R') {
        if (!is_rest_before_reference(prev.comment))
          warn("the rest before " + step_label(s) + " is '" + prev.comment +
               "', not 'rest post reference charge' or 'rest prior reference discharge'");
        stored = s;
        rest_before = prev;
        ocv_factor = q_ah > 0 ? -1 : 1;
        ocv_discharge = s;
        scale_current(ocv_discharge, ocv_factor);
        ocv_pending = true;
      } else {
        warn(step_label(s) + " does not follow a rest step: not used for R_int and the OCV");
      }
    }
  }
  prev_prev_comment = prev.valid ? prev.comment : std::string();
  prev.valid = true;
  prev.number = s.number;
  prev.type = s.type;
  prev.comment = s.comment;
  prev.n = std::min(kStepFitSamples, s.samples());
  for (std::size_t k = 0; k < prev.n; ++k) {
    const std::size_t j = s.samples() - prev.n + k;
    prev.t[k] = s.relative_time_s[j];
    prev.v[k] = s.voltage_v[j];
    prev.i[k] = s.current_a[j];
  }
  prev.temp_c = s.temperature_c.back();
}

namespace {

/// R0 from the voltage step between a rest's tail and the onset of the step
/// after it (lines through kStepFitSamples samples on each side, each at its
/// boundary sample), current normalized by f. NaN when not a discharge onset.
double onset_resistance(const Tail& rb, const nasa::Step& d, int f) {
  const std::size_t n = d.samples();
  if (n < 2 || rb.n == 0) return kNaN;
  double mean_i = 0.0;
  for (double i : d.current_a) mean_i += f * i;
  mean_i /= static_cast<double>(n);
  std::size_t j0 = 0;
  while (j0 + 1 < n && !(f * d.current_a[j0] <= 0.5 * mean_i)) ++j0;
  const std::size_t kd = std::min(kStepFitSamples, n - j0);
  const double v_rest = line_at(rb.t, rb.v, rb.n, rb.t[rb.n - 1]);
  const double v_on = line_at(&d.relative_time_s[j0], &d.voltage_v[j0], kd, d.relative_time_s[j0]);
  const double di = f * (mean_of(&d.current_a[j0], kd) - mean_of(rb.i, rb.n));
  const double r = (v_on - v_rest) / di;
  return di < 0 && r > 0 && r < 5 ? r : kNaN;
}

/// OCV = V - I R0(T) - V1 - V2 over a (normalized) discharge, V1 and V2
/// propagated with the given R (at t_ref) and C; SOC 1 -> 0 by its charge.
void rc_compensated(const nasa::Step& d, const CellParams& base, double r0, double r1, double c1, double r2, double c2,
                    std::vector<double>& soc, std::vector<double>& ocv) {
  const std::size_t n = d.samples();
  soc.assign(n, 0.0);
  ocv.assign(n, 0.0);
  const double q_total = -trapz(d.relative_time_s, d.current_a);
  double q = 0.0, v1 = 0.0, v2 = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    if (k > 0) q += -0.5 * (d.current_a[k] + d.current_a[k - 1]) * (d.relative_time_s[k] - d.relative_time_s[k - 1]);
    const double i = d.current_a[k];
    const double arr = arrhenius(base, d.temperature_c[k]);
    ocv[k] = d.voltage_v[k] - i * r0 * arr - v1 - v2;
    soc[k] = 1.0 - q / q_total;
    if (k + 1 < n) {
      const double h = d.relative_time_s[k + 1] - d.relative_time_s[k];
      const double R1 = r1 * arr, R2 = r2 * arr;
      const double a1 = std::exp(-h / (R1 * c1)), a2 = std::exp(-h / (R2 * c2));
      v1 = a1 * v1 + (1 - a1) * R1 * i;
      v2 = a2 * v2 + (1 - a2) * R2 * i;
    }
  }
}

/// RMS difference of two tables over SOC 0.05-0.95 (91 points); NaN if either is empty.
double rms_between(const OcvTable& a, const OcvTable& b) {
  if (a.soc.empty() || b.soc.empty()) return kNaN;
  double s = 0.0;
  constexpr int kN = 91;
  for (int k = 0; k < kN; ++k) {
    const double x = 0.05 + 0.9 * k / (kN - 1);
    const double d = ocv_at(a, x) - ocv_at(b, x);
    s += d * d;
  }
  return std::sqrt(s / kN);
}

}  // namespace

void Calibrator::State::collect(const nasa::Step& s) {
  // Every pulsed-load test, summarized: its discharged charge and whether it
  // ran down to the cut-off (A46).
  {
    const bool pl = is_pulsed_load(s), post = is_rest_post_pulsed_load(s);
    if (pl && !in_test_summary) {
      tests.emplace_back();
      tests.back().r.pulse_test = true;
      tests.back().r.step = s.number;
      tests.back().r.date = s.date;
      tests.back().r.v_start_v = s.voltage_v.front();
      in_test_summary = true;
    }
    if (in_test_summary && (pl || post)) {
      PulseTestSummary& t = tests.back();
      if (t.gap_pending) {
        const double gap = s.time_s.front() - t.gap_t;
        if (gap > 0 && gap < 60) t.q_raw_as += -t.gap_i * gap;
      }
      t.q_raw_as += -trapz(s.relative_time_s, s.current_a);
      t.gap_pending = s.type != 'R';
      t.gap_t = s.time_s.back();
      t.gap_i = s.current_a.back();
      if (s.type == 'D') {
        if (t.factor == 0) t.factor = own_factor(s, true);
        ++t.pulses;
        t.longest_pulse_s = std::max(t.longest_pulse_s, s.duration_s());
        t.last_pulse_s = s.duration_s();
        t.last_pulse_v_end = s.voltage_v.back();
        t.v_min = std::min(t.v_min, *std::min_element(s.voltage_v.begin(), s.voltage_v.end()));
      }
      t.r.samples += s.samples();
      t.r.duration_s += s.duration_s();
      t.r.v_end_v = s.voltage_v.back();
      if (post) in_test_summary = false;
    } else {
      in_test_summary = false;
    }
  }
  // The first pulsed-load test: from its first 'pulsed load' step to its
  // 'rest post pulsed load' (or the first step of another kind).
  if (pulse_state < 2) {
    const bool pl = is_pulsed_load(s), post = is_rest_post_pulsed_load(s);
    if (pulse_state == 0 && pl) {
      pulse_state = 1;
      pulse_capacity_ah = refs.empty() ? 0.0 : refs.back().r.capacity_ah;
      pulse_factor = 0;
    }
    if (pulse_state == 1) {
      if (pl || post) {
        pulse_steps.push_back(s);
        if (pulse_factor == 0 && s.type == 'D') pulse_factor = own_factor(s, true);
      }
      if (post || !(pl || post)) {
        pulse_state = 2;
        if (pulse_factor == 0) pulse_factor = 1;
        for (auto& p : pulse_steps) scale_current(p, pulse_factor);
      }
    }
  }
  // Ageing: R0 at the first pulse of every pulsed-load test.
  if (is_pulsed_load(s) && s.type == 'D') {
    if (!in_pulse_test && prev.valid && prev.type == 'R') {
      PulseResistance pr;
      pr.step = s.number;
      pr.date = s.date;
      pr.r0_measured_ohm = onset_resistance(prev, s, own_factor(s, true));
      pr.temp_c = std::isfinite(prev.temp_c) ? prev.temp_c : s.temperature_c.front();
      pr.r0_ohm = pr.r0_measured_ohm / arrhenius(base, pr.temp_c);
      if (std::isfinite(pr.r0_measured_ohm)) {
        pulse_r.push_back(pr);
        pulse_r_ref.push_back(refs.empty() ? std::numeric_limits<std::size_t>::max() : refs.size() - 1);
      }
    }
    in_pulse_test = true;
  } else if (!is_pulsed_load(s)) {
    in_pulse_test = false;
  }
  // The first reference power discharge after a reference charge and a rest, with the rest after it.
  if (power_state == 1) {
    if (s.type == 'R') {
      power_steps.push_back(s);
      scale_current(power_steps.back(), power_factor);
    }
    power_state = 2;
  } else if (power_state == 0 && is_reference_power_discharge(s) && s.samples() >= 10 && prev.valid && prev.type == 'R' &&
             nasa::normalized_comment(prev_prev_comment) == "reference charge") {
    power_steps.push_back(s);
    power_factor = own_factor(s, true);
    scale_current(power_steps.back(), power_factor);
    power_state = 1;
  }
  if (!have_ref_charge && is_reference_charge(s) && s.samples() >= opt.min_ocv_samples) {
    ref_charge = s;
    scale_current(ref_charge, own_factor(s, false));
    have_ref_charge = true;
  }
}

RcFit Calibrator::State::fit_rc(const nasa::Step& d, const nasa::Step& rest, double mean_i) {
  RcFit rc;
  rc.rest_step = rest.number;
  rc.temp_c = rest.temperature_missing ? kNaN : rest.temperature_c.front();
  const double f = ocv_factor;
  // Samples of the rest with the current off (a logger may record the first
  // one or two with the current still decaying).
  std::size_t k0 = 0;
  while (k0 < rest.samples() && std::fabs(f * rest.current_a[k0]) > 0.05 * std::fabs(mean_i)) ++k0;
  const std::size_t n = rest.samples() - k0;
  const double span = n >= 2 ? rest.relative_time_s.back() - rest.relative_time_s[k0] : 0.0;
  if (n < 20 || span < 120.0) {
    rc.note = "the rest after the discharge (" + step_label(rest) + ") is too short for a relaxation fit (" +
              std::to_string(n) + " samples, " + printf_number("%.0f", span) + " s)";
    return rc;
  }
  const std::size_t stride = std::max<std::size_t>(1, n / 2000);
  std::vector<double> t, v;
  for (std::size_t k = k0; k < rest.samples(); k += stride) {
    t.push_back(rest.relative_time_s[k] - rest.relative_time_s[k0]);
    v.push_back(rest.voltage_v[k]);
  }
  const double dt = median_dt(rest.relative_time_s);
  const Exp2 e = fit_exp2(t, v, std::max(1.0, 0.5 * dt), 3.0 * span);
  if (!std::isfinite(e.sse) || !(e.a1 < 0 && e.a2 < 0)) {
    rc.note = "no two-exponential relaxation (rising voltage) in " + step_label(rest);
    return rc;
  }
  // Unit-resistance response of each pair to the discharge current, up to
  // the first rest sample (the current flows until the rest begins).
  const double d_dt = median_dt(d.relative_time_s);
  double gap = rest.time_s.front() - d.time_s.back();
  if (!(gap > 0 && gap < 10 * d_dt)) gap = d_dt;
  auto unit_response = [&](double tau) {
    double x = 0.0;
    for (std::size_t k = 0; k < d.samples(); ++k) {
      const double h = k + 1 < d.samples() ? d.relative_time_s[k + 1] - d.relative_time_s[k] : gap;
      const double a = std::exp(-h / tau);
      x = a * x + (1 - a) * f * d.current_a[k];
    }
    return x * std::exp(-(rest.relative_time_s[k0] - rest.relative_time_s.front()) / tau);
  };
  const double g1 = unit_response(e.tau1), g2 = unit_response(e.tau2);
  const double r1 = e.a1 / g1, r2 = e.a2 / g2;
  if (!(r1 > 0 && r1 < 1 && r2 > 0 && r2 < 1)) {
    rc.note = "the relaxation fit of " + step_label(rest) + " gives R1 = " + printf_number("%.4g", r1) + ", R2 = " + printf_number("%.4g", r2) + " Ohm";
    return rc;
  }
  const double arr = arrhenius(base, rc.temp_c);
  rc.fitted = true;
  rc.tau1_s = e.tau1;
  rc.tau2_s = e.tau2;
  rc.r1_ohm = r1 / arr;
  rc.r2_ohm = r2 / arr;
  rc.c1_farad = e.tau1 / r1;  // tau = R(T) C, C independent of T (the twin's model)
  rc.c2_farad = e.tau2 / r2;
  rc.rms_residual_v = std::sqrt(e.sse / static_cast<double>(t.size()));
  return rc;
}

void Calibrator::State::process_ocv(const nasa::Step* rest) {
  ocv_pending = false;
  ocv_done = true;
  nasa::Step& d = stored;
  const std::size_t n = d.samples();
  const double f = ocv_factor;
  double mean_i = 0.0;
  for (double i : d.current_a) mean_i += f * i;
  mean_i /= static_cast<double>(n);
  // Onset: the first sample carrying at least half the discharge current;
  // the voltage step is taken between lines through the last samples of the
  // rest and the first samples of the discharge, each at its boundary sample.
  std::size_t j0 = 0;
  while (j0 + 1 < n && !(f * d.current_a[j0] <= 0.5 * mean_i)) ++j0;
  const std::size_t kd = std::min(kStepFitSamples, n - j0);
  const Tail& rb = rest_before;
  const double v_rest = line_at(rb.t, rb.v, rb.n, rb.t[rb.n - 1]);
  const double v_on = line_at(&d.relative_time_s[j0], &d.voltage_v[j0], kd, d.relative_time_s[j0]);
  const double di = f * (mean_of(&d.current_a[j0], kd) - mean_of(rb.i, rb.n));
  const double dv = v_on - v_rest;
  const double r_meas = dv / di;
  if (!(di < 0) || !(r_meas > 0 && r_meas < 5))
    fail(step_label(d) + ": R_int from the step after data.step(" + std::to_string(rest_before.number) + "): a voltage step of " +
         printf_number("%+.4f", dv) + " V for a current step of " + printf_number("%+.4f", di) + " A gives " + printf_number("%.4g", r_meas) +
         " Ohm, not a positive resistance");
  double t_on = rest_before.temp_c;
  if (!std::isfinite(t_on)) t_on = d.temperature_c[j0];
  part.r_int_measured_ohm = r_meas;
  part.r_int_temp_c = std::isfinite(t_on) ? t_on : kNaN;
  part.r_int_ohm = r_meas / arrhenius(base, t_on);
  part.r_int_step = d.number;
  part.discharge_current_a = std::fabs(mean_i);
  if (!std::isfinite(t_on))
    warn("no temperature at the onset of " + step_label(d) + ": R_int is taken as measured, i.e. as if at t_ref");

  // R1, C1, R2, C2: fitted to the rest after the discharge, else built-in RW9.
  RcFit rc = rest ? fit_rc(d, *rest, mean_i) : RcFit{};
  if (!rest) rc.note = "no rest step follows " + step_label(d);
  if (!rc.fitted) {
    warn("R1, C1, R2, C2 not fitted (" + rc.note + "): built-in RW9 values used");
    rc.r1_ohm = base.r1_ohm;
    rc.c1_farad = base.c1_farad;
    rc.r2_ohm = base.r2_ohm;
    rc.c2_farad = base.c2_farad;
  }
  part.rc = rc;

  // One pass: SOC (trapezoidal charge, 1 at the start, 0 at the end), the
  // paper's OCV and the RC-compensated OCV. The arrays of the stored step are
  // reused for the results (time -> SOC, temperature -> paper OCV, voltage ->
  // rc OCV) so no second copy of the discharge is held.
  const double q_total = -trapz(d.relative_time_s, d.current_a) * f;  // A s, positive
  double q = 0.0, v1 = 0.0, v2 = 0.0, t_sum = 0.0;
  std::size_t t_n = 0;
  const double r0_ref = part.r_int_ohm;
  for (std::size_t k = 0; k < n; ++k) {
    if (k > 0) q += -0.5 * f * (d.current_a[k] + d.current_a[k - 1]) * (d.relative_time_s[k] - d.relative_time_s[k - 1]);
    const double i = f * d.current_a[k];
    const double temp = d.temperature_c[k];
    const double arr = arrhenius(base, temp);
    if (std::isfinite(temp)) t_sum += temp, ++t_n;
    const double vt = d.voltage_v[k];
    const double ocv_paper = vt - i * r_meas;
    const double ocv_rc = vt - i * r0_ref * arr - v1 - v2;
    if (k + 1 < n) {  // propagate V1, V2 over [t_k, t_k+1] under I_k (zero-order hold)
      const double h = d.relative_time_s[k + 1] - d.relative_time_s[k];
      const double r1 = rc.r1_ohm * arr, r2 = rc.r2_ohm * arr;
      const double a1 = std::exp(-h / (r1 * rc.c1_farad)), a2 = std::exp(-h / (r2 * rc.c2_farad));
      v1 = a1 * v1 + (1 - a1) * r1 * i;
      v2 = a2 * v2 + (1 - a2) * r2 * i;
    }
    d.time_s[k] = 1.0 - q / q_total;
    d.temperature_c[k] = ocv_paper;
    d.voltage_v[k] = ocv_rc;
  }
  const double t_mean = t_n ? t_sum / static_cast<double>(t_n) : kNaN;
  part.paper_bias_predicted_v = std::fabs(mean_i) * (rc.r1_ohm + rc.r2_ohm) * arrhenius(base, t_mean);
  const std::string where = source + ": OCV from " + step_label(d);
  part.ocv_paper = resample_ocv(d.time_s, d.temperature_c, opt.ocv_points, where);
  part.ocv_rc = resample_ocv(d.time_s, d.voltage_v, opt.ocv_points, where);
  const std::size_t stride = std::max<std::size_t>(1, (n + opt.plot_points - 1) / std::max<std::size_t>(1, opt.plot_points));
  for (std::size_t k = 0; k < n; k += stride) {
    part.raw_soc.push_back(d.time_s[k]);
    part.raw_ocv_paper_v.push_back(d.temperature_c[k]);
    part.raw_ocv_rc_v.push_back(d.voltage_v[k]);
  }
  stored = nasa::Step{};  // release the copy
}

FileSummary Calibrator::State::summary() const {
  FileSummary s;
  s.steps = steps;
  s.empty_steps = empty;
  s.temperature_missing_steps = temp_missing;
  s.largest_step_bytes = largest;
  s.other_groups = other_groups;
  for (const auto& [k, t] : types) s.types.push_back(t);
  for (const auto& [k, g] : groups) s.groups.push_back(g);
  // Sign per type: a discharge step removes charge, a charge step adds it;
  // rests follow the discharge steps (the file's convention).
  auto find = [&](char c) -> StepTypeStats* {
    for (auto& t : s.types)
      if (t.type == c) return &t;
    return nullptr;
  };
  StepTypeStats* d = find('D');
  StepTypeStats* c = find('C');
  const int fd = d && d->charge_raw_ah > 0 ? -1 : 1;
  const int fc = c && c->charge_raw_ah < 0 ? -1 : 1;
  for (auto& t : s.types) t.sign_factor = t.type == 'C' ? (c ? fc : fd) : fd;
  if (!d && !c) s.sign_convention = "no charge or discharge steps: current taken as stored";
  else if ((d ? fd : fc) == -1 && (c ? fc : fd) == -1)
    s.sign_convention = "discharge current is stored positive (charge negative); normalized to charge positive (x -1)";
  else if ((d ? fd : fc) == 1 && (c ? fc : fd) == 1)
    s.sign_convention = "charge current is stored positive, as in krbms (x +1)";
  else
    s.sign_convention = "the stored sign depends on the step type (C x " + std::to_string(fc) + ", D x " +
                        std::to_string(fd) + "): normalized per type";
  return s;
}

Calibrator::Calibrator(CalibrationOptions options, std::string source_name) : s_(std::make_unique<State>()) {
  s_->opt = std::move(options);
  s_->source = std::move(source_name);
  s_->windows.resize(s_->opt.fit_windows.size());
  if (s_->opt.ocv_points < 2 || s_->opt.ocv_points > 64)
    throw UsageError("OCV table of " + std::to_string(s_->opt.ocv_points) + " points: the controller's table holds 2 to 64");
}
Calibrator::~Calibrator() = default;
void Calibrator::add(const nasa::Step& step) { s_->add(step); }
FileSummary Calibrator::summary() const { return s_->summary(); }

/// The sign convention from all steps; every reference discharge must discharge.
void Calibrator::State::check_signs(FileSummary& file) {
  const FileSummary stats = summary();
  file.types = stats.types;
  file.groups = stats.groups;
  file.other_groups = stats.other_groups;
  file.sign_convention = stats.sign_convention;
  file.steps = stats.steps;
  file.temperature_missing_steps = stats.temperature_missing_steps;
  file.largest_step_bytes = std::max(file.largest_step_bytes, stats.largest_step_bytes);
  const int fd = file.sign_factor('D');
  for (const auto& rs : refs) {
    if (rs.r.samples >= opt.min_reference_samples && rs.raw_charge_ah * fd > 0)
      fail("data.step(" + std::to_string(rs.r.step) + ") ('reference discharge'): does not discharge: its net charge is " +
              printf_number("%+.4f", rs.raw_charge_ah * fd) + " Ah in the file's discharge sign convention (" + file.sign_convention + ")");
  }
  if (ocv_done && ocv_factor != fd)
    fail("data.step(" + std::to_string(part.r_int_step) +
            ") ('reference discharge'): its current has the opposite sign of the other discharge steps");

}

/// The usable reference discharges (long enough, complete: ending near the
/// lowest end voltage, i.e. at the cut-off), Q_fresh and the SOH range;
/// returns how many references Q_fresh is the mean of.
std::size_t Calibrator::State::select_references(CalibrationResult& r, const FileSummary& file, double& soh_min,
                                                  double& soh_max) {
  double v_end_min = std::numeric_limits<double>::infinity();
  for (const auto& rs : refs)
    if (rs.r.samples >= opt.min_reference_samples) v_end_min = std::min(v_end_min, rs.r.v_end_v);
  for (const auto& rs : refs) {
    if (rs.r.samples < opt.min_reference_samples) {
      r.skipped_references.push_back(rs.r.step);
      warn("data.step(" + std::to_string(rs.r.step) + ") ('reference discharge'): only " + std::to_string(rs.r.samples) +
              " samples: skipped");
    } else if (rs.r.v_end_v > v_end_min + opt.incomplete_margin_v) {
      r.skipped_references.push_back(rs.r.step);
      warn("data.step(" + std::to_string(rs.r.step) + ") ('reference discharge'): ends at " + printf_number("%.3f", rs.r.v_end_v) +
              " V, above the cut-off (" + printf_number("%.3f", v_end_min) + " V): incomplete, skipped");
    } else {
      r.references.push_back(rs.r);
    }
  }
  if (r.references.empty() && !pulse_steps.empty()) return select_pulse_tests(r, soh_min, soh_max);
  if (r.references.empty()) {
    std::string found;
    for (const auto& g : file.groups)
      if (found.size() < 400) found += (found.empty() ? "" : ", ") + std::string(1, g.type) + " " + quote_input(g.comment);
    fail(std::string(refs.empty() ? "no reference discharge" : "no usable reference discharge") +
            ": no step of type 'D' with comment 'reference discharge'" +
            (refs.empty() ? "" : " of at least " + std::to_string(opt.min_reference_samples) + " samples") +
            " and no pulsed-load test ('pulsed load (rest)' / 'pulsed load (discharge)') to take the capacity from (steps found: " +
            (found.empty() ? "none" : found) + ")");
  }
  if (!ocv_done)
    fail("no reference discharge of at least " + std::to_string(opt.min_ocv_samples) +
            " samples follows a rest step: R_int and the OCV cannot be measured");
  const std::size_t n_fresh = std::min<std::size_t>(3, r.references.size());
  if (n_fresh < 3) warn("only " + std::to_string(n_fresh) + " reference discharge(s): Q_fresh is their mean");
  set_q_fresh(r, n_fresh, soh_min, soh_max);
  if (!(r.q_fresh_ah > 0)) fail("the reference discharges deliver no charge (Q_fresh = 0)");
  return n_fresh;
}

/// Q_fresh = the mean of the first n_fresh capacities, or --q-ah; the SOH of each.
void Calibrator::State::set_q_fresh(CalibrationResult& r, std::size_t n_fresh, double& soh_min, double& soh_max) const {
  double q = 0.0;
  for (std::size_t k = 0; k < n_fresh; ++k) q += r.references[k].capacity_ah;
  r.q_fresh_ah = n_fresh ? q / static_cast<double>(n_fresh) : 0.0;
  if (opt.q_ah > 0) {
    r.q_fresh_ah = opt.q_ah;
    r.capacity_from = "--q-ah";
  }
  soh_min = std::numeric_limits<double>::infinity();
  soh_max = 0.0;
  for (auto& ref : r.references) {
    ref.soh = ref.capacity_ah / r.q_fresh_ah;
    soh_min = std::min(soh_min, ref.soh);
    soh_max = std::max(soh_max, ref.soh);
  }
  if (r.references.empty()) soh_min = soh_max = 1.0;  // --q-ah and no complete capacity test: SOH 1 (warned)
}

/// A file without a usable reference discharge (docs/assumptions.md A46):
/// the capacity of every pulsed-load test that ran down to the cut-off, Q_fresh
/// the mean of the first three (or --q-ah), R_int the onset resistance of the
/// first test's first pulse. Returns how many capacities Q_fresh is the mean of.
std::size_t Calibrator::State::select_pulse_tests(CalibrationResult& r, double& soh_min, double& soh_max) {
  r.pulse_only = true;
  r.capacity_from = "pulsed-load tests";
  for (const auto& t : tests) {
    if (!t.complete()) {
      warn("the pulsed-load test from data.step(" + std::to_string(t.r.step) + ") does not run down to the cut-off (its last " +
           "pulse is not cut short at the lowest voltage of its pulses): not a capacity");
      continue;
    }
    ReferenceDischarge c = t.r;
    c.capacity_ah = t.charge_ah();
    c.mean_current_a = 0.0;
    r.references.push_back(c);
  }
  if (r.references.empty() && !(opt.q_ah > 0))
    fail("no reference discharge, and no pulsed-load test runs down to the cut-off (from data.step(" +
         std::to_string(pulse_steps.front().number) + ")): the capacity is unknown; give it with --q-ah");
  if (r.references.empty()) warn("no capacity test in the file: SOH 1 at --q-ah");
  const std::size_t n_fresh = std::min<std::size_t>(3, r.references.size());
  if (n_fresh > 0 && n_fresh < 3) warn("only " + std::to_string(n_fresh) + " complete pulsed-load test(s): Q_fresh is their mean");
  set_q_fresh(r, n_fresh, soh_min, soh_max);
  if (!(r.q_fresh_ah > 0)) fail("the pulsed-load tests deliver no charge (Q_fresh = 0)");
  // The SOC scale of the pulse OCV: the test's own charge when it reached the
  // cut-off, else (--q-ah) the given capacity.
  pulse_capacity_ah = !tests.empty() && tests.front().complete() ? 0.0 : opt.q_ah;
  if (pulse_r.empty())
    fail("no reference discharge, and the first pulse of the pulsed-load test from data.step(" +
         std::to_string(pulse_steps.front().number) + ") does not follow a rest: R_int cannot be measured");
  const PulseResistance& p = pulse_r.front();
  r.r_int_ohm = p.r0_ohm;
  r.r_int_measured_ohm = p.r0_measured_ohm;
  r.r_int_temp_c = std::isfinite(p.temp_c) ? p.temp_c : kNaN;
  r.r_int_step = p.step;
  r.rc.note = "no reference discharge, so no relaxation after one; the dynamic fit on the pulses replaces them";
  if (r.ocv_method != OcvMethod::kAuto && r.ocv_method != OcvMethod::kPulse)
    fail(std::string("--ocv-method ") + to_string(r.ocv_method) +
         " needs a reference discharge; a file with only a pulsed-load test has the pulse OCV (--ocv-method pulse or auto)");
  return n_fresh;
}

/// Issue 16: pulse and average OCV, the dynamic fit, the rc table with the
/// fitted R and C, the comparison with the pulse OCV, the OCV method.
void Calibrator::State::fit_ocvs_and_dynamics(CalibrationResult& r) {
  if (!pulse_steps.empty()) {
    r.pulse_first_step = pulse_steps.front().number;
    r.pulse_last_step = pulse_steps.back().number;
    const std::string where = source + ": pulsed-load test data.step(" + std::to_string(r.pulse_first_step) + ".." +
                              std::to_string(r.pulse_last_step) + ")";
    try {
      r.pulse = pulse_ocv(pulse_steps, pulse_capacity_ah, opt.ocv_points, where);
      r.ocv_pulse = r.pulse.table;
      for (const auto& w : r.pulse.warnings) warnings.push_back(w);
    } catch (const InputError& e) {
      warn(std::string(e.what()) + ": no pulse OCV");
    }
  }
  if (have_ref_charge && !ocv_discharge.empty()) {
    try {
      r.ocv_average = average_ocv(ref_charge, ocv_discharge, opt.ocv_points,
                                  source + ": average OCV of data.step(" + std::to_string(ref_charge.number) + ") and data.step(" +
                                      std::to_string(ocv_discharge.number) + ")");
    } catch (const InputError& e) {
      warn(std::string(e.what()) + ": no average OCV");
    }
  }
  if (!r.ocv_pulse.soc.empty()) {
    CellParams fit_base = base;
    fit_base.ocv = r.ocv_pulse;
    FitSegment pulse;
    pulse.steps = std::move(pulse_steps);
    pulse.capacity_ah = r.pulse.capacity_ah;
    // Not below the last rest before the final pulse: the OCV there is extrapolated.
    const std::size_t np = r.pulse.points.size();
    const double soc_min = np >= 2 ? std::max(0.0, r.pulse.points[np - 2].soc) : 0.0;
    pulse.soc_min = soc_min;
    pulse.label = "pulsed-load test data.step(" + std::to_string(r.pulse_first_step) + ".." + std::to_string(r.pulse_last_step) + ")";
    r.fit_segments.push_back(std::move(pulse));
    if (!power_steps.empty()) {
      FitSegment power;
      power.label = "reference power discharge data.step(" + std::to_string(power_steps.front().number) + ".." +
                    std::to_string(power_steps.back().number) + ")";
      power.steps = std::move(power_steps);
      power.capacity_ah = r.pulse.capacity_ah;
      power.soc_min = soc_min;
      r.fit_segments.push_back(std::move(power));
    }
    if (opt.fit_to_step > 0) {  // --fit-to-step: the later steps held out (validate them)
      for (auto& seg : r.fit_segments) {
        auto& st = seg.steps;
        st.erase(std::remove_if(st.begin(), st.end(), [&](const nasa::Step& x) { return x.number > opt.fit_to_step; }), st.end());
        if (!st.empty())
          seg.label += " up to data.step(" + std::to_string(st.back().number) + ") (--fit-to-step)";
      }
      r.fit_segments.erase(std::remove_if(r.fit_segments.begin(), r.fit_segments.end(),
                                          [](const FitSegment& g) { return g.steps.empty(); }),
                           r.fit_segments.end());
      if (r.fit_segments.empty())
        fail("--fit-to-step " + std::to_string(opt.fit_to_step) + ": no step of the pulsed-load test data.step(" +
             std::to_string(r.pulse_first_step) + "..) or the power discharge is left to fit");
    }
    r.dynamic = fit_thevenin(r.fit_segments, fit_base, r.r_int_ohm);
    if (!r.dynamic.fitted) warn("R0..C2 not fitted to the pulsed-load test: " + r.dynamic.note);
  }
  if (r.dynamic.fitted && !ocv_discharge.empty()) {
    r.ocv_rc_relaxation = r.ocv_rc;
    std::vector<double> soc, ocv;
    rc_compensated(ocv_discharge, base, r.dynamic.r0_ohm, r.dynamic.r1_ohm, r.dynamic.c1_farad, r.dynamic.r2_ohm,
                   r.dynamic.c2_farad, soc, ocv);
    r.ocv_rc = resample_ocv(soc, ocv, opt.ocv_points, source + ": rc OCV from data.step(" + std::to_string(r.r_int_step) + ")");
  }
  r.rms_vs_pulse_paper_v = rms_between(r.ocv_paper, r.ocv_pulse);
  r.rms_vs_pulse_rc_v = rms_between(r.ocv_rc, r.ocv_pulse);
  r.rms_vs_pulse_rc_relaxation_v = rms_between(r.ocv_rc_relaxation, r.ocv_pulse);
  r.rms_vs_pulse_average_v = rms_between(r.ocv_average, r.ocv_pulse);
  if (r.ocv_method == OcvMethod::kAuto) r.ocv_method = r.ocv_pulse.soc.empty() ? OcvMethod::kRc : OcvMethod::kPulse;
  if (r.ocv_method == OcvMethod::kPulse && r.ocv_pulse.soc.empty())
    fail("--ocv-method pulse: no pulsed-load test (steps with comment 'pulsed load (rest)' / 'pulsed load (discharge)')");
  if (r.ocv_method == OcvMethod::kAverage && r.ocv_average.soc.empty())
    fail("--ocv-method average: needs a 'reference charge' step of at least " + std::to_string(opt.min_ocv_samples) +
            " samples and the OCV reference discharge");
}

/// Ageing: R0 (t_ref) at the first pulse of every pulsed-load test against
/// the SOH of the reference discharge before it; R0 = a + b (1 - SOH).
void Calibrator::State::fit_ageing(CalibrationResult& r) const {
  {
    std::vector<double> xs, ys;
    for (std::size_t k = 0; k < pulse_r.size(); ++k) {
      PulseResistance pr = pulse_r[k];
      if (r.pulse_only) {  // the SOH of the pulsed-load test the pulse opens (A46), if it reached the cut-off
        const PulseTestSummary* t = nullptr;
        for (const auto& x : tests)
          if (x.r.step <= pr.step) t = &x;
        if (!t || !t->complete()) continue;
        pr.soh = t->charge_ah() / r.q_fresh_ah;
      } else {
        if (pulse_r_ref[k] >= refs.size()) continue;
        pr.soh = refs[pulse_r_ref[k]].r.capacity_ah / r.q_fresh_ah;
      }
      r.pulse_resistances.push_back(pr);
      xs.push_back(1.0 - pr.soh);
      ys.push_back(pr.r0_ohm);
    }
    AgeingFit& a = r.ageing;
    a.points = xs.size();
    if (xs.size() >= 3) {
      double mx = 0, my = 0;
      for (std::size_t k = 0; k < xs.size(); ++k) mx += xs[k], my += ys[k];
      mx /= static_cast<double>(xs.size());
      my /= static_cast<double>(xs.size());
      double sxx = 0, sxy = 0;
      for (std::size_t k = 0; k < xs.size(); ++k) sxx += (xs[k] - mx) * (xs[k] - mx), sxy += (xs[k] - mx) * (ys[k] - my);
      if (sxx > 0) {
        a.fitted = true;
        a.slope_ohm = sxy / sxx;
        a.r0_fresh_ohm = my - a.slope_ohm * mx;
        a.growth_at_soh80 = 0.2 * a.slope_ohm / a.r0_fresh_ohm;
        double ss = 0;
        for (std::size_t k = 0; k < xs.size(); ++k) {
          const double d = ys[k] - a.r0_fresh_ohm - a.slope_ohm * xs[k];
          ss += d * d;
        }
        a.rms_residual_ohm = std::sqrt(ss / static_cast<double>(xs.size()));
        a.soh_min = 1.0 - *std::max_element(xs.begin(), xs.end());
      }
    }
  }

}

/// Issue 28: R0..C2, Ea and the structure fitted on the declared windows,
/// each simulated as krbms validate simulates it (SOC from the rest before
/// it, the SOH of the last reference discharge before it with the cell's
/// ageing laws, currents in the project's sign by step type).
void Calibrator::State::fit_declared(CalibrationResult& r, const FileSummary& file) {
  if (opt.fit_windows.empty()) return;
  const OcvTable& ocv = r.ocv_method == OcvMethod::kPulse     ? r.ocv_pulse
                        : r.ocv_method == OcvMethod::kAverage ? r.ocv_average
                        : r.ocv_method == OcvMethod::kPaper   ? r.ocv_paper
                                                              : r.ocv_rc;
  const double r0_growth = r.ageing.fitted && r.ageing.growth_at_soh80 > -0.5 && r.ageing.growth_at_soh80 < 5.0
                               ? r.ageing.growth_at_soh80
                               : base.r0_growth_at_soh80;
  const int fd = file.sign_factor('D'), fc = file.sign_factor('C');
  std::vector<FitSegment> segs;
  for (std::size_t w = 0; w < windows.size(); ++w) {
    const auto [first, last] = opt.fit_windows[w];
    const std::string name = "--fit-steps " + std::to_string(first) + "-" + std::to_string(last);
    Window& win = windows[w];
    if (!win.have_rest || win.rest.type != 'R' || win.rest.empty())
      fail(name + ": data.step(" + std::to_string(first - 1) +
           ") before the window is not a rest with samples (the window's SOC is taken from a rest's voltage)");
    if (win.steps.empty())
      fail(name + ": the file has no step with samples in data.step(" + std::to_string(first) + ".." + std::to_string(last) + ")");
    double soh = 1.0;
    for (const auto& ref : r.references)
      if (ref.step < first) soh = ref.soh;
    FitSegment seg;
    seg.v_rest_v = rest_voltage_v(win.rest);  // as krbms validate starts a window
    seg.hyst_branch = win.branch;
    seg.capacity_ah = r.q_fresh_ah * soh;
    seg.r0_age = ageing_factor(r0_growth, soh);
    seg.rrc_age = ageing_factor(base.rrc_growth_at_soh80, soh);
    seg.steps = std::move(win.steps);
    for (auto& st : seg.steps) scale_current(st, st.type == 'C' ? fc : fd);
    seg.label = "data.step(" + std::to_string(first) + ".." + std::to_string(last) + "), SOH " + printf_number("%.3f", soh);
    r.declared_labels.push_back(seg.label);
    segs.push_back(std::move(seg));
  }
  CellParams fit_base = base;
  fit_base.ocv = ocv;
  FitStructure structure = opt.structure;
  // The pulse OCV's rests follow discharge pulses: its table is the discharge branch.
  if (structure.hysteresis && r.ocv_method == OcvMethod::kPulse) structure.ocv_branch = -1;
  r.declared = fit_thevenin(segs, fit_base, r.r_int_ohm, structure);
  r.declared_ocv_shift_v = structure.ocv_branch < 0 ? r.declared.hyst_m_volt : 0.0;
  if (!r.declared.fitted) fail("the fit on the declared steps (--fit-steps) failed: " + r.declared.note);
}

/// The cell: measured fields, RC fitted (method rc) or built-in, the rest built-in.
CellParams Calibrator::State::build_cell(const CalibrationResult& r, double soh_min, double soh_max,
                                         std::string& resistances_from, bool& use_dynamic, bool& use_fit,
                                         bool& use_ageing) const {
  CellParams c = base;
  double ocv_shift_v = 0.0;
  c.name = opt.cell_name.empty() ? std::filesystem::path(source).stem().string() : opt.cell_name;
  if (c.name.empty()) c.name = "calibrated";
  c.q_fresh_ah = r.q_fresh_ah;
  c.r0_ohm = r.r_int_ohm;
  use_dynamic = r.ocv_method != OcvMethod::kPaper && r.dynamic.fitted;
  use_fit = r.ocv_method != OcvMethod::kPaper && r.rc.fitted && !use_dynamic;
  if (use_dynamic) {
    if (r.dynamic.ea_j_per_mol > 0) c.ea_j_per_mol = r.dynamic.ea_j_per_mol;
    c.r0_ohm = r.dynamic.r0_ohm;
    c.r1_ohm = r.dynamic.r1_ohm;
    c.c1_farad = r.dynamic.c1_farad;
    c.r2_ohm = r.dynamic.r2_ohm;
    c.c2_farad = r.dynamic.c2_farad;
  }
  use_ageing = r.ocv_method != OcvMethod::kPaper && r.ageing.fitted && r.ageing.growth_at_soh80 > -0.5 &&
                          r.ageing.growth_at_soh80 < 5.0;
  if (use_ageing) c.r0_growth_at_soh80 = r.ageing.growth_at_soh80;
  if (use_dynamic) {
    // The fit sees the cell at the SOH of its reference cycle; the cell's
    // resistances are fresh (SOH 1) values that the twin ages (A2), so divide
    // by the ageing factor at that SOH (C unchanged: tau = R C is kept there).
    const double soh_fit = r.pulse.capacity_ah / r.q_fresh_ah;
    auto age = [&](double growth) { return ageing_factor(growth, soh_fit); };  // as TheveninPlant (A2)
    resistances_from = "the dynamic fit's, at t_ref (the Arrhenius extrapolation), with its Ea";
    if (age(c.r0_growth_at_soh80) > 0 && age(c.rrc_growth_at_soh80) > 0) {
      c.r0_ohm /= age(c.r0_growth_at_soh80);
      c.r1_ohm /= age(c.rrc_growth_at_soh80);
      c.r2_ohm /= age(c.rrc_growth_at_soh80);
      if (soh_fit != 1.0)
        resistances_from += ", the resistances divided by the ageing factor at the fitted cycle's SOH " +
                            printf_number("%.3f", soh_fit) + " (fresh values, A2)";
    }
  } else {
    resistances_from = "R0 = the R_int line";
  }
  if (r.declared.fitted) {  // issue 28: the fit on the declared windows replaces the others
    const TheveninFit& d = r.declared;
    c.ea_j_per_mol = d.ea_j_per_mol;
    c.r0_ohm = d.r0_ohm, c.r1_ohm = d.r1_ohm, c.c1_farad = d.c1_farad, c.r2_ohm = d.r2_ohm, c.c2_farad = d.c2_farad;
    c.hyst_m_volt = d.hyst_m_volt;
    ocv_shift_v = r.declared_ocv_shift_v;
    c.hyst_gamma = d.hyst_gamma;
    c.diff_tau_s = d.diff_tau_s;
    c.diff_gain = d.diff_gain;
    c.rsoc_soc = d.rsoc_soc;
    c.rsoc_r0_factor = d.rsoc_r0_factor, c.rsoc_r1_factor = d.rsoc_r1_factor, c.rsoc_r2_factor = d.rsoc_r2_factor;
    use_dynamic = true;
    use_fit = false;
    resistances_from = "the fit on the declared steps (--fit-steps), fresh values at t_ref (Arrhenius extrapolation) with its Ea";
  }
  if (use_fit) {
    c.r1_ohm = r.rc.r1_ohm;
    c.c1_farad = r.rc.c1_farad;
    c.r2_ohm = r.rc.r2_ohm;
    c.c2_farad = r.rc.c2_farad;
    resistances_from += "; R1, C1, R2, C2 = the relaxation fit's (the R1, C1 line)";
  } else if (!use_dynamic) {
    resistances_from += "; R1, C1, R2, C2 built-in RW9 (A1)";
  }
  c.soh_min = std::clamp(soh_min, 0.1, 1.2);  // the schema's physical range (issue 19)
  c.soh_max = std::clamp(soh_max, c.soh_min, 1.2);
  switch (r.ocv_method) {
    case OcvMethod::kPaper: c.ocv = r.ocv_paper; break;
    case OcvMethod::kPulse: c.ocv = r.ocv_pulse; break;
    case OcvMethod::kAverage: c.ocv = r.ocv_average; break;
    default: c.ocv = r.ocv_rc; break;
  }
  for (double& v : c.ocv.v_volt) v += ocv_shift_v;  // issue 28: a discharge-branch table made the mean (+M)
  return c;
}

/// The cell's `source`: where every value came from.
std::string Calibrator::State::provenance(const CalibrationResult& r, const FileSummary& file, std::size_t n_fresh,
                                          bool use_dynamic, bool use_fit, bool use_ageing) const {
  std::ostringstream src;
  const char* what = r.pulse_only ? " complete pulsed-load tests (no reference discharge)" : " reference discharges";
  src << "krbms calibrate from " << std::filesystem::path(source).filename().string() << " ("
      << nasa::to_string(file.info.version) << "): " << r.references.size() << what << " used";
  if (!r.references.empty()) {
    const ReferenceDischarge& first = r.references.front();
    src << ", the first on " << (first.date.empty() ? std::string("(no date)") : first.date) << " (data.step(" << first.step << "))";
  }
  if (r.capacity_from == "--q-ah")
    src << "; Q_fresh = " << printf_number("%.6g", r.q_fresh_ah) << " Ah GIVEN (--q-ah), not measured";
  else
    src << "; Q_fresh = mean of the first " << n_fresh << (r.pulse_only ? " (the Ah each test discharged to the cut-off)" : "");
  src << "; R_int from the rest-to-" << (r.pulse_only ? "pulse" : "discharge") << " voltage step at data.step(" << r.r_int_step
      << ")" << (std::isfinite(r.r_int_temp_c) ? ", Arrhenius-scaled to t_ref" : ", no temperature") << "; OCV ";
  switch (r.ocv_method) {
    case OcvMethod::kPaper: src << "by ohmic-drop compensation (paper) from data.step(" << r.r_int_step << ")"; break;
    case OcvMethod::kPulse:
      src << "from the rest-end voltages of the pulsed-load test data.step(" << r.pulse_first_step << ".." << r.pulse_last_step
          << ") (krbms pulse)";
      break;
    case OcvMethod::kAverage:
      src << "as the mean of reference charge data.step(" << ref_charge.number << ") and discharge data.step(" << r.r_int_step
          << ") (krbms average)";
      break;
    default: src << "by ohmic + RC compensation (krbms rc) from data.step(" << r.r_int_step << ")"; break;
  }
  if (r.declared.fitted) {
    src << "; R0, R1, C1, R2, C2, Ea" << (opt.structure.hysteresis ? ", hysteresis" : "")
        << (opt.structure.diffusion ? ", solid diffusion" : "")
        << (opt.structure.soc_points.empty() ? "" : ", SOC tables of R0, R1, R2") << " fitted (" << r.declared.solver
        << ") to the measured voltage of " << r.declared_labels.size() << " declared window(s) (";
    for (std::size_t k = 0; k < r.declared_labels.size(); ++k) src << (k ? "; " : "") << r.declared_labels[k];
    src << "), RMSE " << printf_number("%.1f", r.declared.rmse_v * 1e3) << " mV; the t_ref values EXTRAPOLATED by Arrhenius";
  } else if (use_dynamic)
    src << "; R0, R1, C1, R2, C2 fitted (" << r.dynamic.solver << ") to the measured voltage of "
        << r.fit_segments.size() << " segment(s)"
        << (opt.fit_to_step ? " up to data.step(" + std::to_string(opt.fit_to_step) + ") (--fit-to-step)" : std::string()) << " at " << printf_number("%.1f", r.dynamic.temp_c)
        << " degC, RMSE " << printf_number("%.1f", r.dynamic.rmse_v * 1e3) << " mV, with Ea = "
        << printf_number("%.0f", r.dynamic.ea_j_per_mol) << " J/mol fitted too; the t_ref values EXTRAPOLATED by Arrhenius";
  else
    src << "; R1, C1, R2, C2 "
        << (use_fit ? "fitted to the relaxation of data.step(" + std::to_string(r.rc.rest_step) + ")"
                    : std::string("built-in RW9 (docs/assumptions.md A1)"));
  src << "; thermal parameters built-in RW9; "
      << (use_ageing ? "R0 growth fitted to " + std::to_string(r.ageing.points) + " pulsed-load tests, R1/R2 growth built-in RW9"
                     : std::string("ageing parameters built-in RW9"));
  return src.str();
}

CalibrationResult Calibrator::finish(FileSummary summary) {
  State& st = *s_;
  if (st.ocv_pending) st.process_ocv(nullptr);
  if (st.pulse_state == 1) {  // the file ends inside the first pulsed-load test
    st.pulse_state = 2;
    if (st.pulse_factor == 0) st.pulse_factor = 1;
    for (auto& p : st.pulse_steps) scale_current(p, st.pulse_factor);
  }
  st.check_signs(summary);
  CalibrationResult r = std::move(st.part);
  r.ocv_method = st.opt.ocv_method;
  double soh_min = 0.0, soh_max = 0.0;
  const std::size_t n_fresh = st.select_references(r, summary, soh_min, soh_max);
  st.fit_ocvs_and_dynamics(r);
  st.fit_ageing(r);
  st.fit_declared(r, summary);
  bool use_dynamic = false, use_fit = false, use_ageing = false;
  CellParams c = st.build_cell(r, soh_min, soh_max, r.cell_resistances_from, use_dynamic, use_fit, use_ageing);
  c.source = st.provenance(r, summary, n_fresh, use_dynamic, use_fit, use_ageing);
  validate(c, st.source + ": calibrated cell");
  r.cell = c;
  r.ocv_at_half_v = ocv_at(c.ocv, 0.5);
  r.file = std::move(summary);
  r.warnings = r.file.warnings;
  for (const auto& w : st.warnings) r.warnings.push_back(w);
  return r;
}

}  // namespace krbms
