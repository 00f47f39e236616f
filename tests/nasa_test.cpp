// NASA RW .mat ingestion and per-cell calibration (issue 5): the reader
// (MAT v5 plain/compressed and 7.3) against files libmatio writes from the
// digital twin, one malformed file per rule of the issue, recovery of the
// twin's known parameters, and the calibrate/inspect commands.
#include <gtest/gtest.h>
#include <malloc.h>
#include <matio.h>
#include <sys/wait.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "krbms/report/calibration_report.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/study/calibrate.hpp"
#include "krbms/study/calibrate_twin.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/io/nasa_mat.hpp"
#include "krbms/io/nasa_mat_writer.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/plant.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/base/rng.hpp"
#include "cli_fixture.hpp"
#include "text_files.hpp"

#ifndef KRBMS_CLI
#error "KRBMS_CLI must be defined as the path of the built krbms binary"
#endif

namespace {

namespace fs = std::filesystem;
using krbms::CalibrationResult;
using krbms::InputError;
using krbms::TwinProtocol;
using krbms::TwinTruth;
using krbms::nasa::MatWriteFormat;
using krbms::nasa::RwFile;
using krbms::nasa::Step;
using krbms::nasa::StepReader;
using nlohmann::json;

using krbms::test::contains;
using krbms::test::slurp;
using krbms::test::spit;

/// A small protocol: three reference cycles, short random-walk blocks.
TwinProtocol small_protocol() {
  TwinProtocol p;
  p.cycle_soh = {1.0, 0.99, 0.98};
  p.random_walk_steps = 4;
  return p;
}

/// The recovery protocol: six reference cycles with a fading capacity (the
/// twin's resistances grow with 1 - SOH, assumptions A2).
TwinProtocol recovery_protocol() {
  TwinProtocol p;
  p.cycle_soh = {1.0, 0.995, 0.99, 0.95, 0.90, 0.85};
  p.random_walk_steps = 8;
  return p;
}

RwFile twin_file(const TwinProtocol& p, TwinTruth* truth = nullptr) {
  RwFile f;
  const TwinTruth t = krbms::generate_twin_steps(p, [&](const Step& s) { f.steps.push_back(s); });
  if (truth) *truth = t;
  return f;
}

std::vector<Step> read_all(const std::string& path, std::vector<std::string>* warnings = nullptr) {
  StepReader r(path);
  std::vector<Step> out;
  Step s;
  while (r.next(s)) out.push_back(s);
  if (warnings) *warnings = r.warnings();
  return out;
}

/// Runs `fn` and returns the InputError message ("" and a failure if none).
template <class F>
std::string read_error_of(F fn) {
  try {
    fn();
  } catch (const InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected InputError, got another exception: " << e.what();
    return "";
  }
  ADD_FAILURE() << "expected InputError, nothing was thrown";
  return "";
}

std::string read_error(const std::string& path) {
  return read_error_of([&] { read_all(path); });
}

class NasaTest : public krbms::test::CliFixture {
 protected:
  NasaTest() : CliFixture("krbms_nasa_test", KRBMS_CLI) {}
};


// ------------------------------------------------------------ matio helpers
/// A 1xn double row (copied).
matvar_t* row(const std::vector<double>& v) {
  size_t dims[2] = {1, v.size()};
  return Mat_VarCreate(nullptr, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, const_cast<double*>(v.data()), 0);
}

/// Replaces data.step(index1).<field> (1-based index) with `v`.
void set_step_field(matvar_t* data, const char* field, std::size_t index1, matvar_t* v) {
  matvar_t* step = Mat_VarGetStructFieldByName(data, "step", 0);
  ASSERT_NE(step, nullptr);
  matvar_t* old = Mat_VarSetStructFieldByName(step, field, index1 - 1, v);
  if (old) Mat_VarFree(old);
}

/// Writes `f` after `edit(data)` has changed the matio variable.
template <class Edit>
void write_edited(const std::string& path, const RwFile& f, MatWriteFormat fmt, Edit edit) {
  matvar_t* data = krbms::nasa::make_rw_data_var(f);
  edit(data);
  krbms::nasa::write_mat_var(path, data, fmt);
  Mat_VarFree(data);
}

/// A struct `data` holding only the given step fields (for missing-field files).
matvar_t* data_with_step_fields(const RwFile& f, const std::vector<const char*>& fields) {
  std::vector<const char*> names(fields);
  names.push_back(nullptr);
  size_t sdims[2] = {1, f.steps.size()};
  matvar_t* step = Mat_VarCreateStruct2("step", 2, sdims, names.data());
  for (std::size_t k = 0; k < f.steps.size(); ++k)
    for (std::size_t j = 0; j < fields.size(); ++j) {
      const std::string n = fields[j];
      const Step& s = f.steps[k];
      matvar_t* v = nullptr;
      if (n == "comment" || n == "type" || n == "date") {
        const std::string text = n == "comment" ? s.comment : n == "date" ? s.date : std::string(1, s.type);
        size_t d[2] = {1, text.size()};
        v = Mat_VarCreate(nullptr, MAT_C_CHAR, MAT_T_UTF8, 2, d, const_cast<char*>(text.data()), 0);
      } else {
        v = row(n == "relativeTime" ? s.relative_time_s : n == "time" ? s.time_s : n == "voltage" ? s.voltage_v
                 : n == "current" ? s.current_a : s.temperature_c);
      }
      Mat_VarSetStructFieldByIndex(step, j, k, v);
    }
  const char* dfields[] = {"step", nullptr};
  size_t ddims[2] = {1, 1};
  matvar_t* data = Mat_VarCreateStruct2("data", 2, ddims, dfields);
  Mat_VarSetStructFieldByIndex(data, 0, 0, step);
  return data;
}

const MatWriteFormat kAllFormats[] = {MatWriteFormat::kV5, MatWriteFormat::kV5Compressed, MatWriteFormat::kV73};

/// The twin's truth for the spec's definitions: Q_fresh = q_fresh x mean SOH
/// of the first three cycles, SOH_k = SOH of cycle k / that mean.
double true_q_fresh(const TwinProtocol& p) {
  return p.cell.q_fresh_ah * (p.cycle_soh[0] + p.cycle_soh[1] + p.cycle_soh[2]) / 3.0;
}

struct OcvError {
  double rms_v = 0, mean_v = 0, max_abs_v = 0;
};
/// Table minus truth on SOC 0.05..0.95 (the knees at both ends excluded: an
/// SOC shift of 0.001 there is tens of mV).
OcvError ocv_error(const krbms::OcvTable& t, const krbms::OcvTable& truth) {
  OcvError e;
  int n = 0;
  for (int k = 5; k <= 95; ++k) {
    const double s = k / 100.0;
    const double d = krbms::ocv_at(t, s) - krbms::ocv_at(truth, s);
    e.rms_v += d * d;
    e.mean_v += d;
    e.max_abs_v = std::max(e.max_abs_v, std::fabs(d));
    ++n;
  }
  e.rms_v = std::sqrt(e.rms_v / n);
  e.mean_v /= n;
  return e;
}

// ============================================================== the reader
class NasaFormatTest : public NasaTest, public ::testing::WithParamInterface<MatWriteFormat> {};

TEST_P(NasaFormatTest, ReadsBackEveryStepAsWritten) {
  TwinProtocol p = small_protocol();
  p.empty_step_every = 9;
  const RwFile f = twin_file(p);
  const std::string path = file("rw.mat");
  krbms::nasa::write_rw_mat(path, f, GetParam());
  StepReader r(path);
  EXPECT_EQ(r.info().step_count, f.steps.size());
  EXPECT_EQ(r.info().version, GetParam() == MatWriteFormat::kV73 ? krbms::nasa::MatVersion::kV73 : krbms::nasa::MatVersion::kV5);
  EXPECT_EQ(r.info().compressed, GetParam() == MatWriteFormat::kV5Compressed);
  EXPECT_EQ(r.info().procedure, f.procedure);
  EXPECT_EQ(r.info().description, f.description);
  Step s;
  std::size_t k = 0, empty = 0;
  while (r.next(s)) {
    ASSERT_LT(k, f.steps.size());
    const Step& w = f.steps[k];
    EXPECT_EQ(s.number, k + 1);
    EXPECT_EQ(s.comment, w.comment);
    EXPECT_EQ(s.type, w.type);
    EXPECT_EQ(s.date, w.date);
    EXPECT_EQ(s.relative_time_s, w.relative_time_s) << "step " << k + 1;
    EXPECT_EQ(s.time_s, w.time_s);
    EXPECT_EQ(s.voltage_v, w.voltage_v);
    EXPECT_EQ(s.current_a, w.current_a);
    EXPECT_EQ(s.temperature_c, w.temperature_c);
    empty += s.empty();
    ++k;
  }
  EXPECT_EQ(k, f.steps.size());
  EXPECT_GT(empty, 0u);
  EXPECT_EQ(r.empty_steps(), empty);
  EXPECT_FALSE(r.next(s));  // stays at the end
}

TEST_P(NasaFormatTest, CalibrationIsTheSameInEveryFormat) {
  const RwFile f = twin_file(small_protocol());
  krbms::nasa::write_rw_mat(file("v5.mat"), f, MatWriteFormat::kV5);
  krbms::nasa::write_rw_mat(file("x.mat"), f, GetParam());
  const CalibrationResult a = krbms::calibrate_nasa_file(file("v5.mat"));
  const CalibrationResult b = krbms::calibrate_nasa_file(file("x.mat"));
  EXPECT_EQ(a.q_fresh_ah, b.q_fresh_ah);
  EXPECT_EQ(a.r_int_ohm, b.r_int_ohm);
  EXPECT_EQ(a.soh(), b.soh());
  EXPECT_EQ(a.cell.ocv.v_volt, b.cell.ocv.v_volt);
  EXPECT_EQ(a.cell.r1_ohm, b.cell.r1_ohm);
}

INSTANTIATE_TEST_SUITE_P(Formats, NasaFormatTest, ::testing::ValuesIn(kAllFormats),
                         [](const auto& info) {
                           std::string n = krbms::nasa::to_string(info.param);
                           std::replace_if(n.begin(), n.end(), [](char c) { return !std::isalnum(static_cast<unsigned char>(c)); }, '_');
                           return n;
                         });

TEST_F(NasaTest, ReadsAFileOfOneStep) {
  // MATLAB stores a 1x1 struct array as a scalar struct (v7.3: the fields are
  // the datasets themselves, not references).
  RwFile f = twin_file(small_protocol());
  f.steps.resize(1);
  for (MatWriteFormat fmt : kAllFormats) {
    const std::string path = file(std::string("one_") + krbms::nasa::to_string(fmt) + ".mat");
    krbms::nasa::write_rw_mat(path, f, fmt);
    const auto steps = read_all(path);
    ASSERT_EQ(steps.size(), 1u) << krbms::nasa::to_string(fmt);
    EXPECT_EQ(steps[0].voltage_v, f.steps[0].voltage_v);
    EXPECT_EQ(steps[0].comment, "reference charge");
  }
}

TEST_F(NasaTest, ReaderAgreesWithLibmatio) {
  // libmatio reads small uncompressed v5 and v7.3 files correctly (it builds
  // the whole tree, which is why the reader does not use it): an independent oracle.
  const RwFile f = twin_file(small_protocol());
  for (MatWriteFormat fmt : {MatWriteFormat::kV5, MatWriteFormat::kV73}) {
    const std::string path = file(std::string("oracle_") + krbms::nasa::to_string(fmt) + ".mat");
    krbms::nasa::write_rw_mat(path, f, fmt);
    const std::vector<Step> mine = read_all(path);
    mat_t* m = Mat_Open(path.c_str(), MAT_ACC_RDONLY);
    ASSERT_NE(m, nullptr);
    matvar_t* data = Mat_VarRead(m, "data");
    ASSERT_NE(data, nullptr);
    matvar_t* step = Mat_VarGetStructFieldByName(data, "step", 0);
    ASSERT_NE(step, nullptr);
    ASSERT_EQ(step->dims[0] * step->dims[1], mine.size());
    for (std::size_t k = 0; k < mine.size(); k += 3) {
      matvar_t* v = Mat_VarGetStructFieldByName(step, "voltage", k);
      ASSERT_NE(v, nullptr);
      const std::size_t n = v->dims[0] * v->dims[1];
      ASSERT_EQ(n, mine[k].voltage_v.size()) << "step " << k + 1;
      const auto* x = static_cast<const double*>(v->data);
      for (std::size_t j = 0; j < n; ++j) ASSERT_EQ(x[j], mine[k].voltage_v[j]);
      matvar_t* c = Mat_VarGetStructFieldByName(step, "comment", k);
      ASSERT_NE(c, nullptr);
      std::string text;  // libmatio hands char data back as 1 or 2 bytes per character
      for (std::size_t j = 0; j < c->dims[1]; ++j)
        text += c->data_size == 2 ? static_cast<char>(static_cast<const std::uint16_t*>(c->data)[j])
                                  : static_cast<const char*>(c->data)[j];
      EXPECT_EQ(text, mine[k].comment);
    }
    Mat_VarFree(data);
    Mat_Close(m);
  }
}

TEST_F(NasaTest, ReaderFromMemoryMatchesTheFileReader) {
  const RwFile f = twin_file(small_protocol());
  krbms::nasa::write_rw_mat(file("m.mat"), f, MatWriteFormat::kV5Compressed);
  const std::string bytes = slurp(file("m.mat"));
  StepReader r(bytes.data(), bytes.size(), "memory.mat");
  Step s;
  std::size_t k = 0;
  while (r.next(s)) {
    EXPECT_EQ(s.voltage_v, f.steps[k].voltage_v);
    ++k;
  }
  EXPECT_EQ(k, f.steps.size());
}

#if defined(__SANITIZE_ADDRESS__)
#define KRBMS_NASA_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define KRBMS_NASA_ASAN 1
#endif
#endif

[[maybe_unused]] std::size_t heap_in_use() {
#if !defined(KRBMS_NASA_ASAN) && defined(__GLIBC__) && (__GLIBC__ > 2 || __GLIBC_MINOR__ >= 33)
  const struct mallinfo2 m = mallinfo2();
  return m.uordblks + m.hblkhd;
#else
  return 0;
#endif
}

TEST_F(NasaTest, ReaderMemoryDoesNotGrowWithTheNumberOfSteps) {
#if !defined(KRBMS_NASA_ASAN) && defined(__GLIBC__) && (__GLIBC__ > 2 || __GLIBC_MINOR__ >= 33)
  // 700 random-walk steps: the heap in use after the last one must be what
  // it was after the 100th (no per-step metadata accumulates; libmatio's
  // reader would hold ~2 KB per step, libhdf5's cache grows without
  // evict-on-close).
  TwinProtocol p;
  p.cycle_soh = {1.0};
  p.random_walk_steps = 700;
  p.rw_step_s = 30;
  const RwFile f = twin_file(p);
  for (MatWriteFormat fmt : kAllFormats) {
    const std::string path = file(std::string("mem_") + krbms::nasa::to_string(fmt) + ".mat");
    krbms::nasa::write_rw_mat(path, f, fmt);
    StepReader r(path);
    Step s;
    std::size_t k = 0, at100 = 0, at_end = 0;
    while (r.next(s)) {
      if (++k == 100) at100 = heap_in_use();
    }
    at_end = heap_in_use();
    EXPECT_EQ(k, f.steps.size());
    EXPECT_LT(static_cast<double>(at_end), static_cast<double>(at100) + 128 * 1024.0)
        << krbms::nasa::to_string(fmt) << ": heap grew from " << at100 << " to " << at_end << " bytes";
  }
#else
  GTEST_SKIP() << "mallinfo2 is not meaningful here (sanitizer allocator or old glibc)";
#endif
}

// ============================================================== malformed files (one per rule)
TEST_F(NasaTest, MissingFile) {
  const std::string e = read_error(file("nope.mat"));
  EXPECT_CONTAINS(e, file("nope.mat"));
  EXPECT_CONTAINS(e, "cannot open (No such file or directory)");
}

TEST_F(NasaTest, NotAMatFile) {
  spit(file("text.mat"), std::string(300, 'x') + " this is a text file, not MATLAB data\n");
  EXPECT_CONTAINS(read_error(file("text.mat")), "not a MAT file: no MAT-file header");
  spit(file("short.mat"), "MATLAB 5.0 MAT-file");
  EXPECT_CONTAINS(read_error(file("short.mat")), "not a MAT file: 19 bytes, shorter than the 128-byte MAT header");
  spit(file("h5.mat"), std::string("\x89HDF\r\n\x1a\n", 8) + std::string(600, '\0'));
  EXPECT_CONTAINS(read_error(file("h5.mat")), "a plain HDF5 file without the 512-byte MAT 7.3 header");
}

TEST_F(NasaTest, UnsupportedVersionAndByteOrder) {
  krbms::nasa::write_rw_mat(file("v.mat"), twin_file(small_protocol()), MatWriteFormat::kV5);
  std::string bytes = slurp(file("v.mat"));
  bytes[125] = 0x03;  // version 0x0300
  spit(file("v3.mat"), bytes);
  EXPECT_CONTAINS(read_error(file("v3.mat")), "unsupported MAT-file version 0x0300");
  bytes[125] = 0x01;
  bytes[126] = 'M';
  bytes[127] = 'I';
  spit(file("be.mat"), bytes);
  EXPECT_CONTAINS(read_error(file("be.mat")), "big-endian MAT files are not supported");
}

TEST_F(NasaTest, TruncatedFile) {
  const RwFile f = twin_file(small_protocol());
  for (MatWriteFormat fmt : kAllFormats) {
    const std::string path = file(std::string("t_") + krbms::nasa::to_string(fmt) + ".mat");
    krbms::nasa::write_rw_mat(path, f, fmt);
    fs::resize_file(path, fs::file_size(path) * 6 / 10);
    const std::string e = read_error(path);
    EXPECT_CONTAINS(e, path);
    EXPECT_CONTAINS(e, "truncated");
  }
  // Cut inside the data of one step: the message names the element.
  krbms::nasa::write_rw_mat(file("cut.mat"), f, MatWriteFormat::kV5);
  const std::string bytes = slurp(file("cut.mat"));
  spit(file("cut.mat"), bytes.substr(0, 128 + 8));  // only the variable's tag
  EXPECT_CONTAINS(read_error(file("cut.mat")), "remain in the file (truncated file?)");
}

TEST_F(NasaTest, NoDataVariable) {
  const RwFile f = twin_file(small_protocol());
  for (MatWriteFormat fmt : kAllFormats) {
    const std::string path = file(std::string("nodata_") + krbms::nasa::to_string(fmt) + ".mat");
    write_edited(path, f, fmt, [](matvar_t* data) {
      free(data->name);
      data->name = strdup("measurements");
    });
    EXPECT_CONTAINS(read_error(path), "no variable 'data' (the file holds: measurements)");
  }
}

TEST_F(NasaTest, DataIsNotAStruct) {
  for (MatWriteFormat fmt : kAllFormats) {
    const std::string path = file(std::string("dbl_") + krbms::nasa::to_string(fmt) + ".mat");
    std::vector<double> x = {1, 2, 3};
    size_t dims[2] = {1, 3};
    matvar_t* v = Mat_VarCreate("data", MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, x.data(), 0);
    krbms::nasa::write_mat_var(path, v, fmt);
    Mat_VarFree(v);
    EXPECT_CONTAINS(read_error(path), "data: is a 1x3 double array; expected a 1x1 struct");
  }
}

TEST_F(NasaTest, NoStepField) {
  for (MatWriteFormat fmt : kAllFormats) {
    const std::string path = file(std::string("nostep_") + krbms::nasa::to_string(fmt) + ".mat");
    const char* fields[] = {"procedure", "steps_typo", nullptr};
    size_t dims[2] = {1, 1};
    matvar_t* data = Mat_VarCreateStruct2("data", 2, dims, fields);
    std::vector<double> x = {1};
    Mat_VarSetStructFieldByIndex(data, 1, 0, row(x));
    krbms::nasa::write_mat_var(path, data, fmt);
    Mat_VarFree(data);
    const std::string e = read_error(path);
    EXPECT_CONTAINS(e, "data: has no field 'step'");
    EXPECT_CONTAINS(e, "steps_typo");
  }
}

TEST_F(NasaTest, MissingStepField) {
  const RwFile f = twin_file(small_protocol());
  for (MatWriteFormat fmt : kAllFormats) {
    const std::string path = file(std::string("nov_") + krbms::nasa::to_string(fmt) + ".mat");
    matvar_t* data = data_with_step_fields(f, {"comment", "type", "relativeTime", "time", "current", "temperature", "date"});
    krbms::nasa::write_mat_var(path, data, fmt);
    Mat_VarFree(data);
    EXPECT_CONTAINS(read_error(path), "data.step: has no field 'voltage'");
  }
}

TEST_F(NasaTest, WrongFieldClasses) {
  const RwFile f = twin_file(small_protocol());
  const std::size_t n = f.steps[1].samples();
  std::vector<double> re(n, 3.7), im(n, 0.1);
  std::vector<std::int32_t> ints(n, 2);
  struct Case {
    const char* field;
    const char* expect;
    std::function<matvar_t*()> make;
  };
  const std::vector<Case> cases = {
      {"voltage", "complex double array; expected a real double vector",
       [&] {
         size_t d[2] = {1, n};
         mat_complex_split_t z{re.data(), im.data()};
         return Mat_VarCreate(nullptr, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, d, &z, MAT_F_COMPLEX);
       }},
      {"current", "int32 array; expected a real double vector",
       [&] {
         size_t d[2] = {1, n};
         return Mat_VarCreate(nullptr, MAT_C_INT32, MAT_T_INT32, 2, d, ints.data(), 0);
       }},
      {"temperature", "cell array; expected a real double vector",
       [&] {
         size_t d[2] = {1, 1};
         matvar_t* cells[1] = {row(re)};
         return Mat_VarCreate(nullptr, MAT_C_CELL, MAT_T_CELL, 2, d, cells, 0);
       }},
      {"comment", "double array; expected a char string", [&] { return row(re); }},
      {"voltage", "matrix; expected a 1xn double vector",
       [&] {
         size_t d[2] = {2, n / 2};
         return Mat_VarCreate(nullptr, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, d, re.data(), 0);
       }},
  };
  for (MatWriteFormat fmt : kAllFormats) {
    int k = 0;
    for (const auto& c : cases) {
      const std::string path = file("class_" + std::to_string(k++) + "_" + krbms::nasa::to_string(fmt) + ".mat");
      write_edited(path, f, fmt, [&](matvar_t* data) { set_step_field(data, c.field, 2, c.make()); });
      const std::string e = read_error(path);
      EXPECT_CONTAINS(e, std::string("data.step(2).") + c.field + ": is a ");
      EXPECT_CONTAINS(e, c.expect) << "format " << krbms::nasa::to_string(fmt);
    }
  }
}

TEST_F(NasaTest, EmptyStepArrayAndEmptySteps) {
  for (MatWriteFormat fmt : kAllFormats) {
    const std::string path = file(std::string("nosteps_") + krbms::nasa::to_string(fmt) + ".mat");
    RwFile none;
    krbms::nasa::write_rw_mat(path, none, fmt);
    EXPECT_CONTAINS(read_error(path), "data.step: is an empty");
    EXPECT_CONTAINS(read_error(path), "the file holds no steps");
  }
  // An empty step (every channel []) is a quirk of the real files: skipped with a warning.
  TwinProtocol p = small_protocol();
  p.empty_step_every = 5;
  krbms::nasa::write_rw_mat(file("empties.mat"), twin_file(p), MatWriteFormat::kV5);
  std::vector<std::string> w;
  const auto steps = read_all(file("empties.mat"), &w);
  const auto empties = std::count_if(steps.begin(), steps.end(), [](const Step& s) { return s.empty(); });
  EXPECT_GE(empties, 5);
  ASSERT_FALSE(w.empty());
  EXPECT_CONTAINS(w.front(), "empty step (no samples)");
  const CalibrationResult r = krbms::calibrate_nasa_file(file("empties.mat"));
  EXPECT_EQ(r.file.empty_steps, static_cast<std::size_t>(empties));
  EXPECT_EQ(r.references.size(), 3u);
}

TEST_F(NasaTest, ChannelsOfDifferentLengths) {
  RwFile f = twin_file(small_protocol());
  f.steps[3].voltage_v.pop_back();
  for (MatWriteFormat fmt : kAllFormats) {
    const std::string path = file(std::string("len_") + krbms::nasa::to_string(fmt) + ".mat");
    krbms::nasa::write_rw_mat(path, f, fmt);
    const std::string e = read_error(path);
    const std::size_t n = f.steps[3].current_a.size();
    EXPECT_CONTAINS(e, "data.step(4) ('rest post reference discharge'): channels have different lengths");
    EXPECT_CONTAINS(e, "voltage " + std::to_string(n - 1) + ", current " + std::to_string(n));
  }
  // A channel that is empty while the others are not is the same error.
  RwFile g = twin_file(small_protocol());
  g.steps[2].temperature_c.clear();
  krbms::nasa::write_rw_mat(file("empty_channel.mat"), g, MatWriteFormat::kV5);
  EXPECT_CONTAINS(read_error(file("empty_channel.mat")), "temperature 0");
}

TEST_F(NasaTest, NonFiniteSamples) {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  struct Case {
    int channel;  // 0 voltage, 1 current, 2 time, 3 temperature (one sample)
    double value;
    const char* expect;
  };
  const Case cases[] = {{0, nan, "voltage sample 5 of"}, {1, inf, "current sample 5 of"}, {2, -inf, "relativeTime sample 5 of"},
                        {3, nan, "temperature sample 5 of"}};
  for (const auto& c : cases) {
    RwFile f = twin_file(small_protocol());
    Step& s = f.steps[1];
    std::vector<double>& ch = c.channel == 0 ? s.voltage_v : c.channel == 1 ? s.current_a : c.channel == 2 ? s.relative_time_s : s.temperature_c;
    ch[4] = c.value;
    for (MatWriteFormat fmt : {MatWriteFormat::kV5, MatWriteFormat::kV73}) {
      const std::string path = file("nan_" + std::to_string(c.channel) + krbms::nasa::to_string(fmt) + ".mat");
      krbms::nasa::write_rw_mat(path, f, fmt);
      const std::string e = read_error(path);
      EXPECT_CONTAINS(e, "data.step(2) ('rest post reference charge'): ");
      EXPECT_CONTAINS(e, c.expect);
      EXPECT_CONTAINS(e, std::isnan(c.value) ? "is NaN" : (c.value > 0 ? "is +Inf" : "is -Inf"));
    }
  }
}

TEST_F(NasaTest, AllNanTemperatureIsAcceptedWithAWarning) {
  // RW3: the temperature channel is NaN throughout. Calibration still works;
  // R_int cannot be scaled to t_ref and is taken as measured.
  TwinProtocol p = small_protocol();
  p.temperature_nan = true;
  TwinTruth truth;
  krbms::nasa::write_rw_mat(file("rw3.mat"), twin_file(p, &truth), MatWriteFormat::kV5Compressed);
  const CalibrationResult r = krbms::calibrate_nasa_file(file("rw3.mat"));
  EXPECT_EQ(r.file.temperature_missing_steps, r.file.steps - r.file.empty_steps);
  EXPECT_TRUE(std::isnan(r.r_int_temp_c));
  EXPECT_NEAR(r.r_int_ohm, truth.references[0].r0_ohm, 0.05 * truth.references[0].r0_ohm);
  bool warned = false;
  for (const auto& w : r.warnings) warned = warned || contains(w, "temperature is NaN throughout");
  EXPECT_TRUE(warned);
  const json j = krbms::calibration_json(r);
  EXPECT_TRUE(j["r_int_temp_c"].is_null());
}

TEST_F(NasaTest, NonMonotonicTime) {
  RwFile f = twin_file(small_protocol());
  f.steps[2].relative_time_s[7] = f.steps[2].relative_time_s[5];
  for (MatWriteFormat fmt : kAllFormats) {
    const std::string path = file(std::string("mono_") + krbms::nasa::to_string(fmt) + ".mat");
    krbms::nasa::write_rw_mat(path, f, fmt);
    const std::string e = read_error(path);
    EXPECT_CONTAINS(e, "data.step(3) ('reference discharge'): relativeTime is not monotonic: sample 8 = ");
  }
  RwFile g = twin_file(small_protocol());
  g.steps[0].time_s[3] -= 10.0;
  krbms::nasa::write_rw_mat(file("mono_time.mat"), g, MatWriteFormat::kV5);
  EXPECT_CONTAINS(read_error(file("mono_time.mat")), "data.step(1) ('reference charge'): time is not monotonic: sample 4");
}

TEST_F(NasaTest, NoReferenceDischarge) {
  RwFile f = twin_file(small_protocol());
  for (auto& s : f.steps)
    if (s.comment == "reference discharge") s.comment = "discharge (random walk)";
  krbms::nasa::write_rw_mat(file("noref.mat"), f, MatWriteFormat::kV5);
  const std::string e = read_error_of([&] { krbms::calibrate_nasa_file(file("noref.mat")); });
  EXPECT_CONTAINS(e, file("noref.mat") + ": no reference discharge: no step of type 'D' with comment 'reference discharge'");
  EXPECT_CONTAINS(e, "D 'discharge (random walk)'");  // says what it found
  // inspect still works on such a file
  EXPECT_NO_THROW(krbms::inspect_nasa_file(file("noref.mat")));
}

TEST_F(NasaTest, ReferenceDischargeThatDoesNotDischarge) {
  // The voltage of the first reference discharge rises: wrong data, or the
  // comment/type labels a charge.
  RwFile f = twin_file(small_protocol());
  Step& d = f.steps[2];
  ASSERT_EQ(d.comment, "reference discharge");
  std::reverse(d.voltage_v.begin(), d.voltage_v.end());
  krbms::nasa::write_rw_mat(file("up.mat"), f, MatWriteFormat::kV5);
  const std::string e = read_error_of([&] { krbms::calibrate_nasa_file(file("up.mat")); });
  EXPECT_CONTAINS(e, "data.step(3) ('reference discharge'): does not discharge: the voltage rises from");
  EXPECT_NO_THROW(krbms::inspect_nasa_file(file("up.mat")));  // inspect only lists the steps
  // A current whose sign is opposite to every other discharge step.
  RwFile g = twin_file(small_protocol());
  std::vector<std::size_t> refs;
  for (const auto& st : g.steps)
    if (st.comment == "reference discharge") refs.push_back(st.number);
  ASSERT_EQ(refs.size(), 3u);
  for (double& i : g.steps[refs[1] - 1].current_a) i = -i;
  krbms::nasa::write_rw_mat(file("sign.mat"), g, MatWriteFormat::kV5);
  const std::string e2 = read_error_of([&] { krbms::calibrate_nasa_file(file("sign.mat")); });
  EXPECT_CONTAINS(e2, "data.step(" + std::to_string(refs[1]) + ") ('reference discharge'): does not discharge: its net charge is +");
}

/// Position of the first dims sub-element "1 x n" (miINT32, 8 bytes) in bytes.
std::size_t find_dims(const std::string& bytes, std::int32_t n) {
  const std::int32_t pattern[4] = {5, 8, 1, n};
  const std::string p(reinterpret_cast<const char*>(pattern), sizeof pattern);
  return bytes.find(p);
}

TEST_F(NasaTest, StatedDimensionsLargerThanTheFile) {
  // A small file whose header states 2^31 - 1 samples must be rejected
  // before any allocation (under ASan a 16 GiB request would abort).
  RwFile f = twin_file(small_protocol());
  Step& s = f.steps[1];
  for (auto* v : {&s.relative_time_s, &s.time_s, &s.voltage_v, &s.current_a, &s.temperature_c}) v->resize(777);
  krbms::nasa::write_rw_mat(file("ok.mat"), f, MatWriteFormat::kV5);
  std::string bytes = slurp(file("ok.mat"));
  const std::size_t at = find_dims(bytes, 777);
  ASSERT_NE(at, std::string::npos);
  const std::int32_t huge = 0x7FFFFFFF;
  std::memcpy(&bytes[at + 12], &huge, 4);
  spit(file("huge.mat"), bytes);
  const std::string e = read_error(file("huge.mat"));
  EXPECT_CONTAINS(e, "data.step(2).relativeTime: stated dimensions 1x2147483647 double (2147483647 samples) are larger than the file");

  // The same inside a zlib-compressed variable: bounded by what the
  // remaining compressed bytes can inflate to.
  const std::string body = bytes.substr(128);
  uLongf clen = compressBound(body.size());
  std::string z(clen, '\0');
  ASSERT_EQ(compress2(reinterpret_cast<Bytef*>(&z[0]), &clen, reinterpret_cast<const Bytef*>(body.data()), body.size(), 6), Z_OK);
  z.resize(clen);
  const std::uint32_t tag[2] = {15, static_cast<std::uint32_t>(z.size())};
  spit(file("hugez.mat"), bytes.substr(0, 128) + std::string(reinterpret_cast<const char*>(tag), 8) + z);
  const std::string ez = read_error(file("hugez.mat"));
  EXPECT_CONTAINS(ez, "data.step(2).relativeTime: stated dimensions 1x2147483647 double");
  EXPECT_CONTAINS(ez, "decompressed, at most");

  // A data element whose byte count is larger than what is left of the file.
  std::string b2 = slurp(file("ok.mat"));
  const std::size_t at2 = find_dims(b2, 777);
  const std::uint32_t big = 0x7FFFFFF8;  // the relativeTime data tag follows dims and the empty name
  std::memcpy(&b2[at2 + 16 + 8 + 4], &big, 4);
  spit(file("bigtag.mat"), b2);
  EXPECT_CONTAINS(read_error(file("bigtag.mat")), "data.step(2).relativeTime: data element states 2147483640 bytes but only");
}

// ============================================================== calibration: recovery of the twin
struct Recovery {
  TwinProtocol p;
  TwinTruth truth;
  CalibrationResult r;
};

Recovery calibrate_twin(const std::string& path, TwinProtocol p, MatWriteFormat fmt,
                        krbms::OcvMethod method = krbms::OcvMethod::kRc) {
  Recovery out;
  out.p = p;
  krbms::nasa::write_rw_mat(path, twin_file(p, &out.truth), fmt);
  krbms::CalibrationOptions opt;
  opt.ocv_method = method;
  out.r = krbms::calibrate_nasa_file(path, opt);
  return out;
}

void expect_recovery(const Recovery& x, double r_tol = 0.05) {
  const CalibrationResult& r = x.r;
  ASSERT_EQ(r.references.size(), x.p.cycle_soh.size());
  // Q_fresh: the spec's definition, then the twin's known capacity.
  EXPECT_NEAR(r.q_fresh_ah, (r.references[0].capacity_ah + r.references[1].capacity_ah + r.references[2].capacity_ah) / 3, 1e-12);
  EXPECT_NEAR(r.q_fresh_ah, true_q_fresh(x.p), 0.005 * true_q_fresh(x.p));
  // R_int: the twin's R0 at the first reference discharge (SOH 1.0, 25 C).
  EXPECT_NEAR(r.r_int_ohm, x.p.cell.r0_ohm, r_tol * x.p.cell.r0_ohm);
  // SOH trajectory, one value per reference discharge, within 1 %.
  const double mean3 = (x.p.cycle_soh[0] + x.p.cycle_soh[1] + x.p.cycle_soh[2]) / 3;
  const auto soh = r.soh();
  for (std::size_t k = 0; k < soh.size(); ++k) {
    const double t = x.p.cycle_soh[k] / mean3;
    EXPECT_NEAR(soh[k], t, 0.01 * t) << "reference discharge " << k + 1;
    EXPECT_EQ(r.references[k].step, x.truth.references[k].step);
  }
  EXPECT_NEAR(r.cell.soh_min, soh.back(), 1e-12);
}

TEST_F(NasaTest, RecoversTheTwinFromAV5File) {
  const Recovery x = calibrate_twin(file("rw.mat"), recovery_protocol(), MatWriteFormat::kV5);
  expect_recovery(x);
  const CalibrationResult& r = x.r;
  // The RC fit of the relaxation finds the twin's RC pairs.
  ASSERT_TRUE(r.rc.fitted) << r.rc.note;
  EXPECT_NEAR(r.rc.r1_ohm, x.p.cell.r1_ohm, 0.10 * x.p.cell.r1_ohm);
  EXPECT_NEAR(r.rc.r2_ohm, x.p.cell.r2_ohm, 0.10 * x.p.cell.r2_ohm);
  EXPECT_NEAR(r.rc.c1_farad, x.p.cell.c1_farad, 0.10 * x.p.cell.c1_farad);
  EXPECT_NEAR(r.rc.c2_farad, x.p.cell.c2_farad, 0.10 * x.p.cell.c2_farad);
  // The improved table is within 5 mV RMS of the truth ...
  const OcvError rc = ocv_error(r.ocv_rc, x.p.cell.ocv);
  EXPECT_LT(rc.rms_v, 0.005);
  // ... the paper's keeps the RC overpotential: below the truth by about
  // I (R1 + R2), never by more.
  const double bias = 2.0 * (x.truth.references[0].r1_ohm + x.truth.references[0].r2_ohm);
  const OcvError pe = ocv_error(r.ocv_paper, x.p.cell.ocv);
  EXPECT_LT(pe.mean_v, -0.75 * bias);
  EXPECT_LT(pe.max_abs_v, bias + 0.002);
  EXPECT_NEAR(r.paper_bias_predicted_v, bias, 0.10 * bias);
  EXPECT_GT(pe.rms_v, 5 * rc.rms_v);
  // Default method: the better table, with the fitted RC pairs in the cell.
  EXPECT_EQ(r.ocv_method, krbms::OcvMethod::kRc);
  EXPECT_EQ(r.cell.ocv.v_volt, r.ocv_rc.v_volt);
  EXPECT_EQ(r.cell.r1_ohm, r.rc.r1_ohm);
  EXPECT_NEAR(r.ocv_at_half_v, krbms::ocv_at(x.p.cell.ocv, 0.5), 0.005);
  std::printf("[ twin v5 ] Q_fresh %+.3f %%, R_int %+.3f %%, max SOH error %.3f %%, OCV rms: rc %.2f mV, paper %.2f mV "
              "(mean %+.2f, bias I(R1+R2) = %.2f mV)\n",
              100 * (r.q_fresh_ah / true_q_fresh(x.p) - 1), 100 * (r.r_int_ohm / x.p.cell.r0_ohm - 1),
              [&] {
                double m = 0;
                const double mean3 = (x.p.cycle_soh[0] + x.p.cycle_soh[1] + x.p.cycle_soh[2]) / 3;
                for (std::size_t k = 0; k < r.references.size(); ++k)
                  m = std::max(m, 100 * std::fabs(r.references[k].soh / (x.p.cycle_soh[k] / mean3) - 1));
                return m;
              }(),
              1e3 * rc.rms_v, 1e3 * pe.rms_v, 1e3 * pe.mean_v, 1e3 * bias);
}

TEST_F(NasaTest, RecoversTheTwinFromV73AndCompressedFiles) {
  for (MatWriteFormat fmt : {MatWriteFormat::kV5Compressed, MatWriteFormat::kV73}) {
    const Recovery x = calibrate_twin(file(std::string("rw_") + krbms::nasa::to_string(fmt) + ".mat"), recovery_protocol(), fmt);
    SCOPED_TRACE(krbms::nasa::to_string(fmt));
    expect_recovery(x);
    EXPECT_LT(ocv_error(x.r.ocv_rc, x.p.cell.ocv).rms_v, 0.005);
  }
}

TEST_F(NasaTest, PaperMethodSelectedByFlag) {
  const Recovery x = calibrate_twin(file("rw.mat"), recovery_protocol(), MatWriteFormat::kV5, krbms::OcvMethod::kPaper);
  expect_recovery(x);
  EXPECT_EQ(x.r.cell.ocv.v_volt, x.r.ocv_paper.v_volt);
  const krbms::CellParams rw9 = krbms::builtin_cell("RW9", krbms::kLiteratureCellSet);
  EXPECT_EQ(x.r.cell.r1_ohm, rw9.r1_ohm);  // the paper's calibration does not measure RC pairs
  EXPECT_EQ(x.r.cell.c2_farad, rw9.c2_farad);
  EXPECT_CONTAINS(x.r.cell.source, "R1, C1, R2, C2 built-in RW9");
  EXPECT_CONTAINS(x.r.cell.source, "ohmic-drop compensation (paper)");
  EXPECT_EQ(krbms::parse_ocv_method("paper"), krbms::OcvMethod::kPaper);
  EXPECT_THROW(krbms::parse_ocv_method("best"), krbms::UsageError);
}

TEST_F(NasaTest, BothCurrentSignConventionsGiveTheSameCell) {
  TwinProtocol pos = small_protocol(), neg = small_protocol();
  pos.discharge_positive = true;
  neg.discharge_positive = false;
  const Recovery a = calibrate_twin(file("pos.mat"), pos, MatWriteFormat::kV5);
  const Recovery b = calibrate_twin(file("neg.mat"), neg, MatWriteFormat::kV5);
  EXPECT_CONTAINS(a.r.file.sign_convention, "discharge current is stored positive");
  EXPECT_CONTAINS(b.r.file.sign_convention, "charge current is stored positive, as in krbms");
  EXPECT_EQ(a.r.file.sign_factor('D'), -1);
  EXPECT_EQ(b.r.file.sign_factor('D'), 1);
  EXPECT_DOUBLE_EQ(a.r.q_fresh_ah, b.r.q_fresh_ah);
  EXPECT_DOUBLE_EQ(a.r.r_int_ohm, b.r.r_int_ohm);
  EXPECT_EQ(a.r.cell.ocv.v_volt, b.r.cell.ocv.v_volt);
  EXPECT_LT(a.r.references[0].mean_current_a, 0.0);
}

TEST_F(NasaTest, RecoversTheTwinThroughMeasurementNoise) {
  TwinProtocol p = recovery_protocol();
  p.sigma_v_v = 0.001;  // a lab cycler's voltage channel
  p.sigma_i_a = 0.005;
  p.sigma_t_c = 0.1;
  p.seed = 7;
  const Recovery x = calibrate_twin(file("noisy.mat"), p, MatWriteFormat::kV5);
  expect_recovery(x);
  EXPECT_LT(ocv_error(x.r.ocv_rc, x.p.cell.ocv).rms_v, 0.005);
  const krbms::OcvTable& t = x.r.cell.ocv;
  for (std::size_t k = 1; k < t.soc.size(); ++k) {
    EXPECT_GT(t.soc[k], t.soc[k - 1]);
    EXPECT_GT(t.v_volt[k], t.v_volt[k - 1]);
  }
}

TEST_F(NasaTest, ShortAndIncompleteReferenceDischargesAreSkipped) {
  TwinProtocol p = recovery_protocol();
  RwFile f = twin_file(p);
  std::vector<std::size_t> refs;
  for (const auto& s : f.steps)
    if (s.comment == "reference discharge") refs.push_back(s.number);
  ASSERT_EQ(refs.size(), 6u);
  auto cut = [&](std::size_t number, std::size_t n) {
    Step& s = f.steps[number - 1];
    for (auto* v : {&s.relative_time_s, &s.time_s, &s.voltage_v, &s.current_a, &s.temperature_c}) v->resize(n);
  };
  cut(refs[3], f.steps[refs[3] - 1].samples() / 3);  // stopped half way: ends far above 3.2 V
  cut(refs[4], 5);                                   // a few samples only
  krbms::nasa::write_rw_mat(file("cut.mat"), f, MatWriteFormat::kV5);
  const CalibrationResult r = krbms::calibrate_nasa_file(file("cut.mat"));
  EXPECT_EQ(r.references.size(), 4u);
  EXPECT_EQ(r.skipped_references, (std::vector<std::size_t>{refs[3], refs[4]}));
  EXPECT_NEAR(r.q_fresh_ah, true_q_fresh(p), 0.005 * true_q_fresh(p));
}

TEST_F(NasaTest, RestMissingAfterTheDischargeFallsBackToBuiltInRc) {
  RwFile f = twin_file(small_protocol());
  ASSERT_EQ(f.steps[3].comment, "rest post reference discharge");
  for (auto* v : {&f.steps[3].relative_time_s, &f.steps[3].time_s, &f.steps[3].voltage_v, &f.steps[3].current_a,
                  &f.steps[3].temperature_c})
    v->resize(30);  // 30 s: too short for a relaxation fit
  krbms::nasa::write_rw_mat(file("short_rest.mat"), f, MatWriteFormat::kV5);
  const CalibrationResult r = krbms::calibrate_nasa_file(file("short_rest.mat"));
  EXPECT_FALSE(r.rc.fitted);
  EXPECT_CONTAINS(r.rc.note, "too short for a relaxation fit");
  EXPECT_EQ(r.cell.r1_ohm, krbms::builtin_cell("RW9", krbms::kLiteratureCellSet).r1_ohm);
  EXPECT_CONTAINS(r.cell.source, "built-in RW9");
}

TEST_F(NasaTest, ResampledOcvIsAtMost64StrictlyIncreasingPoints) {
  // A flat, noisy curve: the table must still be strictly increasing.
  std::vector<double> soc, v;
  krbms::Rng rng(3);
  for (int k = 0; k <= 5000; ++k) {
    soc.push_back(1.0 - k / 5000.0);
    v.push_back(3.7 + 0.0005 * rng.normal());
  }
  const krbms::OcvTable t = krbms::resample_ocv(soc, v, 64, "test");
  ASSERT_EQ(t.soc.size(), 64u);
  EXPECT_EQ(t.soc.front(), 0.0);
  EXPECT_EQ(t.soc.back(), 1.0);
  for (std::size_t k = 1; k < t.soc.size(); ++k) {
    EXPECT_GT(t.soc[k], t.soc[k - 1]);
    EXPECT_GT(t.v_volt[k], t.v_volt[k - 1]);
  }
  krbms::CellParams c = krbms::builtin_cell("RW9", krbms::kLiteratureCellSet);
  c.ocv = t;
  EXPECT_NO_THROW(krbms::validate(c, "test"));
  // Exact on a straight line; never more than 64 points.
  std::vector<double> lin;
  for (double s : soc) lin.push_back(3.0 + 1.2 * s);
  const krbms::OcvTable l = krbms::resample_ocv(soc, lin, 200, "test");
  EXPECT_EQ(l.soc.size(), 64u);
  for (std::size_t k = 0; k < l.soc.size(); ++k) EXPECT_NEAR(l.v_volt[k], 3.0 + 1.2 * l.soc[k], 1e-9);
  // Samples that do not span 0-1 are an error.
  std::vector<double> part(soc.begin(), soc.begin() + 2000), pv(v.begin(), v.begin() + 2000);
  EXPECT_CONTAINS(read_error_of([&] { krbms::resample_ocv(part, pv, 64, "x"); }), "span SOC");
}

TEST_F(NasaTest, CalibratedCellRoundTripsAndSimulates) {
  const Recovery x = calibrate_twin(file("RW9.mat"), small_protocol(), MatWriteFormat::kV5);
  const std::string toml = krbms::calibrated_cell_toml(x.r);
  const krbms::CellParams c = krbms::parse_cell_toml(toml, "rw9.toml");
  EXPECT_EQ(c.name, "RW9");
  EXPECT_EQ(c.q_fresh_ah, x.r.q_fresh_ah);
  EXPECT_EQ(c.r0_ohm, x.r.r_int_ohm);
  EXPECT_EQ(c.ocv.v_volt, x.r.cell.ocv.v_volt);
  EXPECT_LE(c.ocv.soc.size(), 64u);
  EXPECT_EQ(c.soh_max, x.r.cell.soh_max);
  // Provenance: source file, number of reference discharges, date of the first.
  EXPECT_CONTAINS(c.source, "krbms calibrate from RW9.mat");
  EXPECT_CONTAINS(c.source, "3 reference discharges used, the first on " + x.r.references[0].date);
  EXPECT_CONTAINS(c.source, "R1, C1, R2, C2 fitted to the relaxation of data.step(4)");
  EXPECT_CONTAINS(toml, "# reference discharges used: 3");
  // The simulator runs the calibrated cell.
  krbms::SimRequest req;
  req.cell = c;
  req.scenario = krbms::builtin_scenario("S1");
  req.method = "cccv";
  const krbms::SimResult res = krbms::simulate(req);
  EXPECT_TRUE(res.record.reached_80);
}

TEST_F(NasaTest, InspectCountsStepsByTypeAndComment) {
  TwinProtocol p = small_protocol();
  TwinTruth truth;
  const RwFile f = twin_file(p, &truth);
  krbms::nasa::write_rw_mat(file("i.mat"), f, MatWriteFormat::kV5Compressed);
  const krbms::FileSummary s = krbms::inspect_nasa_file(file("i.mat"));
  std::map<std::pair<char, std::string>, std::size_t> want;
  std::map<char, std::size_t> by_type;
  for (const auto& st : f.steps) ++want[{st.type, st.comment}], ++by_type[st.type];
  std::size_t groups = 0;
  for (const auto& g : s.groups) {
    EXPECT_EQ(g.count, (want[{g.type, g.comment}])) << g.comment;
    ++groups;
  }
  EXPECT_EQ(groups, want.size());
  for (const auto& t : s.types) EXPECT_EQ(t.count, by_type[t.type]);
  EXPECT_EQ(s.steps, f.steps.size());
  const std::string rep = krbms::inspect_report(s);
  EXPECT_CONTAINS(rep, "'rest post reference discharge'");
  EXPECT_CONTAINS(rep, "MAT level 5 (compressed)");
}

// ============================================================== the commands
TEST_F(NasaTest, CalibrateCommandJsonAndCellFile) {
  const RwFile f = twin_file(small_protocol());
  std::map<std::string, int> by_type;
  for (const auto& st : f.steps) ++by_type[std::string(1, st.type)];
  krbms::nasa::write_rw_mat(file("RW9.mat"), f, MatWriteFormat::kV5);
  const Run r = cli("calibrate " + file("RW9.mat") + " --out " + file("rw9.toml") + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(r.out);
  for (const char* k : {"q_fresh_ah", "r_int_ohm", "ocv_at_half_v", "soh", "n_reference_discharges"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["n_reference_discharges"], 3);
  EXPECT_EQ(j["soh"].size(), 3u);
  EXPECT_NEAR(j["soh"][1].get<double>(), 1.0, 0.02);
  for (const auto& [t, n] : by_type) EXPECT_EQ(j["steps_by_type"][t].get<int>(), n) << t;
  EXPECT_EQ(j["steps"].get<std::size_t>(), f.steps.size());
  ASSERT_TRUE(fs::exists(file("rw9.toml")));
  const Run sim = cli("simulate --cell-file " + file("rw9.toml") + " --scenario S1 --method cccv --json");
  ASSERT_EQ(sim.code, 0) << sim.err;
  EXPECT_EQ(json::parse(sim.out)["cell"], "RW9");
  // The summary without --json names what the issue asks for.
  const Run h = cli("calibrate " + file("RW9.mat") + " --out " + file("rw9b.toml"));
  ASSERT_EQ(h.code, 0) << h.err;
  for (const char* k : {"Q_fresh", "SOH range", "R_int", "OCV(0.5)", "C ", "D ", "R "}) EXPECT_CONTAINS(h.out, k);
  // Which resistances went into the file (issue 30 item 6): the summary's
  // "in the file" line and the JSON's cell_resistances are the file's values.
  const krbms::CellParams written = krbms::load_cell_toml(file("rw9.toml"));
  const json& res = j.at("cell_resistances");
  EXPECT_EQ(res.at("r0_ohm").get<double>(), written.r0_ohm);
  EXPECT_EQ(res.at("r1_ohm").get<double>(), written.r1_ohm);
  EXPECT_EQ(res.at("c2_farad").get<double>(), written.c2_farad);
  EXPECT_EQ(res.at("ea_j_per_mol").get<double>(), written.ea_j_per_mol);
  EXPECT_FALSE(res.at("from").get<std::string>().empty());
  std::string in_file;
  for (const std::string& line : krbms::test::lines_of(h.out))
    if (line.rfind("in the file", 0) == 0) in_file = line;
  EXPECT_CONTAINS(in_file, krbms::printf_number("R0 %.2f mOhm", written.r0_ohm * 1e3));
  EXPECT_CONTAINS(in_file, krbms::printf_number("R2 %.2f mOhm", written.r2_ohm * 1e3));
  EXPECT_CONTAINS(in_file, res.at("from").get<std::string>());
}

TEST_F(NasaTest, CalibrateCommandPlots) {
  if (std::system("command -v gnuplot >/dev/null 2>&1") != 0) GTEST_SKIP() << "gnuplot not installed";
  krbms::nasa::write_rw_mat(file("RW9.mat"), twin_file(small_protocol()), MatWriteFormat::kV5);
  const Run r = cli("calibrate " + file("RW9.mat") + " --out " + file("c.toml") + " --plot " + file("fig"));
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* png : {"fig/ocv.png", "fig/soh.png"}) {
    const std::string b = slurp(file(png));
    ASSERT_GT(b.size(), 1000u) << png;
    EXPECT_EQ(b.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << png;
  }
  const std::string gp = slurp(file("fig/ocv.gp"));
  EXPECT_CONTAINS(gp, "set xlabel 'state of charge [-]'");
  EXPECT_CONTAINS(gp, "set ylabel 'open-circuit voltage [V]'");
  EXPECT_CONTAINS(slurp(file("fig/soh.gp")), "set ylabel 'state of health");
}

TEST_F(NasaTest, CommandsExitWith3OnBadInputAnd2OnUsage) {
  spit(file("bad.mat"), std::string(200, 'z'));
  const Run a = cli("calibrate " + file("bad.mat") + " --out " + file("x.toml"));
  EXPECT_EQ(a.code, 3);
  EXPECT_CONTAINS(a.err, file("bad.mat") + ": not a MAT file");
  EXPECT_FALSE(fs::exists(file("x.toml")));
  const Run b = cli("inspect " + file("missing.mat"));
  EXPECT_EQ(b.code, 3);
  EXPECT_CONTAINS(b.err, "cannot open");
  krbms::nasa::write_rw_mat(file("ok.mat"), twin_file(small_protocol()), MatWriteFormat::kV5);
  EXPECT_EQ(cli("calibrate " + file("ok.mat") + " --out " + file("y.toml") + " --ocv-method best").code, 2);
  EXPECT_EQ(cli("calibrate " + file("ok.mat")).code, 2);  // --out is required
  const Run i = cli("inspect " + file("ok.mat") + " --json");
  ASSERT_EQ(i.code, 0) << i.err;
  EXPECT_EQ(json::parse(i.out)["steps"].get<std::size_t>(), twin_file(small_protocol()).steps.size());
}

}  // namespace

namespace {

TEST_F(NasaTest, CorruptCompressedData) {
  krbms::nasa::write_rw_mat(file("z.mat"), twin_file(small_protocol()), MatWriteFormat::kV5Compressed);
  std::string bytes = slurp(file("z.mat"));
  for (std::size_t k = bytes.size() / 3; k < bytes.size() / 3 + 64; ++k) bytes[k] = static_cast<char>(bytes[k] ^ 0x5A);
  spit(file("zbad.mat"), bytes);
  const std::string e = read_error(file("zbad.mat"));
  EXPECT_CONTAINS(e, file("zbad.mat") + ": ");
}

}  // namespace
