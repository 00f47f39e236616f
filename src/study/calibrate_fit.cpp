#include "krbms/study/calibrate_fit.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlopt.hpp>
#include <Eigen/Dense>

#include "krbms/base/constants.hpp"
#include "krbms/sim/diffusion.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/study/calibrate.hpp"
#include "krbms/study/twin_validation.hpp"

namespace krbms {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTie_v = 1e-6;

double arrhenius_c(const CellParams& c, double temp_c) {
  if (!std::isfinite(temp_c)) return 1.0;
  return std::exp(c.ea_j_per_mol / phys::kGasConstant_j_per_mol_k *
                  (1.0 / (temp_c + phys::kCelsiusToKelvin) - 1.0 / c.t_ref_k));
}

double trapz_range(const std::vector<double>& t, const std::vector<double>& y) {
  double a = 0.0;
  for (std::size_t k = 1; k < t.size(); ++k) a += 0.5 * (y[k] + y[k - 1]) * (t[k] - t[k - 1]);
  return a;
}

/// Fritsch-Carlson monotone cubic through (x, y) (x strictly increasing), at xq.
std::vector<double> pchip(const std::vector<double>& x, const std::vector<double>& y, const std::vector<double>& xq) {
  const std::size_t n = x.size();
  std::vector<double> h(n - 1), d(n - 1), m(n, 0.0);
  for (std::size_t k = 0; k + 1 < n; ++k) {
    h[k] = x[k + 1] - x[k];
    d[k] = (y[k + 1] - y[k]) / h[k];
  }
  if (n == 2) {
    m[0] = m[1] = d[0];
  } else {
    for (std::size_t k = 1; k + 1 < n; ++k) {
      if (d[k - 1] * d[k] <= 0) m[k] = 0.0;
      else {
        const double w1 = 2 * h[k] + h[k - 1], w2 = h[k] + 2 * h[k - 1];
        m[k] = (w1 + w2) / (w1 / d[k - 1] + w2 / d[k]);
      }
    }
    auto end_slope = [](double h0, double h1, double d0, double d1) {
      double s = ((2 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
      if (s * d0 <= 0) s = 0;
      else if (d0 * d1 <= 0 && std::fabs(s) > std::fabs(3 * d0)) s = 3 * d0;
      return s;
    };
    m[0] = end_slope(h[0], h[1], d[0], d[1]);
    m[n - 1] = end_slope(h[n - 2], h[n - 3], d[n - 2], d[n - 3]);
  }
  std::vector<double> out;
  out.reserve(xq.size());
  for (double q : xq) {
    std::size_t k = static_cast<std::size_t>(std::upper_bound(x.begin(), x.end(), q) - x.begin());
    k = k == 0 ? 0 : std::min(k - 1, n - 2);
    const double t = std::clamp((q - x[k]) / h[k], 0.0, 1.0);
    const double t2 = t * t, t3 = t2 * t;
    out.push_back((2 * t3 - 3 * t2 + 1) * y[k] + (t3 - 2 * t2 + t) * h[k] * m[k] + (-2 * t3 + 3 * t2) * y[k + 1] +
                  (t3 - t2) * h[k] * m[k + 1]);
  }
  return out;
}

void make_strictly_increasing(std::vector<double>& v) {
  // Pool-adjacent-violators, then ties broken by kTie_v.
  std::vector<double> bv, bw;
  std::vector<std::size_t> bn;
  for (double x : v) {
    bv.push_back(x);
    bw.push_back(1.0);
    bn.push_back(1);
    while (bv.size() > 1 && bv[bv.size() - 2] > bv.back()) {
      const double w = bw[bw.size() - 2] + bw.back();
      const double m = (bv[bv.size() - 2] * bw[bw.size() - 2] + bv.back() * bw.back()) / w;
      const std::size_t c = bn[bn.size() - 2] + bn.back();
      bv.pop_back(), bw.pop_back(), bn.pop_back();
      bv.back() = m, bw.back() = w, bn.back() = c;
    }
  }
  std::size_t k = 0;
  for (std::size_t b = 0; b < bv.size(); ++b)
    for (std::size_t j = 0; j < bn[b]; ++j, ++k) {
      v[k] = bv[b];
      if (k > 0) v[k] = std::max(v[k], v[k - 1] + kTie_v);
    }
}

}  // namespace

std::vector<double> ocv_grid(std::size_t points) {
  const std::size_t m = std::clamp<std::size_t>(points, 2, 64);
  std::vector<double> g(m);
  for (std::size_t k = 0; k < m; ++k) g[k] = 0.5 * (1.0 - std::cos(kPi * static_cast<double>(k) / static_cast<double>(m - 1)));
  g.front() = 0.0;
  g.back() = 1.0;
  return g;
}

double extrapolate_rest(const std::vector<double>& t, const std::vector<double>& v, double* tau_s) {
  if (tau_s) *tau_s = 0.0;
  const std::size_t n = t.size();
  if (n == 0) return std::numeric_limits<double>::quiet_NaN();
  const double v_end = v.back();
  const double span = t.back() - t.front();
  std::size_t k0 = 0;
  while (k0 < n && t[k0] - t.front() < 0.5 * span) ++k0;
  const std::size_t m = n - k0;
  if (m < 6 || !(span > 0)) return v_end;
  // Variable projection: for fixed tau, E and a are linear.
  auto solve = [&](double tau, double* e, double* a) {
    double s1 = 0, sf = 0, sff = 0, sy = 0, sfy = 0;
    for (std::size_t k = k0; k < n; ++k) {
      const double f = std::exp(-(t[k] - t.back()) / tau);  // 1 at the last sample
      s1 += 1, sf += f, sff += f * f, sy += v[k], sfy += f * v[k];
    }
    const double det = s1 * sff - sf * sf;
    if (!(std::fabs(det) > 1e-14 * s1 * s1)) return std::numeric_limits<double>::infinity();
    *e = (sy * sff - sf * sfy) / det;
    *a = (s1 * sfy - sf * sy) / det;
    double sse = 0;
    for (std::size_t k = k0; k < n; ++k) {
      const double r = v[k] - *e - *a * std::exp(-(t[k] - t.back()) / tau);
      sse += r * r;
    }
    return sse;
  };
  const double half = t.back() - t[k0];
  double best = std::numeric_limits<double>::infinity(), best_tau = 0, e = v_end;
  constexpr int kGrid = 60;
  const double l0 = std::log(std::max(0.05 * half, 1e-3)), l1 = std::log(20.0 * half);
  for (int g = 0; g <= kGrid; ++g) {
    const double tau = std::exp(l0 + (l1 - l0) * g / kGrid);
    double ee = v_end, aa = 0.0;
    const double s = solve(tau, &ee, &aa);
    if (s < best) best = s, best_tau = tau, e = ee;
  }
  // Golden-section refinement in log tau around the best grid point.
  double lo = std::log(best_tau) - (l1 - l0) / kGrid, hi = std::log(best_tau) + (l1 - l0) / kGrid;
  for (int it = 0; it < 40; ++it) {
    const double m1 = hi - 0.618033988749895 * (hi - lo), m2 = lo + 0.618033988749895 * (hi - lo);
    double e1 = 0, a1 = 0, e2 = 0, a2 = 0;
    if (solve(std::exp(m1), &e1, &a1) < solve(std::exp(m2), &e2, &a2)) hi = m2;
    else lo = m1;
  }
  {
    double ee = v_end, aa = 0.0;
    const double tau = std::exp(0.5 * (lo + hi));
    if (solve(tau, &ee, &aa) <= best) best_tau = tau, e = ee;
  }
  // The relaxation still to come is E - v_end = -a; it must continue the
  // tail's direction and is limited to the change over the tail.
  const double tail_change = v_end - v[k0];
  const double rest_to_come = e - v_end;
  if (!std::isfinite(e) || rest_to_come * tail_change < 0) return v_end;
  if (tau_s) *tau_s = best_tau;
  if (std::fabs(rest_to_come) > std::fabs(tail_change)) return v_end + tail_change;
  return e;
}

PulseOcv pulse_ocv(const std::vector<nasa::Step>& test, double capacity_ah, std::size_t points, const std::string& where) {
  PulseOcv out;
  // Charge discharged before each rest (trapezoid within steps, ZOH across the
  // gap between steps with the last sample's current).
  double q_as = 0.0;
  std::vector<double> q_at_rest;
  std::vector<const nasa::Step*> rests;
  for (std::size_t s = 0; s < test.size(); ++s) {
    const nasa::Step& st = test[s];
    if (st.empty()) continue;
    if (st.type == 'R') {
      q_at_rest.push_back(q_as);
      rests.push_back(&st);
    }
    q_as += -trapz_range(st.relative_time_s, st.current_a);
    if (s + 1 < test.size() && !test[s + 1].empty() && st.type != 'R') {
      const double gap = test[s + 1].time_s.front() - st.time_s.back();
      if (gap > 0 && gap < 60) q_as += -st.current_a.back() * gap;
    }
  }
  if (rests.size() < 3)
    throw InputError(where + ": a pulsed-load test needs at least three rests, found " + std::to_string(rests.size()));
  out.test_charge_ah = q_as / phys::kSecondsPerHour;
  out.capacity_ah = capacity_ah > 0 ? capacity_ah : out.test_charge_ah;
  for (std::size_t r = 0; r < rests.size(); ++r) {
    const nasa::Step& st = *rests[r];
    PulseRestPoint p;
    p.step = st.number;
    p.soc = 1.0 - q_at_rest[r] / phys::kSecondsPerHour / out.capacity_ah;
    p.v_end_v = st.voltage_v.back();
    p.v_ocv_v = extrapolate_rest(st.relative_time_s, st.voltage_v, &p.tau_s);
    p.temp_c = st.temperature_c.back();
    out.points.push_back(p);
  }
  // Ascending SOC knots; points below SOC 0 replaced by the value at SOC 0.
  std::vector<double> x, y;
  for (auto it = out.points.rbegin(); it != out.points.rend(); ++it) {
    if (!x.empty() && it->soc <= x.back() + 1e-9) continue;
    x.push_back(it->soc);
    y.push_back(it->v_ocv_v);
  }
  std::size_t first_nonneg = 0;
  while (first_nonneg < x.size() && x[first_nonneg] < 0) ++first_nonneg;
  if (first_nonneg == x.size()) throw InputError(where + ": every rest of the pulsed-load test lies below SOC 0");
  if (first_nonneg > 0) {
    const std::size_t a = first_nonneg - 1, b = first_nonneg;
    const double y0 = y[a] + (y[b] - y[a]) * (0.0 - x[a]) / (x[b] - x[a]);
    x.erase(x.begin(), x.begin() + static_cast<std::ptrdiff_t>(b));
    y.erase(y.begin(), y.begin() + static_cast<std::ptrdiff_t>(b));
    if (x.front() > 1e-9) {
      x.insert(x.begin(), 0.0);
      y.insert(y.begin(), y0);
    }
  } else if (x.front() > 1e-9) {
    const double y0 = y[0] + (y[1] - y[0]) * (0.0 - x[0]) / (x[1] - x[0]);
    out.warnings.push_back(where + ": the pulsed-load test ends at SOC " + printf_number("%.3f", x[0]) +
                           ": OCV at SOC 0 extrapolated linearly");
    x.insert(x.begin(), 0.0);
    y.insert(y.begin(), y0);
  }
  if (x.back() < 1.0 - 1e-9) {  // the first rest is at full by construction; guard anyway
    x.push_back(1.0);
    y.push_back(y.back());
  }
  const std::vector<double> g = ocv_grid(points);
  std::vector<double> v = pchip(x, y, g);
  make_strictly_increasing(v);
  out.table.soc = g;
  out.table.v_volt = v;
  return out;
}

OcvTable average_ocv(const nasa::Step& charge, const nasa::Step& discharge, std::size_t points, const std::string& where) {
  auto curve = [&](const nasa::Step& s, bool up, std::vector<double>& soc) {
    const double q_total = std::fabs(trapz_range(s.relative_time_s, s.current_a));
    if (!(q_total > 0)) throw InputError(where + ": data.step(" + std::to_string(s.number) + ") carries no charge");
    soc.assign(s.samples(), 0.0);
    double q = 0.0;
    for (std::size_t k = 0; k < s.samples(); ++k) {
      if (k > 0) q += 0.5 * std::fabs(s.current_a[k] + s.current_a[k - 1]) * (s.relative_time_s[k] - s.relative_time_s[k - 1]);
      soc[k] = up ? q / q_total : 1.0 - q / q_total;
    }
  };
  std::vector<double> sc, sd;
  curve(charge, true, sc);
  curve(discharge, false, sd);
  const OcvTable c = resample_ocv(sc, charge.voltage_v, points, where + " (reference charge)");
  const OcvTable d = resample_ocv(sd, discharge.voltage_v, points, where + " (reference discharge)");
  OcvTable t;
  t.soc = c.soc;
  t.v_volt.resize(c.soc.size());
  for (std::size_t k = 0; k < t.soc.size(); ++k) t.v_volt[k] = 0.5 * (c.v_volt[k] + ocv_at(d, t.soc[k]));
  make_strictly_increasing(t.v_volt);
  return t;
}

// ------------------------------------------------------------ the dynamic fit
namespace {

/// A segment flattened: per sample the model inputs that do not depend on
/// the parameters (OCV from coulomb counting, current, Arrhenius factor, dt).
struct Flat {
  std::vector<double> ocv, soc, i, i_hold, arr, d, dt, dq, v, w;
  std::vector<std::size_t> seg_end;
  struct Seg {
    bool from_rest = false;  // SOC from the rest voltage, kept in [0, 1] (a declared window)
    double v_rest = 0.0;
    int branch = 0;
    double r0_age = 1.0, rrc_age = 1.0;
  };
  std::vector<Seg> segs;
};

void flatten(const FitSegment& seg, const CellParams& base, const OcvTable& ocv, Flat& f) {
  const bool from_rest = std::isfinite(seg.v_rest_v);
  double soc = seg.soc0;
  const nasa::Step* prev = nullptr;
  std::size_t prev_k = 0;
  for (const nasa::Step& s : seg.steps) {
    for (std::size_t k = 0; k < s.samples(); ++k) {
      if (prev) {
        const double dt = std::max(0.0, s.time_s[k] - prev->time_s[prev_k]);
        f.dt.back() = dt;
        // Mean current within a step, the last sample's across a boundary (as krbms validate).
        const double i_hold = k > 0 ? 0.5 * (s.current_a[k - 1] + s.current_a[k]) : prev->current_a[prev_k];
        f.i_hold.back() = i_hold;
        const double dq = i_hold * dt / (phys::kSecondsPerHour * seg.capacity_ah);
        f.dq.back() = dq;
        soc += dq;
      }
      f.ocv.push_back(ocv_at(ocv, std::clamp(soc, 0.0, 1.0)));
      f.soc.push_back(std::clamp(soc, 0.0, 1.0));
      f.w.push_back(from_rest || soc >= seg.soc_min ? 1.0 : 0.0);
      f.i.push_back(s.current_a[k]);
      f.arr.push_back(arrhenius_c(base, s.temperature_c[k]));
      f.d.push_back(std::isfinite(s.temperature_c[k]) ? 1.0 / (s.temperature_c[k] + phys::kCelsiusToKelvin) - 1.0 / base.t_ref_k : 0.0);
      f.v.push_back(s.voltage_v[k]);
      f.dt.push_back(0.0);
      f.i_hold.push_back(0.0);
      f.dq.push_back(0.0);
      prev = &s;
      prev_k = k;
    }
  }
  f.seg_end.push_back(f.v.size());
  f.segs.push_back({from_rest, seg.v_rest_v, seg.hyst_branch, seg.r0_age, seg.rrc_age});
}

/// Parameters at the reference factor arr_fit: x = log(R0, R1, tau1, R2, tau2),
/// then log(Ea / R_gas) [K] when fit_ea, then log(M), log(gamma) with
/// hysteresis, then the log SOC factors of R0, R1, R2 (every knot but ref_knot).
struct Model {
  const Flat* f = nullptr;
  double arr_fit = 1.0;
  double d_fit = 0.0;      // 1/T_fit - 1/T_ref
  bool fit_ea = false;
  int evals = 0;
  const OcvTable* ocv = nullptr;
  bool hyst = false;
  bool diff = false;
  double ocv_shift = 0.0;  // mean OCV = table + ocv_shift M (FitStructure::ocv_branch)
  std::vector<double> knots;
  std::size_t ref_knot = 0;
  std::size_t first_hyst() const { return fit_ea ? 6 : 5; }
  std::size_t first_diff() const { return first_hyst() + (hyst ? 2 : 0); }
  std::size_t first_factor() const { return first_diff() + (diff ? 2 : 0); }
  std::size_t size() const { return first_factor() + (knots.empty() ? 0 : 3 * (knots.size() - 1)); }
  double factor(const double* x, std::size_t table, std::size_t k) const {
    if (k == ref_knot) return 1.0;
    return std::exp(x[first_factor() + table * (knots.size() - 1) + (k < ref_knot ? k : k - 1)]);
  }
  double sse(const double* x, std::vector<double>* per_seg = nullptr, std::vector<double>* res = nullptr) {
    ++evals;
    const double ea_r = fit_ea ? std::exp(x[5]) : 0.0;
    const double scale = fit_ea ? 1.0 : 1.0 / arr_fit;
    const double r0 = std::exp(x[0]) * scale, r1 = std::exp(x[1]) * scale, r2 = std::exp(x[3]) * scale;
    const double c1 = std::exp(x[2]) / std::exp(x[1]), c2 = std::exp(x[4]) / std::exp(x[3]);
    const double m = hyst ? std::exp(x[first_hyst()]) : 0.0, gamma = hyst ? std::exp(x[first_hyst() + 1]) : 0.0;
    const double tau_d = diff ? std::exp(x[first_diff()]) : 0.0, gain = diff ? std::exp(x[first_diff() + 1]) : 0.0;
    double dm[diffusion::kModes] = {};
    const std::size_t nk = knots.size();
    double fac[3][64];
    for (std::size_t t = 0; t < 3 && nk; ++t)
      for (std::size_t k = 0; k < nk; ++k) fac[t][k] = factor(x, t, k);
    double total = 0.0, seg = 0.0;
    std::size_t start = 0, si = 0;
    double v1 = 0, v2 = 0, hs = 0, soc = 0;
    for (std::size_t k = 0; k < f->v.size(); ++k) {
      const Flat::Seg& sg = f->segs[si];
      if (k == start) {
        v1 = v2 = 0;
        for (double& d : dm) d = 0;
        hs = sg.branch;
        if (sg.from_rest) soc = soc_from_ocv(*ocv, sg.v_rest - m * hs - m * ocv_shift);
      }
      const double soc_k = sg.from_rest ? soc : f->soc[k];
      const double ocv_table = sg.from_rest ? ocv_at(*ocv, soc_k) : f->ocv[k];  // soc_k in [0, 1]
      const double ocv_k = ocv_table + m * ocv_shift;
      double f0 = 1.0, f1 = 1.0, f2 = 1.0;
      if (nk) {
        std::size_t lo = 0;
        double w = 0.0;
        if (soc_k >= knots.back()) lo = nk - 2, w = 1.0;
        else if (soc_k > knots.front()) {
          lo = static_cast<std::size_t>(std::upper_bound(knots.begin(), knots.end(), soc_k) - knots.begin()) - 1;
          w = (soc_k - knots[lo]) / (knots[lo + 1] - knots[lo]);
        }
        f0 = fac[0][lo] + w * (fac[0][lo + 1] - fac[0][lo]);
        f1 = fac[1][lo] + w * (fac[1][lo + 1] - fac[1][lo]);
        f2 = fac[2][lo] + w * (fac[2][lo + 1] - fac[2][lo]);
      }
      const double a = fit_ea ? std::exp(ea_r * (f->d[k] - d_fit)) : f->arr[k], i = f->i[k];
      const double dv = diff ? diffusion::overpotential(*ocv, soc_k, diffusion::surface_offset(dm), ocv_table) : 0.0;  // as TheveninPlant
      const double r = f->v[k] - (ocv_k + m * hs + dv + i * r0 * a * sg.r0_age * f0 + v1 + v2);
      seg += f->w[k] * r * r;
      if (res) (*res)[k] = f->w[k] > 0 ? r : 0.0;
      const double h = f->dt[k];
      if (h > 0) {
        const double R1 = r1 * a * sg.rrc_age * f1, R2 = r2 * a * sg.rrc_age * f2;
        const double e1 = std::exp(-h / (R1 * c1)), e2 = std::exp(-h / (R2 * c2));
        v1 = e1 * v1 + (1 - e1) * R1 * f->i_hold[k];
        v2 = e2 * v2 + (1 - e2) * R2 * f->i_hold[k];
        if (diff) diffusion::step(dm, tau_d * a, gain, f->dq[k] / h, h);
      }
      const double dq = f->dq[k];
      if (hyst && dq != 0.0) {  // as TheveninPlant: h <- e h + (1 - e) sgn(dSOC), e = exp(-gamma |dSOC|)
        const double e = std::exp(-gamma * std::fabs(dq));
        hs = e * hs + (1.0 - e) * (dq > 0 ? 1.0 : -1.0);
      }
      if (sg.from_rest) soc = std::clamp(soc + dq, 0.0, 1.0);
      if (k + 1 == f->seg_end[si]) {
        double n = 0;
        for (std::size_t j = start; j < f->seg_end[si]; ++j) n += f->w[j];
        if (per_seg) per_seg->push_back(std::sqrt(seg / std::max(1.0, n)));
        total += seg;  // every sample weighs the same (equal segment weights: tried, worse on held-out data, docs/nasa.md)
        seg = 0;
        start = f->seg_end[si];
        ++si;
      }
    }
    return total;
  }
};

/// TheveninFit::uncertainty (see there) at the optimum x.
std::vector<TheveninFit::Uncertainty> parameter_uncertainty(Model& model, const std::vector<double>& x,
                                                            const std::vector<double>& lb, const std::vector<double>& ub,
                                                            double* rho_out) {
  const std::size_t n = model.f->v.size(), p = x.size();
  std::vector<double> r0(n, 0.0), rj(n, 0.0);
  const double sse = model.sse(x.data(), nullptr, &r0);
  std::size_t used = 0;
  for (double w : model.f->w) used += w > 0;
  Eigen::MatrixXd jac(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(p));
  constexpr double kH = 1e-6;  // in log parameters: a relative step
  std::vector<bool> at_bound(p, false);
  for (std::size_t j = 0; j < p; ++j) {
    at_bound[j] = x[j] - lb[j] < 1e-4 || ub[j] - x[j] < 1e-4;
    std::vector<double> xh = x;
    const double h = xh[j] + kH <= ub[j] ? kH : -kH;
    xh[j] += h;
    model.sse(xh.data(), nullptr, &rj);
    for (std::size_t k = 0; k < n; ++k) jac(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(j)) = (rj[k] - r0[k]) / h;
  }
  const Eigen::MatrixXd jtj = jac.transpose() * jac;
  // Lag-1 autocorrelation of the residuals within segments.
  double num = 0.0, den = 0.0;
  std::size_t start = 0;
  for (std::size_t e : model.f->seg_end) {
    for (std::size_t k = start; k < e; ++k) {
      den += r0[k] * r0[k];
      if (k > start) num += r0[k] * r0[k - 1];
    }
    start = e;
  }
  const double rho = den > 0 ? std::clamp(num / den, 0.0, 0.99) : 0.0;
  if (rho_out) *rho_out = rho;
  const double s2 = used > p ? sse / static_cast<double>(used - p) : std::numeric_limits<double>::infinity();
  const double inflate = (1.0 + rho) / (1.0 - rho);
  Eigen::FullPivLU<Eigen::MatrixXd> lu(jtj);
  const bool ok = lu.isInvertible();
  Eigen::MatrixXd cov = ok ? Eigen::MatrixXd(lu.inverse()) : Eigen::MatrixXd();
  std::vector<TheveninFit::Uncertainty> out;
  auto name = [&](std::size_t j) -> std::string {
    static const char* base[] = {"R0 [Ohm]", "R1 [Ohm]", "tau1 [s]", "R2 [Ohm]", "tau2 [s]", "Ea [J/mol]"};
    if (j < 6) return base[j];
    if (model.hyst && j == model.first_hyst()) return "hyst_m [V]";
    if (model.hyst && j == model.first_hyst() + 1) return "hyst_gamma";
    if (model.diff && j == model.first_diff()) return "diff_tau [s]";
    if (model.diff && j == model.first_diff() + 1) return "diff_gain";
    const std::size_t q = j - model.first_factor(), per = model.knots.size() - 1;
    std::size_t k = q % per;
    if (k >= model.ref_knot) ++k;
    return std::string(q / per == 0 ? "R0" : q / per == 1 ? "R1" : "R2") + " factor at SOC " + printf_number("%.3g", model.knots[k]);
  };
  for (std::size_t j = 0; j < p; ++j) {
    TheveninFit::Uncertainty u;
    u.name = name(j);
    u.value = std::exp(x[j]) * (j == 5 ? phys::kGasConstant_j_per_mol_k : 1.0);
    u.at_bound = at_bound[j];
    const double var = ok ? cov(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(j)) * s2 * inflate : 0.0;
    u.rel_se = ok && var >= 0 && !u.at_bound ? std::sqrt(var) : std::numeric_limits<double>::infinity();
    out.push_back(u);
  }
  return out;
}

double nlopt_cost(unsigned n, const double* x, double* grad, void* data) {
  (void)n;
  (void)grad;  // derivative-free
  return static_cast<Model*>(data)->sse(x);
}

}  // namespace

TheveninFit fit_thevenin(const std::vector<FitSegment>& segments, const CellParams& base, double r0_guess,
                         const FitStructure& structure) {
  // With structure, in two stages: the 2-RC alone first, then everything from
  // its optimum (the structure at its neutral values: factors 1, M = 1 mV), so
  // that the richer model starts in the 2-RC's basin (from the generic start
  // BOBYQA found a 228 mOhm / 50 000 s slow pair on RW26's days instead).
  const bool staged = structure.hysteresis || structure.diffusion || !structure.soc_points.empty();
  TheveninFit stage1;
  if (staged) {
    stage1 = fit_thevenin(segments, base, r0_guess);
    if (!stage1.fitted) return stage1;
  }
  TheveninFit fit;
  fit.solver = "NLopt LN_BOBYQA";
  Flat f;
  double t_sum = 0;
  std::size_t t_n = 0;
  for (const auto& seg : segments) {
    flatten(seg, base, base.ocv, f);
    for (const auto& s : seg.steps)
      for (double t : s.temperature_c)
        if (std::isfinite(t)) t_sum += t, ++t_n;
  }
  fit.samples = 0;
  for (double w : f.w) fit.samples += w > 0 ? 1 : 0;
  if (fit.samples < 50) {
    fit.note = "too few samples for a dynamic fit (" + std::to_string(fit.samples) + ")";
    return fit;
  }
  fit.temp_c = t_n ? t_sum / static_cast<double>(t_n) : base.t_ref_k - phys::kCelsiusToKelvin;
  Model model;
  model.f = &f;
  model.arr_fit = arrhenius_c(base, fit.temp_c);
  model.d_fit = 1.0 / (fit.temp_c + phys::kCelsiusToKelvin) - 1.0 / base.t_ref_k;
  // Ea is fitted too: the power discharge heats the cell from 38 to 57 degC,
  // so the data holds the temperature dependence (docs/nasa.md: with the
  // built-in 25 kJ/mol the fit RMSE is 22 mV, with Ea fitted 6 mV).
  model.fit_ea = true;
  model.ocv = &base.ocv;
  model.hyst = structure.hysteresis;
  model.diff = structure.diffusion;
  model.ocv_shift = structure.ocv_branch < 0 ? 1.0 : structure.ocv_branch > 0 ? -1.0 : 0.0;
  if (structure.soc_points.size() == 1 || structure.soc_points.size() > 64)
    throw InputError("dynamic fit: SOC tables need 2 to 64 points, not " + std::to_string(structure.soc_points.size()));
  model.knots = structure.soc_points;
  for (std::size_t k = 0; k < model.knots.size(); ++k)
    if (std::fabs(model.knots[k] - 0.5) < std::fabs(model.knots[model.ref_knot] - 0.5)) model.ref_knot = k;
  const double r0g = r0_guess > 0 && r0_guess < 1 ? r0_guess * model.arr_fit : 0.1;
  std::vector<double> x = {std::log(r0g), std::log(0.03), std::log(30.0), std::log(0.03), std::log(1000.0)};
  // Bounds: resistances 0.1 mOhm-1 Ohm; tau1 1-300 s, tau2 300-50 000 s (the
  // two pairs are kept apart so that they cannot swap); Ea 1-100 kJ/mol.
  const std::vector<double> lb = {std::log(1e-4), std::log(1e-4), std::log(1.0), std::log(1e-4), std::log(300.0)};
  const std::vector<double> ub = {std::log(1.0), std::log(1.0), std::log(300.0), std::log(1.0), std::log(5e4)};
  std::vector<double> lbv = lb, ubv = ub;
  if (model.fit_ea) {
    x.push_back(std::log(base.ea_j_per_mol / phys::kGasConstant_j_per_mol_k));
    lbv.push_back(std::log(1e3 / phys::kGasConstant_j_per_mol_k));
    ubv.push_back(std::log(1e5 / phys::kGasConstant_j_per_mol_k));
  }
  if (model.hyst) {
    // M 0.1-100 mV, gamma 0.5-2000 per unit SOC (Plett 2015 vol. 1 sec. 2.7; fits to LFP/NMC cells at 10-100).
    x.push_back(std::log(0.01)), lbv.push_back(std::log(1e-4)), ubv.push_back(std::log(0.1));
    x.push_back(std::log(20.0)), lbv.push_back(std::log(0.5)), ubv.push_back(std::log(2000.0));
  }
  if (model.diff) {
    // tau_d 100 s-10^6 s (graphite and LCO particles: R_p 2-10 um, D 1e-14-1e-13 m^2/s give 40-10^4 s;
    // Doyle & Newman 1996, Ramadass et al. 2004), g 0.01-100.
    x.push_back(std::log(3000.0)), lbv.push_back(std::log(100.0)), ubv.push_back(std::log(1e6));
    x.push_back(std::log(1.0)), lbv.push_back(std::log(0.01)), ubv.push_back(std::log(100.0));
  }
  const std::size_t n_factors = model.knots.empty() ? 0 : 3 * (model.knots.size() - 1);
  for (std::size_t k = 0; k < n_factors; ++k)
    x.push_back(0.0), lbv.push_back(std::log(0.05)), ubv.push_back(std::log(20.0));  // the schema's factor range
  if (staged) {
    x[0] = std::log(stage1.r0_ohm_at_temp), x[1] = std::log(stage1.r1_ohm_at_temp), x[2] = std::log(stage1.tau1_s_at_temp);
    x[3] = std::log(stage1.r2_ohm_at_temp), x[4] = std::log(stage1.tau2_s_at_temp);
    x[5] = std::log(stage1.ea_j_per_mol / phys::kGasConstant_j_per_mol_k);
    if (model.hyst) x[6] = std::log(1e-3);
    if (model.diff) x[model.first_diff() + 1] = std::log(0.05);  // near neutral: a small surface lag
  }
  for (std::size_t k = 0; k < x.size(); ++k) x[k] = std::clamp(x[k], lbv[k] + 1e-6, ubv[k] - 1e-6);
  double best = 0.0;
  try {
    nlopt::opt opt(nlopt::LN_BOBYQA, static_cast<unsigned>(x.size()));
    opt.set_lower_bounds(lbv);
    opt.set_upper_bounds(ubv);
    opt.set_min_objective(nlopt_cost, &model);
    opt.set_xtol_rel(1e-7);
    opt.set_ftol_rel(1e-12);
    opt.set_maxeval(x.size() > 6 ? 600 * static_cast<int>(x.size()) : 4000);
    opt.set_initial_step(staged ? 0.1 : 0.3);
    opt.optimize(x, best);
  } catch (const std::exception& e) {
    // NLopt throws on roundoff-limited convergence with x still the best point.
    if (!std::isfinite(model.sse(x.data()))) {
      fit.note = std::string("NLopt failed: ") + e.what();
      return fit;
    }
  }
  model.sse(x.data(), &fit.segment_rmse_v);
  fit.evaluations = model.evals + stage1.evaluations;
  fit.fitted = true;
  double sse_all = 0.0;
  for (std::size_t k = 0; k < fit.segment_rmse_v.size(); ++k) {
    double n = 0;
    for (std::size_t j = k ? f.seg_end[k - 1] : 0; j < f.seg_end[k]; ++j) n += f.w[j];
    sse_all += fit.segment_rmse_v[k] * fit.segment_rmse_v[k] * n;
  }
  fit.rmse_v = std::sqrt(sse_all / static_cast<double>(fit.samples));
  fit.uncertainty = parameter_uncertainty(model, x, lbv, ubv, &fit.residual_rho);
  fit.r0_ohm_at_temp = std::exp(x[0]);
  fit.r1_ohm_at_temp = std::exp(x[1]);
  fit.tau1_s_at_temp = std::exp(x[2]);
  fit.r2_ohm_at_temp = std::exp(x[3]);
  fit.tau2_s_at_temp = std::exp(x[4]);
  if (model.fit_ea) {
    fit.ea_j_per_mol = std::exp(x[5]) * phys::kGasConstant_j_per_mol_k;
    model.arr_fit = std::exp(std::exp(x[5]) * model.d_fit);
  }
  fit.r0_ohm = fit.r0_ohm_at_temp / model.arr_fit;
  fit.r1_ohm = fit.r1_ohm_at_temp / model.arr_fit;
  fit.r2_ohm = fit.r2_ohm_at_temp / model.arr_fit;
  fit.c1_farad = fit.tau1_s_at_temp / fit.r1_ohm_at_temp;
  fit.c2_farad = fit.tau2_s_at_temp / fit.r2_ohm_at_temp;
  if (model.hyst) {
    fit.hyst_m_volt = std::exp(x[model.first_hyst()]);
    fit.hyst_gamma = std::exp(x[model.first_hyst() + 1]);
  }
  if (model.diff) {
    fit.diff_tau_s = std::exp(x[model.first_diff()]) / model.arr_fit;  // at t_ref, as the resistances
    fit.diff_gain = std::exp(x[model.first_diff() + 1]);
  }
  if (!model.knots.empty()) {
    fit.rsoc_soc = model.knots;
    for (std::size_t k = 0; k < model.knots.size(); ++k) {
      fit.rsoc_r0_factor.push_back(model.factor(x.data(), 0, k));
      fit.rsoc_r1_factor.push_back(model.factor(x.data(), 1, k));
      fit.rsoc_r2_factor.push_back(model.factor(x.data(), 2, k));
    }
  }
  return fit;
}

}  // namespace krbms
