#include "krbms/study/twin_validation.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <memory>

#include "krbms/base/constants.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/limits.hpp"
#include "krbms/sim/plant.hpp"
#include "krbms/sim/text.hpp"

namespace krbms {

namespace {


/// Steps that belong to a reference cycle or a pulsed-load test (what the
/// calibration fits use), by comment.
bool is_characterization(const std::string& comment) {
  const std::string c = nasa::normalized_comment(comment);
  return starts_with(c, "reference") || starts_with(c, "pulsed load") || c == "rest post pulsed load" ||
         starts_with(c, "rest post reference") || starts_with(c, "rest prior reference");
}

}  // namespace

void StepIndex::add(const nasa::Step& s) {
  StepIndexEntry e;
  e.number = s.number;
  e.type = s.type;
  e.comment = s.comment;
  e.samples = s.samples();
  if (!s.empty()) {
    e.t_start_s = s.time_s.front();
    e.t_end_s = s.time_s.back();
    e.duration_s = s.duration_s();
    double q = 0.0;
    for (std::size_t k = 1; k < s.samples(); ++k)
      q += 0.5 * (s.current_a[k] + s.current_a[k - 1]) * (s.relative_time_s[k] - s.relative_time_s[k - 1]);
    e.charge_raw_ah = q / phys::kSecondsPerHour;
  }
  steps.push_back(std::move(e));
}

int StepIndex::sign_factor(char type) const {
  double qd = 0.0, qc = 0.0;
  bool d = false, c = false;
  for (const auto& e : steps) {
    if (e.type == 'D') qd += e.charge_raw_ah, d = true;
    if (e.type == 'C') qc += e.charge_raw_ah, c = true;
  }
  const int fd = d && qd > 0 ? -1 : 1;
  const int fc = c && qc < 0 ? -1 : 1;
  if (type == 'C') return c ? fc : fd;
  return d ? fd : fc;
}

const StepIndexEntry* StepIndex::find(std::size_t number) const {
  if (number >= 1 && number <= steps.size() && steps[number - 1].number == number) return &steps[number - 1];
  for (const auto& e : steps)
    if (e.number == number) return &e;
  return nullptr;
}

namespace {
/// The window of the default rule after position `anchor` of the index:
/// {first, last} positions, or {0, 0} when there is none.
std::pair<std::size_t, std::size_t> window_after(const StepIndex& index, std::size_t anchor, const ValidationOptions& opt) {
  const auto& st = index.steps;
  std::size_t first = 0;
  for (std::size_t k = anchor; k + 1 < st.size(); ++k)
    if (st[k].type == 'R' && st[k].samples > 0 && st[k].duration_s >= opt.min_anchor_rest_s && !is_characterization(st[k + 1].comment)) {
      first = k + 1;
      break;
    }
  if (first == 0) return {0, 0};
  std::size_t last = first;
  const double t0 = st[first].t_start_s;
  for (std::size_t k = first; k < st.size(); ++k) {
    if (is_characterization(st[k].comment)) break;
    if (st[k].samples > 0 && st[k].t_start_s >= t0 + opt.default_span_s) break;
    last = k;
  }
  return {first, last};
}
}  // namespace

std::pair<std::size_t, std::size_t> default_validation_window(const StepIndex& index, const ValidationOptions& opt,
                                                              const std::string& where) {
  const auto& st = index.steps;
  std::size_t anchor = st.size();
  for (std::size_t k = 0; k < st.size(); ++k)
    if (nasa::normalized_comment(st[k].comment) == "rest post pulsed load") {
      anchor = k;
      break;
    }
  if (anchor == st.size())
    for (std::size_t k = 0; k < st.size(); ++k)
      if (st[k].type == 'D' && nasa::normalized_comment(st[k].comment) == "reference discharge") {
        anchor = k;
        break;
      }
  if (anchor == st.size())
    throw InputError(where + ": no default validation window: the file has neither a pulsed-load test nor a reference discharge "
                             "(give --from-step and --to-step)");
  const auto [first, last] = window_after(index, anchor, opt);
  if (first == 0)
    throw InputError(where + ": no default validation window: no rest of at least " + std::to_string(static_cast<int>(opt.min_anchor_rest_s)) +
                     " s followed by random-walk steps after data.step(" + std::to_string(st[anchor].number) + ")");
  return {st[first].number, st[last].number};
}

std::vector<std::pair<std::size_t, std::size_t>> random_walk_training_days(const StepIndex& index, const ValidationOptions& opt) {
  const auto& st = index.steps;
  std::vector<std::pair<std::size_t, std::size_t>> days;
  for (std::size_t k = 0; k < st.size(); ++k) {
    if (nasa::normalized_comment(st[k].comment) != "rest post pulsed load") continue;
    const auto w1 = window_after(index, k, opt);
    if (w1.first == 0) continue;
    const auto w2 = window_after(index, w1.second, opt);
    // The second day only when it follows the first without a characterization step between them.
    if (w2.first == 0 || w2.first <= w1.second) continue;
    bool between = false;
    for (std::size_t j = w1.second + 1; j < w2.first; ++j) between = between || is_characterization(st[j].comment);
    if (!between) days.emplace_back(st[w2.first].number, st[w2.second].number);
  }
  return days;
}

double rest_voltage_v(const nasa::Step& rest) {
  const std::size_t n = std::min<std::size_t>(5, rest.samples());
  if (n == 0) return std::numeric_limits<double>::quiet_NaN();
  double v = 0.0;
  for (std::size_t k = rest.samples() - n; k < rest.samples(); ++k) v += rest.voltage_v[k];
  return v / static_cast<double>(n);
}

double soc_from_ocv(const OcvTable& t, double v) {
  const auto& x = t.soc;
  const auto& y = t.v_volt;
  if (v <= y.front()) return x.front();
  if (v >= y.back()) return x.back();
  const std::size_t k = static_cast<std::size_t>(std::upper_bound(y.begin(), y.end(), v) - y.begin());  // y[k-1] <= v < y[k]
  const double w = (v - y[k - 1]) / (y[k] - y[k - 1]);
  return std::clamp(x[k - 1] + w * (x[k] - x[k - 1]), 0.0, 1.0);
}

struct TwinValidator::PlantHolder {
  TheveninPlant plant;
  PlantState x;
};

TwinValidator::TwinValidator(const CellParams& cell, double soh, const nasa::Step& rest, const ValidationOptions& opt,
                             int branch)
    : cell_(cell), opt_(opt) {
  if (rest.empty()) throw InputError("validation: the rest before the window (data.step(" + std::to_string(rest.number) + ")) has no samples");
  r_.rest_step = rest.number;
  r_.v_rest_v = rest_voltage_v(rest);
  // With hysteresis the rest voltage is OCV + M h on the branch the last step left.
  const double h0 = cell_.hyst_m_volt * (branch > 0 ? 1.0 : branch < 0 ? -1.0 : 0.0);
  r_.soc0 = soc_from_ocv(cell_.ocv, r_.v_rest_v - h0);
  r_.soh = soh;
  PlantConditions cond;
  cond.soh = soh;
  const double t_last = rest.temperature_c.back();
  cond.t_amb_c = std::isfinite(t_last) ? std::clamp(t_last, -40.0, 80.0) : cell_.t_ref_k - phys::kCelsiusToKelvin;
  plant_ = std::make_shared<PlantHolder>(PlantHolder{TheveninPlant(cell_, cond), PlantState{}});
  plant_->x = plant_->plant.initial_state(r_.soc0);
  plant_->x.hyst_volt = h0;
}

void TwinValidator::add(const nasa::Step& s) {
  if (s.empty()) return;
  if (r_.first_step == 0) {
    r_.first_step = s.number;
    r_.start_date = s.date;
  }
  r_.last_step = s.number;
  const TheveninPlant& p = plant_->plant;
  PlantState& x = plant_->x;
  // issue 25: a measured current or voltage no cell can have (1e308 A gave a
  // NaN, printed as a null RMSE) is refused, naming the step and the sample.
  const double i_limit = limits::kMaxCurrentCRate * cell_.q_fresh_ah;
  for (std::size_t k = 0; k < s.samples(); ++k) {
    const auto at = [&] {
      return "validation: data.step(" + std::to_string(s.number) + ") sample " + std::to_string(k + 1) + " of " +
             std::to_string(s.samples()) + ": ";
    };
    if (!(std::fabs(s.current_a[k]) <= i_limit))
      throw InputError(at() + "|current| = " + format_value(std::fabs(s.current_a[k])) + " A is more than " +
                       format_value(limits::kMaxCurrentCRate) + " C of cell " + clip_input(cell_.name) + " (" +
                       format_value(i_limit) + " A; include/krbms/sim/limits.hpp)");
    if (!(std::fabs(s.voltage_v[k]) <= limits::kMaxMeasuredVolt))
      throw InputError(at() + "|voltage| = " + format_value(std::fabs(s.voltage_v[k])) + " V is more than " +
                       format_value(limits::kMaxMeasuredVolt) + " V (twice the highest OCV of any cell)");
    const double t = s.time_s[k], i = s.current_a[k], tc = s.temperature_c[k];
    if (have_prev_) {
      const double dt = t - t_prev_;
      // Within a step the current between two samples is their mean (a
      // CC-CV charge sampled every 60 s tapers between samples); across a
      // step boundary the last sample's current is held (zero-order hold).
      const double i_hold = k > 0 ? 0.5 * (i_prev_ + i) : i_prev_;
      if (dt > 0) {
        p.step(x, i_hold, dt);
        r_.duration_s += dt;
        (i_hold > 0 ? r_.charge_in_ah : r_.charge_out_ah) += std::fabs(i_hold) * dt / phys::kSecondsPerHour;
      }
    }
    if (std::isfinite(tc)) x.temp_k = tc + phys::kCelsiusToKelvin;  // measured temperature drives the Arrhenius factor
    x.soc = std::clamp(x.soc, 0.0, 1.0);
    const double v_sim = p.terminal_voltage(x, i);
    const double e = s.voltage_v[k] - v_sim;
    sse_ += e * e;
    sum_ += e;
    if (std::fabs(i) <= 0.01) sse_rest_ += e * e, ++r_.rest_samples;  // a rest: the logger's zero current
    r_.max_abs_v = std::max(r_.max_abs_v, std::fabs(e));
    ++r_.samples;
    if (seen_++ % stride_ == 0) {
      r_.trace.t_s.push_back(t);
      r_.trace.v_meas_v.push_back(s.voltage_v[k]);
      r_.trace.v_sim_v.push_back(v_sim);
      r_.trace.i_a.push_back(i);
      if (r_.trace.t_s.size() >= std::max<std::size_t>(2, opt_.max_trace_points)) {  // decimate by 2
        auto half = [](std::vector<double>& v) {
          std::size_t j = 0;
          for (std::size_t m = 0; m < v.size(); m += 2) v[j++] = v[m];
          v.resize(j);
        };
        half(r_.trace.t_s), half(r_.trace.v_meas_v), half(r_.trace.v_sim_v), half(r_.trace.i_a);
        stride_ *= 2;
      }
    }
    have_prev_ = true;
    t_prev_ = t;
    i_prev_ = i;
  }
}

ValidationResult TwinValidator::finish() {
  if (r_.samples == 0) throw InputError("validation: the window has no samples");
  r_.rmse_v = std::sqrt(sse_ / static_cast<double>(r_.samples));
  r_.mean_v = sum_ / static_cast<double>(r_.samples);
  r_.load_samples = r_.samples - r_.rest_samples;
  r_.rmse_rest_v = r_.rest_samples ? std::sqrt(sse_rest_ / static_cast<double>(r_.rest_samples)) : 0.0;
  r_.rmse_load_v = r_.load_samples ? std::sqrt(std::max(0.0, sse_ - sse_rest_) / static_cast<double>(r_.load_samples)) : 0.0;
  return std::move(r_);
}

}  // namespace krbms
