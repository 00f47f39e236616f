// The CSV backend of nasa::StepReader and the CSV writer of `krbms extract`
// (include/krbms/io/nasa_csv.hpp, docs/nasa.md "CSV input"). Quoting follows
// RFC 4180 ("Common Format and MIME Type for CSV Files", section 2).
#include "krbms/io/nasa_csv.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>

#include "krbms/io/atomic_file.hpp"
#include "krbms/sim/error.hpp"
#include "nasa_mat_internal.hpp"

namespace krbms::nasa {

namespace csv_impl {  // named, not anonymous: unity builds merge anonymous namespaces

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string trim(const std::string& s) {
  std::size_t a = 0, b = s.size();
  while (a < b && (s[a] == ' ' || s[a] == '\t')) ++a;
  while (b > a && (s[b - 1] == ' ' || s[b - 1] == '\t' || s[b - 1] == '\r')) --b;
  return s.substr(a, b - a);
}

/// The columns a CSV may have, in the order of the writer's header.
enum Col : int { cTime, cRelTime, cVoltage, cCurrent, cTemperature, cStep, cType, cComment, cDate, cCount };
constexpr const char* kKeys[cCount] = {"time", "relative_time", "voltage", "current", "temperature",
                                       "step", "type",          "comment", "date"};
constexpr const char* kWrittenNames[cCount] = {"time_s", "relative_time_s", "voltage_v", "current_a", "temperature_c",
                                               "step",   "type",            "comment",   "date"};

/// A header name as compared with the aliases: lower case, a trailing unit in
/// brackets or parentheses dropped ("Voltage [V]" -> "voltage"), spaces and
/// '-' as '_'.
std::string header_key(const std::string& name) {
  std::string s = lower(trim(name));
  const std::size_t br = s.find_first_of("[(");
  if (br != std::string::npos && br > 0) s = trim(s.substr(0, br));
  for (char& c : s)
    if (c == ' ' || c == '-') c = '_';
  return s;
}

bool is_alias(int col, const std::string& k) {
  static const std::vector<std::vector<std::string>> aliases = {
      {"time", "time_s", "t", "test_time", "test_time_s"},
      {"relative_time", "relative_time_s", "relativetime", "step_time", "step_time_s"},
      {"voltage", "voltage_v", "v"},
      {"current", "current_a", "i"},
      {"temperature", "temperature_c", "temperature_degc", "temp", "temp_c", "t_c"},
      {"step", "step_number", "step_index", "step_no"},
      {"type", "step_type"},
      {"comment", "step_comment"},
      {"date", "step_date"}};
  const auto& a = aliases[static_cast<std::size_t>(col)];
  return std::find(a.begin(), a.end(), k) != a.end();
}

int key_index(const std::string& key) {
  for (int c = 0; c < cCount; ++c)
    if (key == kKeys[c]) return c;
  return -1;
}

std::string in_quotes(const std::string& s) { return "'" + s + "'"; }

/// A record of fields, and where it started.
struct Record {
  std::vector<std::string> fields;
  std::size_t line = 0;  ///< 1-based physical line of its first character
};

/// The CSV backend: metadata and header at construction, then one step per read_step.
class CsvBackend final : public detail::Backend {
 public:
  CsvBackend(StepReader::Impl& im, std::string head, detail::ByteReader read)
      : im_(im), read_(std::move(read)), buf_(std::move(head)) {
    im_.info.version = MatVersion::kCsv;
    im_.info.compressed = false;
    read_header();
  }

  bool read_step(Step& out, std::string& type_raw) override {
    for (int f = detail::kRelativeTime; f <= detail::kTemperature; ++f) detail::channel(out, f).clear();
    out.comment.clear();
    out.date.clear();
    out.temperature_missing = false;
    if (!have_pending_ && !next_row()) return false;
    have_pending_ = false;
    out.number = ++steps_;
    step_key_ = row_.key;
    step_line_ = row_.line;
    char type = row_.type;
    out.comment = row_.comment;
    out.date = row_.date;
    bool marker = row_.marker;
    std::size_t first_empty_temp = 0;  // line of the step's first empty temperature field
    bool any_temp = false;
    for (;;) {
      if (row_.marker != marker || (marker && out.samples() > 0))
        fail_at(row_.line, "step", "an empty step (a row with empty time, voltage and current) must be the only row of its step");
      if (!marker) {
        if (!out.time_s.empty() && row_.t < out.time_s.back())
          fail_at(row_.line, col_name(cTime),
                  "time " + num(row_.t) + " s is before the previous sample's " + num(out.time_s.back()) +
                      " s: time decreases within step " + std::to_string(out.number) + " (it began on line " +
                      std::to_string(step_line_) + ")");
        if (col_[cRelTime] >= 0 && !out.relative_time_s.empty() && row_.rt < out.relative_time_s.back())
          fail_at(row_.line, col_name(cRelTime),
                  "relative time " + num(row_.rt) + " s is before the previous sample's " + num(out.relative_time_s.back()) +
                      " s (step " + std::to_string(out.number) + ")");
        if (out.samples() >= im_.limits.max_samples_per_step)
          fail_at(row_.line, "", "step " + std::to_string(out.number) + " has more than " +
                                     std::to_string(im_.limits.max_samples_per_step) + " samples (ReaderLimits)");
        out.time_s.push_back(row_.t);
        out.relative_time_s.push_back(col_[cRelTime] >= 0 ? row_.rt : row_.t - out.time_s.front());
        out.voltage_v.push_back(row_.v);
        out.current_a.push_back(row_.i);
        out.temperature_c.push_back(row_.temp);
        if (!std::isnan(row_.temp)) any_temp = true;
        else if (first_empty_temp == 0) first_empty_temp = row_.line;
      }
      if (out.date.empty()) out.date = row_.date;
      if (!next_row()) break;
      if (new_step(type, out.comment)) {
        have_pending_ = true;
        break;
      }
      if (col_[cStep] >= 0 && !row_.comment.empty() && row_.comment != out.comment)
        fail_at(row_.line, col_name(cComment),
                "comment " + in_quotes(row_.comment) + " differs from " + in_quotes(out.comment) + " of its step (step " +
                    step_key_ + ", from line " + std::to_string(step_line_) + ")");
      if (col_[cStep] >= 0 && col_[cType] >= 0 && row_.type != type)
        fail_at(row_.line, col_name(cType),
                std::string("type '") + row_.type + "' differs from '" + type + "' of its step (step " + step_key_ +
                    ", from line " + std::to_string(step_line_) + ")");
    }
    if (first_empty_temp && any_temp)
      fail_at(first_empty_temp, col_name(cTemperature),
              "empty temperature in step " + std::to_string(out.number) +
                  ", which has temperatures elsewhere (only a step without any temperature is accepted)");
    if (type == 0) type = step_class(out);  // a step column, no type column: from its median current
    type_raw.assign(1, type);
    return true;
  }

 private:
  struct Row {
    std::size_t line = 0;
    double t = 0, rt = 0, v = 0, i = 0, temp = 0;
    bool marker = false;  ///< time, voltage and current empty: an empty step
    char type = 0;        ///< 0: no type column (derived)
    std::string key, comment, date;
  };

  [[noreturn]] void fail_at(std::size_t line, const std::string& column, const std::string& what) const {
    throw InputError(im_.at("line " + std::to_string(line) + (column.empty() ? "" : ", column " + column) + ": " + what));
  }
  std::string col_name(int c) const {
    return col_[c] >= 0 ? in_quotes(header_[static_cast<std::size_t>(col_[c])]) : std::string(kKeys[c]);
  }
  static std::string num(double x) {
    char b[40];
    std::snprintf(b, sizeof b, "%.9g", x);
    return b;
  }

  // ---------------------------------------------------------- bytes
  /// The next byte, or -1 at the end of the file.
  int get() {
    if (pos_ == buf_.size()) {
      if (eof_) return -1;
      buf_.resize(64 * 1024);
      const std::size_t k = read_(buf_.data(), buf_.size());
      buf_.resize(k);
      pos_ = 0;
      if (k == 0) {
        eof_ = true;
        return -1;
      }
    }
    return static_cast<unsigned char>(buf_[pos_++]);
  }
  int peek() {
    const int c = get();
    if (c >= 0) --pos_;
    return c;
  }

  /// Reads one record (RFC 4180); false at the end of the file. Blank lines
  /// are skipped. A record longer than the limit, an unterminated quote, text
  /// after a closing quote, a quote inside an unquoted field and a NUL byte
  /// are errors.
  bool read_record(Record& r) {
    r.fields.clear();
    for (;;) {
      const int c = peek();
      if (c < 0) return false;
      if (c == '\n') {
        get();
        ++line_;
        continue;
      }
      if (c == '\r') {
        get();
        continue;
      }
      break;
    }
    r.line = line_;
    std::size_t bytes = 0;
    std::string field;
    bool quoted_field = false, after_quote = false;
    auto count = [&] {
      if (++bytes > im_.limits.max_csv_record_bytes)
        fail_at(r.line, "", "the record is longer than " + std::to_string(im_.limits.max_csv_record_bytes) +
                                " bytes (a binary file, or a quote that is never closed?)");
    };
    for (;;) {
      int c = get();
      if (c == 0) fail_at(line_, "", "a NUL byte (a binary file?)");
      if (quoted_field) {
        if (c < 0) fail_at(r.line, "", "a quoted field opened on this line is never closed");
        count();
        if (c == '"') {
          if (peek() == '"') {
            get();
            count();
            field += '"';
          } else {
            quoted_field = false;
            after_quote = true;
          }
          continue;
        }
        if (c == '\n') ++line_;
        field += static_cast<char>(c);
        continue;
      }
      if (c < 0 || c == '\n' || c == ',') {
        if (c == '\n') ++line_;
        if (!after_quote) field = trim(field);
        r.fields.push_back(std::move(field));
        field.clear();
        after_quote = false;
        if (c != ',') return true;
        count();
        continue;
      }
      count();
      if (c == '\r' && peek() == '\n') continue;
      if (after_quote) {
        if (c == ' ' || c == '\t' || c == '\r') continue;
        fail_at(line_, "", "text after the closing quote of field " + std::to_string(r.fields.size() + 1));
      }
      if (c == '"') {
        if (!trim(field).empty())
          fail_at(line_, "", "a quote inside the unquoted field " + std::to_string(r.fields.size() + 1) +
                                 " (quote the whole field and double the quote: RFC 4180)");
        field.clear();
        quoted_field = true;
        continue;
      }
      field += static_cast<char>(c);
    }
  }

  // ---------------------------------------------------------- header
  void read_header() {
    peek();  // fills the buffer (the in-memory reader starts with none)
    if (buf_.size() >= 3 && std::memcmp(buf_.data(), "\xEF\xBB\xBF", 3) == 0) pos_ = 3;  // a UTF-8 byte-order mark
    // '#' lines: metadata.
    for (;;) {
      while (peek() == '\n' || peek() == '\r') {
        if (get() == '\n') ++line_;
      }
      if (peek() != '#') break;
      std::string text;
      for (int c = get(); c >= 0 && c != '\n'; c = get()) {
        if (c == 0) fail_at(line_, "", "a NUL byte (a binary file?)");
        if (text.size() >= im_.limits.max_csv_record_bytes)
          fail_at(line_, "", "the line is longer than " + std::to_string(im_.limits.max_csv_record_bytes) + " bytes");
        text += static_cast<char>(c);
      }
      meta(text.substr(1));
      ++line_;
    }
    Record h;
    if (!read_record(h))
      throw InputError(im_.at(im_.info.file_size_bytes == 0 ? "empty file: a CSV needs a header row (docs/nasa.md \"CSV input\")"
                                                            : "no header row after the '#' lines"));
    header_ = h.fields;
    header_line_ = h.line;
    col_.fill(-1);
    for (const auto& [key, name] : im_.limits.csv.columns) {
      const int c = key_index(key);
      if (c < 0) throw UsageError("--csv-columns: unknown column key " + in_quotes(key));
      for (std::size_t k = 0; k < header_.size(); ++k)
        if (lower(trim(header_[k])) == lower(trim(name))) col_[c] = static_cast<int>(k);
      if (col_[c] < 0)
        fail_at(h.line, "", "--csv-columns " + key + "=" + name + ": no column " + in_quotes(name) + " in the header (" +
                                header_list() + ")");
    }
    for (int c = 0; c < cCount; ++c) {
      if (col_[c] >= 0) continue;
      for (std::size_t k = 0; k < header_.size(); ++k) {
        if (!is_alias(c, header_key(header_[k]))) continue;
        if (taken(static_cast<int>(k))) continue;
        if (col_[c] >= 0)
          fail_at(h.line, "", "two columns for " + std::string(kKeys[c]) + ": " + in_quotes(header_[static_cast<std::size_t>(col_[c])]) +
                                  " and " + in_quotes(header_[k]) + " (name one with --csv-columns " + kKeys[c] + "=NAME)");
        col_[c] = static_cast<int>(k);
      }
    }
    for (int c : {cTime, cVoltage, cCurrent, cTemperature})
      if (col_[c] < 0)
        fail_at(h.line, "", std::string("no ") + kKeys[c] + " column in the header (" + header_list() +
                                "); name it with --csv-columns " + kKeys[c] + "=NAME (docs/nasa.md \"CSV input\")");
    if (im_.limits.csv.sign_given) sign_ = im_.limits.csv.sign;
    if (col_[cType] < 0 && sign_ == CurrentSign::kAuto)
      fail_at(h.line, "", "no type column: the step types are derived from the sign of the current, so its convention must "
                          "be given (--current-sign charge-positive|discharge-positive, or a '# current_sign: ...' line)");
    std::string cols;
    for (int c = 0; c < cCount; ++c)
      if (col_[c] >= 0) cols += (cols.empty() ? "" : ", ") + std::string(kKeys[c]) + "=" + in_quotes(header_[static_cast<std::size_t>(col_[c])]);
    im_.info.header_text = "CSV, columns " + cols + "; current " + to_string(sign_);
  }

  bool taken(int k) const {
    for (int c = 0; c < cCount; ++c)
      if (col_[c] == k) return true;
    return false;
  }
  std::string header_list() const {
    std::string s;
    for (const auto& h : header_) s += (s.empty() ? "" : ", ") + in_quotes(h);
    return s.size() > 400 ? s.substr(0, 400) + "..." : s;
  }

  void meta(const std::string& text) {
    const std::size_t sep = text.find_first_of(":=");
    if (sep == std::string::npos) return;
    const std::string key = header_key(text.substr(0, sep));
    const std::string value = trim(text.substr(sep + 1));
    if (key == "current_sign") {
      try {
        sign_ = parse_current_sign(lower(value));
      } catch (const UsageError&) {
        fail_at(line_, "", "current_sign " + in_quotes(value) + ": expected auto, charge-positive or discharge-positive");
      }
    } else if (key == "procedure") {
      im_.info.procedure = value.substr(0, im_.limits.max_string_chars);
    } else if (key == "description") {
      im_.info.description = value.substr(0, im_.limits.max_string_chars);
    }
  }

  // ---------------------------------------------------------- rows
  double number(const Record& r, int c, bool allow_empty) const {
    const std::string& f = r.fields[static_cast<std::size_t>(col_[c])];
    if (f.empty()) {
      if (allow_empty) return std::numeric_limits<double>::quiet_NaN();
      fail_at(r.line, col_name(c), "empty field (a number is required)");
    }
    const char* b = f.data();
    const char* e = f.data() + f.size();
    if (*b == '+' && e - b > 1 && b[1] != '-') ++b;
    double x = 0.0;
    const auto res = std::from_chars(b, e, x);
    const std::string shown = f.size() > 40 ? f.substr(0, 40) + "..." : f;
    if (res.ec == std::errc::result_out_of_range)
      fail_at(r.line, col_name(c), in_quotes(shown) + " is out of the range of a double");
    if (res.ec != std::errc() || res.ptr != e) fail_at(r.line, col_name(c), in_quotes(shown) + " is not a number");
    if (!std::isfinite(x)) fail_at(r.line, col_name(c), in_quotes(shown) + (std::isnan(x) ? " is NaN" : " is infinite"));
    return x;
  }

  /// Reads and checks the next data row into row_; false at the end.
  bool next_row() {
    Record r;
    if (!read_record(r)) {
      if (rows_ == 0) fail_at(header_line_, "", "no data rows after the header");
      return false;
    }
    ++rows_;
    if (r.fields.size() != header_.size())
      fail_at(r.line, "", std::to_string(r.fields.size()) + " fields, the header (line " + std::to_string(header_line_) + ") has " +
                              std::to_string(header_.size()) + " (a ragged row)");
    Row& w = row_;
    w.line = r.line;
    auto field = [&](int c) -> std::string& { return r.fields[static_cast<std::size_t>(col_[c])]; };
    w.marker = col_[cStep] >= 0 && field(cTime).empty() && field(cVoltage).empty() && field(cCurrent).empty();
    if (!w.marker) {
      w.t = number(r, cTime, false);
      w.rt = col_[cRelTime] >= 0 ? number(r, cRelTime, false) : 0.0;
      w.v = number(r, cVoltage, false);
      w.i = number(r, cCurrent, false);
      if (sign_ == CurrentSign::kDischargePositive) w.i = -w.i;
      w.temp = number(r, cTemperature, true);
    }
    w.key = col_[cStep] >= 0 ? field(cStep) : std::string();
    if (col_[cStep] >= 0 && w.key.empty()) fail_at(r.line, col_name(cStep), "empty step field");
    w.comment = col_[cComment] >= 0 ? field(cComment) : std::string();
    w.date = col_[cDate] >= 0 ? field(cDate) : std::string();
    for (const std::string* s : {&w.comment, &w.date})
      if (s->size() > im_.limits.max_string_chars)
        fail_at(r.line, col_name(s == &w.comment ? cComment : cDate),
                "longer than " + std::to_string(im_.limits.max_string_chars) + " characters");
    if (col_[cType] >= 0) {
      const std::string t = field(cType);
      const char u = t.size() == 1 ? static_cast<char>(std::toupper(static_cast<unsigned char>(t[0]))) : 0;
      if (u != 'C' && u != 'D' && u != 'R')
        fail_at(r.line, col_name(cType), "type " + in_quotes(t.size() > 40 ? t.substr(0, 40) + "..." : t) + ": expected C, D or R");
      w.type = u;
    } else if (col_[cStep] >= 0 || w.marker) {
      w.type = 0;  // from the step's median current at its end
    } else {
      w.type = w.i > kCsvRestBandA ? 'C' : (w.i < -kCsvRestBandA ? 'D' : 'R');
    }
    return true;
  }

  /// Does row_ begin a step after the current one (of type `type`, comment `comment`)?
  bool new_step(char& type, const std::string& comment) const {
    if (col_[cStep] >= 0) return row_.key != step_key_;
    if (row_.type != type) return true;
    return !row_.comment.empty() && row_.comment != comment;
  }

  /// C/D/R from the median current of a step (charge positive after the sign).
  static char step_class(const Step& s) {
    if (s.current_a.empty()) return 'R';
    std::vector<double> c = s.current_a;
    const std::size_t m = c.size() / 2;
    std::nth_element(c.begin(), c.begin() + static_cast<std::ptrdiff_t>(m), c.end());
    const double med = c[m];
    return med > kCsvRestBandA ? 'C' : (med < -kCsvRestBandA ? 'D' : 'R');
  }

  StepReader::Impl& im_;
  detail::ByteReader read_;
  std::string buf_;
  std::size_t pos_ = 0;
  bool eof_ = false;
  std::size_t line_ = 1, header_line_ = 0, rows_ = 0, steps_ = 0, step_line_ = 0;
  std::vector<std::string> header_;
  std::array<int, cCount> col_{};
  CurrentSign sign_ = CurrentSign::kAuto;
  Row row_;
  bool have_pending_ = false;
  std::string step_key_;
};

}  // namespace csv_impl

namespace detail {
std::unique_ptr<Backend> open_csv(StepReader::Impl& im, std::string head, ByteReader read) {
  return std::make_unique<csv_impl::CsvBackend>(im, std::move(head), std::move(read));
}
}  // namespace detail

bool is_csv_path(const std::string& path) {
  return path.size() >= 4 && csv_impl::lower(path.substr(path.size() - 4)) == ".csv";
}

void parse_csv_columns(const std::string& spec, CsvFormat& format) {
  std::size_t a = 0;
  while (a <= spec.size()) {
    std::size_t b = spec.find(',', a);
    if (b == std::string::npos) b = spec.size();
    const std::string item = csv_impl::trim(spec.substr(a, b - a));
    a = b + 1;
    if (item.empty()) {
      if (b == spec.size()) break;
      continue;
    }
    const std::size_t eq = item.find('=');
    const std::string key = eq == std::string::npos ? item : csv_impl::lower(csv_impl::trim(item.substr(0, eq)));
    const std::string name = eq == std::string::npos ? std::string() : csv_impl::trim(item.substr(eq + 1));
    if (eq == std::string::npos || name.empty())
      throw UsageError("--csv-columns: " + csv_impl::in_quotes(item) + " is not KEY=NAME (e.g. time=Test_Time,voltage=Volts)");
    if (csv_impl::key_index(key) < 0)
      throw UsageError("--csv-columns: unknown key " + csv_impl::in_quotes(key) +
                       " (keys: time, relative_time, voltage, current, temperature, step, type, comment, date)");
    for (const auto& kv : format.columns)
      if (kv.first == key) throw UsageError("--csv-columns: " + key + " given twice");
    format.columns.emplace_back(key, name);
  }
}

CurrentSign parse_current_sign(const std::string& s) {
  if (s == "auto") return CurrentSign::kAuto;
  if (s == "charge-positive") return CurrentSign::kChargePositive;
  if (s == "discharge-positive") return CurrentSign::kDischargePositive;
  throw UsageError("--current-sign " + csv_impl::in_quotes(s) + ": expected auto, charge-positive or discharge-positive");
}

const char* to_string(CurrentSign s) {
  switch (s) {
    case CurrentSign::kChargePositive: return "charge-positive";
    case CurrentSign::kDischargePositive: return "discharge-positive";
    default: return "auto";
  }
}

namespace csv_impl {

/// A CSV field: quoted (RFC 4180) when it holds a comma, quote, line break or
/// leading/trailing blank, or is empty but must be kept as text.
void put_text(std::string& o, const std::string& s) {
  const bool q = s.find_first_of(",\"\r\n") != std::string::npos ||
                 (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.back() == ' ' || s.back() == '\t'));
  if (!q) {
    o += s;
    return;
  }
  o += '"';
  for (char c : s) {
    if (c == '"') o += '"';
    o += c;
  }
  o += '"';
}

void put_number(std::string& o, double x) {
  if (std::isnan(x)) return;  // a missing temperature: an empty field
  char b[32];
  const auto res = std::to_chars(b, b + sizeof b, x);  // shortest form that reads back to x (C++17 [charconv])
  o.append(b, res.ptr);
}

/// A '#' line's text: one line, whatever the string holds.
std::string one_line(std::string s) {
  for (char& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  return s;
}

}  // namespace csv_impl

void write_rw_csv(const std::string& path, const std::string& procedure, const std::string& description,
                  const std::vector<Step>& steps) {
  AtomicFile f(path);
  std::string o;
  o += "# krbms RW steps as CSV (docs/nasa.md \"CSV input\"); current as stored (sign detected per step type)\n";
  o += "# procedure: " + csv_impl::one_line(procedure) + "\n";
  o += "# description: " + csv_impl::one_line(description) + "\n";
  for (int c = 0; c < csv_impl::cCount; ++c) o += std::string(c ? "," : "") + csv_impl::kWrittenNames[c];
  o += '\n';
  std::size_t k = 0;
  for (const Step& s : steps) {
    ++k;
    const std::string step_no = std::to_string(k);
    const std::string type(1, s.type);
    auto tail = [&](bool first) {
      o += ',' + step_no + ',';
      csv_impl::put_text(o, type);
      o += ',';
      if (first) csv_impl::put_text(o, s.comment);
      o += ',';
      if (first) csv_impl::put_text(o, s.date);
      o += '\n';
    };
    if (s.empty()) {
      o += ",,,,";
      tail(true);
    }
    for (std::size_t j = 0; j < s.samples(); ++j) {
      csv_impl::put_number(o, s.time_s[j]);
      o += ',';
      csv_impl::put_number(o, s.relative_time_s[j]);
      o += ',';
      csv_impl::put_number(o, s.voltage_v[j]);
      o += ',';
      csv_impl::put_number(o, s.current_a[j]);
      o += ',';
      csv_impl::put_number(o, s.temperature_c[j]);
      tail(j == 0);
    }
    if (o.size() > (1 << 16)) {
      f.write(o);
      o.clear();
    }
  }
  f.write(o);
  f.commit();
}

}  // namespace krbms::nasa
