// The protocol model and its parser (PyBaMM's Experiment step phrasing).
//
// PyBaMM's grammar (src/pybamm/experiment/step/steps.py string(),
// base_step.py _convert_electric / _convert_time_to_seconds,
// step_termination.py): "<instruction> at <value><unit> [for <duration>]
// [or until <condition>]", instructions Charge / Discharge / Hold / Rest;
// value units C (and C/x), A, V, W with the milli- prefix; durations in
// second(s)/s/sec, minute(s)/m/min, hour(s)/h/hr; conditions a circuit state
// ("4.2 V", "C/50", "50 mA") with an optional '<' or '>'. krbms adds the SOC
// ("80 % SOC"), temperature ("45 degC") and time ("30 minutes") conditions,
// several conditions joined by "or", "Charge with <method>" and
// "Run <file.csv>" (docs/protocols.md).
#include "krbms/sim/protocol.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string_view>
#include <tuple>

#include <sys/stat.h>

#include "krbms/sim/error.hpp"
#include "krbms/sim/input_files.hpp"
#include "krbms/sim/limits.hpp"
#include "krbms/sim/methods.hpp"
#include "krbms/sim/text.hpp"
#include "protocol_internal.hpp"

namespace krbms {

namespace {

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j)
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

/// " (did you mean 'x'? expected ...)" with the nearest candidate within two
/// edits, else " (expected ...)".
std::string hint(const std::string& word, const std::vector<std::string>& candidates, const std::string& expected) {
  std::string best;
  std::size_t best_d = 3;
  for (const auto& c : candidates) {
    const std::size_t d = edit_distance(lower(word), lower(c));
    if (d < best_d) {
      best_d = d;
      best = c;
    }
  }
  return " (" + (best.empty() ? std::string() : "did you mean " + quote_input(best) + "? ") + expected + ")";
}

/// Words split on blanks; a double-quoted run is one word (a file name with spaces).
std::vector<std::string> words_of(const std::string& text, const std::string& where) {
  std::vector<std::string> w;
  std::size_t k = 0;
  while (k < text.size()) {
    if (std::isspace(static_cast<unsigned char>(text[k]))) {
      ++k;
      continue;
    }
    std::string cur;
    if (text[k] == '"') {
      const auto e = text.find('"', k + 1);
      if (e == std::string::npos) throw InputError(where + " \"" + clip_input(text) + "\": unclosed '\"'");
      cur = text.substr(k + 1, e - k - 1);
      k = e + 1;
    } else {
      while (k < text.size() && !std::isspace(static_cast<unsigned char>(text[k]))) cur += text[k++];
    }
    w.push_back(cur);
  }
  return w;
}

/// One quantity: a number and its unit, glued ("4.2V", "1C", "80%") or
/// apart ("4.2 V", "80 % SOC"), or PyBaMM's "C/x".
struct Value {
  double number = 0;
  std::string unit;  ///< as written: "V", "mA", "C", "%SOC", "minutes", ...
  std::string text;  ///< the words it took, joined by spaces
};

class StepParser {
 public:
  StepParser(const std::string& text, const std::string& where) : text_(text), where_(where), w_(words_of(text, where)) {}

  [[noreturn]] void fail(const std::string& what) const { throw InputError(where_ + " \"" + clip_input(text_) + "\": " + what); }

  bool done() const { return pos_ >= w_.size(); }
  const std::string& peek() const { return w_[pos_]; }
  std::string peek_lower() const { return done() ? std::string() : lower(w_[pos_]); }
  std::string take() {
    if (done()) fail("ends too early");
    return w_[pos_++];
  }
  void expect(const std::string& word, const std::string& after) {
    if (done()) fail("expected " + quote_input(word) + " after " + quote_input(after));
    const std::string got = take();
    if (lower(got) != word) fail("unexpected word " + quote_input(got) + " after " + quote_input(after) + " (expected " + quote_input(word) + ")");
  }

  Value value(const std::string& after) {
    if (done()) fail("expected a value after " + quote_input(after));
    Value v;
    std::string tok = take();
    v.text = tok;
    if (tok.size() > 2 && tok[0] == 'C' && tok[1] == '/') {  // PyBaMM's C/x
      const double d = number(tok.substr(2), tok);
      if (!(d > 0)) fail(quote_input(tok) + ": the divisor must be positive");
      v.number = 1.0 / d;
      v.unit = "C";
      return v;
    }
    const char* s = tok.c_str();
    char* end = nullptr;
    errno = 0;
    const double x = std::strtod(s, &end);
    if (end == s) fail(quote_input(tok) + " is not a number" + (after.empty() ? "" : " (after " + quote_input(after) + ")"));
    if (errno == ERANGE || !std::isfinite(x)) fail(quote_input(tok) + " is out of range");
    v.number = x;
    v.unit = std::string(end);
    if (v.unit.empty()) {
      if (done()) fail(quote_input(tok) + " has no unit");
      v.unit = take();
      v.text += " " + v.unit;
    }
    if (v.unit == "%" || v.unit == "%SOC") {  // "80 % SOC", "80% SOC", "80%SOC"
      if (v.unit == "%") {
        if (done() || lower(peek()) != "soc") fail(quote_input(v.text) + " must be followed by 'SOC'");
        v.text += " " + take();
      }
      v.unit = "%SOC";
    }
    return v;
  }

  double number(const std::string& s, const std::string& tok) const {
    const char* c = s.c_str();
    char* end = nullptr;
    const double x = std::strtod(c, &end);
    if (end == c || *end != '\0' || !std::isfinite(x)) fail(quote_input(tok) + " is not a number");
    return x;
  }

  std::string text_;
  std::string where_;
  std::vector<std::string> w_;
  std::size_t pos_ = 0;
};

const std::vector<std::string>& instructions() {
  static const std::vector<std::string> v = {"Charge", "Discharge", "Hold", "Rest", "Run", "Repeat"};
  return v;
}

/// Seconds of a duration unit (PyBaMM's _convert_time_to_seconds list), 0 if not one.
double seconds_per(const std::string& unit) {
  static const std::vector<std::pair<std::vector<std::string>, double>> units = {
      {{"second", "seconds", "s", "sec", "secs"}, 1.0},
      {{"minute", "minutes", "m", "min", "mins"}, 60.0},
      {{"hour", "hours", "h", "hr", "hrs"}, 3600.0}};
  for (const auto& [names, s] : units)
    if (std::find(names.begin(), names.end(), unit) != names.end()) return s;
  return 0.0;
}

const char* const kUnitList = "V, mV, A, mA, C (C-rate, C/x), W, mW, % SOC, degC, K, or seconds / minutes / hours";

const std::vector<std::string>& all_units() {
  static const std::vector<std::string> v = {"V",   "mV",     "A",       "mA",   "C",      "W",     "mW",
                                             "degC", "K",     "seconds", "minutes", "hours", "%SOC"};
  return v;
}

Until condition(StepParser& p, StepKind kind) {
  Until u;
  std::string op;
  if (!p.done() && (p.peek() == "<" || p.peek() == ">" || p.peek() == "<=" || p.peek() == ">=")) op = p.take();
  if (op.empty() && !p.done() && !p.peek().empty() && (p.peek()[0] == '<' || p.peek()[0] == '>')) {
    std::string& tok = p.w_[p.pos_];  // "<4.2V", ">=3 V"
    const std::size_t n = tok.size() > 1 && tok[1] == '=' ? 2 : 1;
    op = tok.substr(0, n);
    tok = tok.substr(n);
  }
  const Value v = p.value("until");
  u.text = (op.empty() ? "" : op + " ") + v.text;
  const bool above = op == ">" || op == ">=";
  const bool charge_like = kind == StepKind::kCharge || kind == StepKind::kController;
  auto level = [&](bool heats) {  // voltage / SOC / temperature
    if (!op.empty()) return above ? Compare::kAtLeast : Compare::kAtMost;
    if (charge_like || (heats && kind == StepKind::kDischarge)) return Compare::kAtLeast;
    if (kind == StepKind::kDischarge) return Compare::kAtMost;
    return Compare::kCrossing;
  };
  if (const double s = seconds_per(v.unit); s > 0) {
    if (!op.empty()) p.fail("a time condition takes no " + quote_input(op) + ": " + quote_input(u.text));
    if (!(v.number > 0)) p.fail("the duration " + quote_input(v.text) + " must be positive");
    u.what = Quantity::kTime;
    u.value = v.number * s;
    return u;
  }
  if (v.unit == "V" || v.unit == "mV") {
    u.what = Quantity::kVoltage;
    u.value = v.unit == "mV" ? v.number / 1000.0 : v.number;
    if (!(u.value > 0)) p.fail("the voltage " + quote_input(v.text) + " must be positive");
    u.cmp = level(false);
  } else if (v.unit == "A" || v.unit == "mA" || v.unit == "C") {
    u.what = v.unit == "C" ? Quantity::kCRate : Quantity::kCurrent;
    u.value = v.unit == "mA" ? v.number / 1000.0 : v.number;
    if (!(u.value >= 0)) p.fail("the current " + quote_input(v.text) + " must not be negative (a cut-off is on |I|)");
    u.cmp = above ? Compare::kMagnitudeAbove : Compare::kMagnitudeBelow;
  } else if (v.unit == "%SOC") {
    u.what = Quantity::kSoc;
    u.value = v.number / 100.0;
    if (!(u.value >= 0 && u.value <= 1)) p.fail("the SOC " + quote_input(v.text) + " is not in [0, 100] %");
    u.cmp = level(false);
  } else if (v.unit == "degC" || v.unit == "°C" || v.unit == "oC" || v.unit == "K") {
    u.what = Quantity::kTemperature;
    u.value = v.unit == "K" ? v.number - phys::kCelsiusToKelvin : v.number;
    if (!(u.value > -phys::kCelsiusToKelvin)) p.fail("the temperature " + quote_input(v.text) + " is below absolute zero");
    u.cmp = level(true);
  } else if (v.unit == "W" || v.unit == "mW" || v.unit == "Ohm") {
    p.fail(quote_input(v.text) + " cannot end a step (conditions: voltage, current, C-rate, SOC, temperature, time)");
  } else {
    p.fail("unknown unit " + quote_input(v.unit) + " in " + quote_input(v.text) + hint(v.unit, all_units(), std::string("expected ") + kUnitList));
  }
  return u;
}

void clauses(StepParser& p, ProtocolStep& s) {
  bool until_seen = false;
  while (!p.done()) {
    const std::string word = p.take();
    const std::string w = lower(word);
    if (w == "for") {
      Value v = p.value("for");
      const double sec = seconds_per(v.unit);
      if (sec <= 0)
        p.fail("unknown time unit " + quote_input(v.unit) + " in " + quote_input("for " + v.text) +
               hint(v.unit, {"seconds", "minutes", "hours"}, "expected seconds, minutes or hours"));
      if (!(v.number > 0)) p.fail("the duration " + quote_input(v.text) + " must be positive");
      s.until.push_back({Quantity::kTime, Compare::kAtLeast, v.number * sec, "for " + v.text});
    } else if (w == "until" || (w == "or" && !p.done() && lower(p.peek()) == "until")) {
      if (w == "or") p.take();
      if (until_seen) p.fail("a second 'until' (join conditions with 'or')");
      until_seen = true;
      s.until.push_back(condition(p, s.kind));
      while (!p.done() && lower(p.peek()) == "or") {
        p.take();
        if (!p.done() && lower(p.peek()) == "until") p.fail("'or until' after 'until' (write 'until A or B')");
        s.until.push_back(condition(p, s.kind));
      }
    } else if (!word.empty() && word[0] == '(') {
      std::string rest = word;
      while (!p.done()) rest += " " + p.take();
      p.fail(quote_input(rest) + ": a recording period is not supported (the trace records every control interval)");
    } else {
      p.fail("unexpected word " + quote_input(word) + hint(word, {"for", "until", "or"}, "expected 'for', 'until' or 'or'"));
    }
  }
}

}  // namespace

SignConvention parse_sign_convention(const std::string& text, const std::string& where) {
  const std::string t = lower(text);
  if (t == "krbms") return SignConvention::kKrbms;
  if (t == "pybamm") return SignConvention::kPybamm;
  throw InputError(where + ": unknown sign convention " + quote_input(text) +
                   " (krbms: charge current positive; pybamm: discharge current positive)");
}

const char* to_string(SignConvention s) { return s == SignConvention::kPybamm ? "pybamm" : "krbms"; }

const char* to_string(StepKind k) {
  switch (k) {
    case StepKind::kCharge: return "charge";
    case StepKind::kDischarge: return "discharge";
    case StepKind::kHold: return "hold";
    case StepKind::kRest: return "rest";
    case StepKind::kDrive: return "drive";
    case StepKind::kController: return "controller";
  }
  return "?";
}

std::vector<std::size_t> Protocol::controller_steps() const {
  std::vector<std::size_t> out;
  for (std::size_t k = 0; k < steps.size(); ++k)
    if (steps[k].kind == StepKind::kController) out.push_back(k);
  return out;
}

std::string Protocol::text() const {
  std::string out;
  for (std::size_t k = 0; k < steps.size(); ++k) {
    const ProtocolStep& s = steps[k];
    if (s.repeat != 0 && s.cycle > 1) continue;  // a repeat's copies: written once
    if (!out.empty()) out += "; ";
    const bool opens = s.repeat != 0 && (k == 0 || steps[k - 1].repeat != s.repeat);
    if (opens && s.repeat <= repeats.size()) out += repeats[s.repeat - 1].header + ": ";
    out += s.text;
    const bool closes = s.repeat != 0 && (k + 1 == steps.size() || steps[k + 1].repeat != s.repeat || steps[k + 1].cycle != 1);
    if (closes) out += "; End repeat";
  }
  return out;
}

namespace {

/// The drive cycles one parse_protocol call has loaded, by file (device,
/// inode) and sign: a cycle named by many steps is read and held once, and
/// the rows of all of them together are bounded (limits::kMaxDriveCycleRows).
struct DriveCycleCache {
  std::map<std::tuple<dev_t, ino_t, int>, std::shared_ptr<const DriveCycle>> loaded;
  std::uint64_t rows = 0;
  /// When set, the only cycles there are, by name (detail::parse_protocol_with_cycles).
  const std::map<std::string, std::shared_ptr<const DriveCycle>>* fixed = nullptr;

  std::shared_ptr<const DriveCycle> get(const std::string& path, SignConvention sign) {
    if (fixed) {
      const auto it = fixed->find(path);
      if (it == fixed->end()) throw InputError("drive cycle " + path + ": no such file");
      return it->second;
    }
    struct stat st {};
    const bool known = ::stat(path.c_str(), &st) == 0;
    const auto key = std::make_tuple(st.st_dev, st.st_ino, static_cast<int>(sign));
    if (known)
      if (const auto it = loaded.find(key); it != loaded.end()) return it->second;
    auto d = std::make_shared<const DriveCycle>(load_drive_cycle(path, sign));
    rows += d->time_s.size();
    if (rows > limits::kMaxDriveCycleRows)
      throw InputError("drive cycle " + path + ": the protocol's drive cycles hold " + std::to_string(rows) +
                       " rows together, more than the limit of " + std::to_string(limits::kMaxDriveCycleRows) +
                       " (16 bytes of memory a row; include/krbms/sim/limits.hpp)");
    if (known) loaded.emplace(key, d);
    return d;
  }
};

ProtocolStep parse_step_cached(const std::string& raw, const std::string& where, const ProtocolParseOptions& opt,
                               DriveCycleCache& cycles);

}  // namespace

ProtocolStep parse_step(const std::string& raw, const std::string& where, const ProtocolParseOptions& opt) {
  DriveCycleCache cycles;
  return parse_step_cached(raw, where, opt, cycles);
}

namespace {
ProtocolStep parse_step_cached(const std::string& raw, const std::string& where, const ProtocolParseOptions& opt,
                               DriveCycleCache& cycles) {
  const std::string text = trim(raw);
  require_printable(where, "step", text);
  StepParser p(text, where);
  ProtocolStep s;
  s.text = text;
  s.where = where;
  if (p.done()) p.fail("empty step");
  const std::string first = p.take();
  const std::string w = lower(first);
  if (w == "rest") {
    s.kind = StepKind::kRest;
  } else if (w == "charge" || w == "discharge") {
    s.kind = w == "charge" ? StepKind::kCharge : StepKind::kDischarge;
    if (w == "charge" && p.peek_lower() == "with") {
      p.take();
      s.kind = StepKind::kController;
      if (p.done()) p.fail("expected a method name after 'with'");
      s.method = p.take();
      bool known = false;
      std::vector<std::string> names;
      for (const auto& m : methods()) {
        names.push_back(m.name);
        known = known || m.name == s.method;
      }
      if (!known) {
        try {
          s.method = method_info(s.method).name;  // an alias the registry knows
        } catch (const UsageError&) {
          std::string list;
          for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
          p.fail("unknown method " + quote_input(s.method) + hint(s.method, names, "known: " + list));
        }
      }
    } else {
      p.expect("at", first);
      const Value v = p.value("at");
      const double milli = v.unit.size() == 2 && v.unit[0] == 'm' ? 1e-3 : 1.0;
      s.value = v.number * milli;
      if (v.unit == "C") s.set = SetPoint::kCRate;
      else if (v.unit == "A" || v.unit == "mA") s.set = SetPoint::kCurrent;
      else if (v.unit == "W" || v.unit == "mW") s.set = SetPoint::kPower;
      else if (v.unit == "V" || v.unit == "mV")
        p.fail(quote_input(first + " at " + v.text) + ": a voltage is held with " + quote_input("Hold at " + v.text));
      else if (v.unit == "Ohm")
        p.fail(quote_input(v.text) + ": resistance steps are not supported");
      else
        p.fail("unknown unit " + quote_input(v.unit) + " in " + quote_input(v.text) +
               hint(v.unit, {"C", "A", "mA", "W", "mW"}, "expected C, C/x, A, mA, W or mW"));
      if (!(s.value > 0))
        p.fail(quote_input(v.text) + " must be positive (the direction is the instruction's: Charge or Discharge)");
    }
  } else if (w == "hold") {
    s.kind = StepKind::kHold;
    p.expect("at", first);
    const Value v = p.value("at");
    if (v.unit == "V") s.value = v.number;
    else if (v.unit == "mV") s.value = v.number / 1000.0;
    else p.fail(quote_input("Hold at " + v.text) + ": unknown unit " + quote_input(v.unit) + hint(v.unit, {"V", "mV"}, "a hold is at a voltage, V or mV"));
    if (!(s.value > 0)) p.fail("the voltage " + quote_input(v.text) + " must be positive");
  } else if (w == "run") {
    s.kind = StepKind::kDrive;
    if (p.done()) p.fail("expected a drive-cycle CSV file after 'Run'");
    std::string path = p.take();
    if (!p.done() && p.peek() == "(A)") p.take();  // PyBaMM's "Run US06 (A)": a current cycle
    else if (!p.done() && (p.peek() == "(V)" || p.peek() == "(W)"))
      p.fail(quote_input(p.peek()) + ": only current drive cycles (A) are supported");
    if (!opt.base_dir.empty() && !path.empty() && path[0] != '/') path = opt.base_dir + "/" + path;
    try {
      s.drive = cycles.get(path, opt.drive_sign);
    } catch (const InputError& e) {
      p.fail(e.what());
    }
  } else if (w == "repeat" || w == "end") {
    p.fail(quote_input(first) + " opens or closes a block of a protocol ('Repeat 10 times: Charge at 1C until 4.2 V; "
           "Rest for 1 hour; End repeat'), not one step: give it in the protocol's text");
  } else {
    p.fail("unknown instruction " + quote_input(first) + hint(first, instructions(), "expected Charge, Discharge, Hold, Rest, Run or Repeat"));
  }
  clauses(p, s);
  if (s.until.empty() && s.kind != StepKind::kDrive && s.kind != StepKind::kController)
    p.fail("a step needs 'for' or 'until', e.g. 'Rest for 10 minutes' or 'Charge at 1C until 4.2 V'");
  return s;
}
}  // namespace

namespace {
Protocol parse_protocol_cached(const std::string& text, const std::string& source, const ProtocolParseOptions& opt,
                               DriveCycleCache& cycles);
}  // namespace

Protocol parse_protocol(const std::string& text, const std::string& source, const ProtocolParseOptions& opt) {
  DriveCycleCache cycles;
  return parse_protocol_cached(text, source, opt, cycles);
}

Protocol detail::parse_protocol_with_cycles(const std::string& text, const std::string& source,
                                            const ProtocolParseOptions& opt,
                                            const std::map<std::string, std::shared_ptr<const DriveCycle>>& cycles) {
  DriveCycleCache cache;
  cache.fixed = &cycles;
  return parse_protocol_cached(text, source, opt, cache);
}

namespace {

constexpr std::size_t kMaxProtocolSteps = 100000;  // steps, a repeat's copies included
constexpr std::uint32_t kMaxRepeat = 100000;

/// "Repeat <N> times [with ageing <x> % SOH per cycle|Ah]" (before the ':').
RepeatBlock parse_repeat_header(const std::string& header, const std::string& where) {
  StepParser p(header, where);
  RepeatBlock b;
  b.header = header;
  b.where = where;
  const std::string first = p.take();  // "Repeat"
  if (p.done()) p.fail("expected the number of times after " + quote_input(first) + ", e.g. 'Repeat 10 times:'");
  const std::string n = p.take();
  char* end = nullptr;
  errno = 0;
  const unsigned long long times = std::strtoull(n.c_str(), &end, 10);
  if (n.empty() || *end != '\0' || n[0] == '-' || n[0] == '+' || errno == ERANGE || times < 1 || times > kMaxRepeat)
    p.fail(quote_input(n) + ": the number of times must be a whole number from 1 to " + std::to_string(kMaxRepeat));
  b.times = static_cast<std::uint32_t>(times);
  if (p.done() || (p.peek_lower() != "times" && p.peek_lower() != "time"))
    p.fail("expected 'times' after " + quote_input(n) + " (e.g. 'Repeat 10 times:')");
  p.take();
  if (p.done()) return b;
  p.expect("with", "times");
  const std::string ageing = p.take();
  if (lower(ageing) != "ageing" && lower(ageing) != "aging")
    p.fail("unexpected word " + quote_input(ageing) + " after 'with' (expected 'ageing <x> % SOH per cycle' or 'per Ah')");
  if (p.done()) p.fail("expected the ageing rate after " + quote_input(ageing) + ", e.g. '0.5 % SOH per cycle'");
  const std::string x = p.take();
  std::string tok = x;
  if (tok.size() > 1 && tok.back() == '%') tok.pop_back();
  else if (p.done() || p.take() != "%") p.fail(quote_input(x) + ": the ageing rate is in % SOH, e.g. '0.5 % SOH per cycle'");
  const double pct = p.number(tok, x);
  if (!(pct >= 0.0 && pct < 100.0)) p.fail(quote_input(x + " %") + ": the ageing rate must be from 0 to below 100 % SOH");
  p.expect("soh", "%");
  p.expect("per", "SOH");
  if (p.done()) p.fail("expected 'cycle' or 'Ah' after 'per'");
  const std::string per = p.take();
  if (lower(per) == "cycle") b.soh_loss_per_cycle = pct / 100.0;
  else if (per == "Ah") b.soh_loss_per_ah = pct / 100.0;
  else p.fail("unexpected word " + quote_input(per) + " after 'per'" + hint(per, {"cycle", "Ah"}, "expected 'cycle' or 'Ah'"));
  if (!p.done()) p.fail("unexpected word " + quote_input(p.peek()) + " after " + quote_input("per " + per) + " (the header ends with ':')");
  return b;
}

bool is_end_repeat(const std::string& part) {
  const std::string t = lower(part);
  return t == "end" || t == "end repeat";
}

/// Closes the open repeat: its steps (cycle 1) copied for cycles 2..N.
void close_repeat(Protocol& pr, RepeatBlock block, std::size_t first, const std::string& source) {
  const std::size_t n = pr.steps.size() - first;
  if (n == 0) throw InputError(block.where + " \"" + clip_input(block.header) + "\": the repeat has no step");
  if (first + n * block.times > kMaxProtocolSteps)
    throw InputError(block.where + " \"" + clip_input(block.header) + "\": " + std::to_string(n) + " step(s) " +
                     std::to_string(block.times) + " times makes more than " + std::to_string(kMaxProtocolSteps) +
                     " steps in " + source);
  pr.repeats.push_back(std::move(block));
  const auto id = static_cast<std::uint32_t>(pr.repeats.size());
  for (std::size_t k = first; k < first + n; ++k) {
    pr.steps[k].repeat = id;
    pr.steps[k].cycle = 1;
  }
  pr.steps.reserve(first + n * pr.repeats.back().times);
  for (std::uint32_t c = 2; c <= pr.repeats.back().times; ++c)
    for (std::size_t k = first; k < first + n; ++k) {
      ProtocolStep copy = pr.steps[k];
      copy.cycle = c;
      pr.steps.push_back(std::move(copy));
    }
}

Protocol parse_protocol_cached(const std::string& text, const std::string& source, const ProtocolParseOptions& opt,
                               DriveCycleCache& cycles) {
  Protocol pr;
  std::istringstream in(text);
  std::string line;
  int line_no = 0, step_no = 0;
  std::optional<RepeatBlock> open;  // the repeat being read
  std::size_t open_first = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (const auto h = line.find('#'); h != std::string::npos) line.erase(h);
    std::size_t start = 0;
    while (start <= line.size()) {
      const auto semi = line.find(';', start);
      std::string part = trim(line.substr(start, semi == std::string::npos ? std::string::npos : semi - start));
      if (!part.empty()) {
        ++step_no;
        const std::string where =
            opt.name_by_line ? source + ":" + std::to_string(line_no) : source + " step " + std::to_string(step_no);
        const std::string head = lower(part.substr(0, part.find_first_of(" \t:")));
        if (head == "repeat") {
          require_printable(where, "step", part);
          const auto colon = part.find(':');
          if (open)
            throw InputError(where + " \"" + clip_input(part) + "\": a Repeat inside a Repeat is not supported (the one of " +
                             open->where + " is open: close it with 'End repeat')");
          if (colon == std::string::npos)
            throw InputError(where + " \"" + clip_input(part) + "\": expected ':' after the header, e.g. 'Repeat 10 "
                             "times: Charge at 1C until 4.2 V; Rest for 1 hour; End repeat'");
          open = parse_repeat_header(trim(part.substr(0, colon)), where);
          open_first = pr.steps.size();
          part = trim(part.substr(colon + 1));
        } else if (is_end_repeat(part)) {
          if (!open) throw InputError(where + " \"" + clip_input(part) + "\": 'End repeat' without a 'Repeat' before it");
          close_repeat(pr, std::move(*open), open_first, source);
          open.reset();
          part.clear();
        }
        if (!part.empty()) {
          if (pr.steps.size() >= kMaxProtocolSteps)
            throw InputError(source + ": more than " + std::to_string(kMaxProtocolSteps) + " steps");
          pr.steps.push_back(parse_step_cached(part, where, opt, cycles));
        }
      }
      if (semi == std::string::npos) break;
      start = semi + 1;
    }
  }
  if (open) close_repeat(pr, std::move(*open), open_first, source);  // a repeat open at the end closes there
  if (pr.steps.empty()) throw InputError(source + ": no step (steps are separated by ';' or new lines)");
  return pr;
}
}  // namespace

namespace {
/// Protocol files and drive cycles are inputs of the command (sim/input_files.hpp):
/// no output of the same run may replace them (issue 25 item 2).
std::string read_file(const std::string& path, std::uint64_t max_bytes, const std::string& what) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))  // not a FIFO or a device (issue 19)
    throw InputError(what + " " + path + ": " + (std::filesystem::exists(path, ec) ? "not a regular file" : "no such file"));
  try {
    return read_regular_file(path, max_bytes, what);
  } catch (const InputError& e) {
    throw InputError(what + " " + e.what());
  }
}
}  // namespace

Protocol load_protocol_file(const std::string& path, SignConvention drive_sign) {
  const std::string text = read_file(path, 16ull << 20, "protocol file");
  ProtocolParseOptions opt;
  opt.drive_sign = drive_sign;
  opt.name_by_line = true;
  const auto slash = path.find_last_of('/');
  if (slash != std::string::npos) opt.base_dir = path.substr(0, slash == 0 ? 1 : slash);
  return parse_protocol(text, path, opt);
}

namespace {

/// A drive-cycle CSV, line by line as its bytes arrive (issue 25 item 7: a
/// file of any size is read in 64 KiB pieces, never held whole). count():
/// the lines that are not blank, so the columns are reserved exactly once.
class DriveCycleParser {
 public:
  DriveCycleParser(const std::string& name, SignConvention sign, DriveCycle* d) : name_(name), sign_(sign), d_(d) {}

  void feed(std::string_view chunk) {
    while (!chunk.empty()) {
      const auto nl = chunk.find('\n');
      if (nl == std::string_view::npos) {
        if (partial_.size() + chunk.size() > kMaxLine) too_long();
        partial_.append(chunk);
        return;
      }
      if (partial_.empty()) {
        line(chunk.substr(0, nl));
      } else {
        if (partial_.size() + nl > kMaxLine) too_long();
        partial_.append(chunk.substr(0, nl));
        line(partial_);
        partial_.clear();
      }
      chunk.remove_prefix(nl + 1);
    }
  }
  void finish() {
    if (!partial_.empty()) line(partial_);  // a last line without '\n'
    partial_.clear();
  }
  std::uint64_t count() const { return count_; }

 private:
  /// No line of a drive cycle is longer (two numbers): a longer one is refused, not buffered.
  static constexpr std::size_t kMaxLine = 4096;

  [[noreturn]] void fail(const std::string& what) const {
    throw InputError("drive cycle " + name_ + ":" + std::to_string(line_no_) + ": " + what);
  }
  [[noreturn]] void too_long() {  // the line being read: line_no_ + 1
    ++line_no_;
    fail("a line of more than " + std::to_string(kMaxLine) + " bytes (expected two columns time_s,current_a)");
  }
  static std::string_view trim_view(std::string_view v) {
    const auto b = v.find_first_not_of(" \t\r\n");
    if (b == std::string_view::npos) return {};
    return v.substr(b, v.find_last_not_of(" \t\r\n") - b + 1);
  }
  /// strtod on the whole field (a NUL inside it is not the field's end).
  static bool number(std::string_view v, double& out) {
    if (v.empty()) return false;
    const std::string field(v);  // short: no allocation
    char* end = nullptr;
    out = std::strtod(field.c_str(), &end);
    return end == field.c_str() + field.size();
  }

  void line(std::string_view l) {
    if (l.size() > kMaxLine) too_long();
    ++line_no_;
    if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
    if (trim_view(l).empty()) return;
    if (!d_) {  // counting
      ++count_;
      return;
    }
    const auto comma = l.find(',');
    if (comma == std::string_view::npos) fail("expected two columns time_s,current_a, got " + quote_input(std::string(l)));
    double t = 0, i = 0;
    const bool numeric = number(trim_view(l.substr(0, comma)), t) && number(trim_view(l.substr(comma + 1)), i);
    if (!numeric) {
      if (d_->time_s.empty() && line_no_ == 1) return;  // a header line
      fail(quote_input(std::string(l)) + " is not two numbers time_s,current_a");
    }
    const std::string text(l);
    if (!std::isfinite(t) || !std::isfinite(i)) fail(quote_input(text) + ": not finite");
    if (d_->time_s.empty() && t != 0.0) fail("the first time is " + format_value(t) + " s; a drive cycle starts at 0 (as PyBaMM's)");
    if (!d_->time_s.empty() && !(t > d_->time_s.back())) fail("time " + format_value(t) + " s is not after the previous one");
    if (d_->time_s.size() >= limits::kMaxDriveCycleRows)
      fail("more than " + std::to_string(limits::kMaxDriveCycleRows) + " rows");
    d_->time_s.push_back(t);
    d_->current_a.push_back(sign_ == SignConvention::kPybamm ? -i : i);
  }

  std::string name_;
  SignConvention sign_;
  DriveCycle* d_;  ///< null: count the rows only
  std::string partial_;
  std::uint64_t line_no_ = 0, count_ = 0;
};

DriveCycle checked_cycle(DriveCycle d, const std::string& name) {
  if (d.time_s.size() < 2) throw InputError("drive cycle " + name + ": needs at least two rows time_s,current_a");
  return d;
}

}  // namespace

DriveCycle parse_drive_cycle(std::string_view text, const std::string& name, SignConvention sign) {
  DriveCycleParser counter(name, sign, nullptr);
  counter.feed(text);
  counter.finish();
  DriveCycle d;
  d.path = name;
  d.time_s.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(counter.count(), limits::kMaxDriveCycleRows + 1)));
  d.current_a.reserve(d.time_s.capacity());
  DriveCycleParser parser(name, sign, &d);
  parser.feed(text);
  parser.finish();
  return checked_cycle(std::move(d), name);
}

DriveCycle load_drive_cycle(const std::string& path, SignConvention sign) {
  // Read twice in 64 KiB pieces: the rows counted, then parsed into columns
  // reserved exactly (16 bytes a row, nothing else held).
  auto read = [&](DriveCycleParser& p) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec))  // not a FIFO or a device (issue 19)
      throw InputError("drive cycle " + path + ": " + (std::filesystem::exists(path, ec) ? "not a regular file" : "no such file"));
    bool parsing = false;
    try {
      read_regular_file_chunks(path, limits::kMaxDriveCycleBytes, "drive cycle", [&](std::string_view c) {
        parsing = true;
        p.feed(c);
        parsing = false;
      });
    } catch (const InputError& e) {
      if (parsing) throw;  // the parser's own message, with the line
      throw InputError("drive cycle " + std::string(e.what()));
    }
    p.finish();
  };
  DriveCycleParser counter(path, sign, nullptr);
  read(counter);
  DriveCycle d;
  d.path = path;
  d.time_s.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(counter.count(), limits::kMaxDriveCycleRows + 1)));
  d.current_a.reserve(d.time_s.capacity());
  DriveCycleParser parser(path, sign, &d);
  read(parser);
  return checked_cycle(std::move(d), path);
}

double step_current_a(const ProtocolStep& s, const CellParams& cell, const Scenario& sc) {
  const double sign = s.kind == StepKind::kDischarge ? -1.0 : 1.0;
  if (s.set == SetPoint::kCRate) return sign * s.value * one_c_a(cell, sc);
  if (s.set == SetPoint::kCurrent) return sign * s.value;
  throw UsageError("step_current_a: step \"" + clip_input(s.text) + "\" is not at a C-rate or a current");
}

}  // namespace krbms
