// Read + calibrate benchmark of `krbms calibrate` on a generated NASA RW file
// of realistic size (issue 5), and the fuzzer's seed corpus.
//
//   krbms_nasa_bench [--steps 50000] [--format v5|v5c|v73] [--file PATH] [--reps 5] [--keep] [--no-warmup]
//   krbms_nasa_bench corpus DIR
//
// The file is generated in a child process (the generator holds the whole
// file in memory); each repetition reads and calibrates it in a fresh child
// and reports wall time and peak memory (VmHWM, and its increase over the
// RSS just before opening the file, after a warm-up calibration of a small
// file has paged in the code). The file is read from the page cache (it was
// just written): these are warm-cache numbers.
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "krbms/report/calibration_report.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/study/calibrate.hpp"
#include "krbms/study/calibrate_twin.hpp"
#include "krbms/io/nasa_mat_writer.hpp"

namespace {

using namespace krbms;

long status_kb(const char* key) {
  std::ifstream in("/proc/self/status");
  std::string line;
  const std::size_t n = std::strlen(key);
  while (std::getline(in, line))
    if (line.compare(0, n, key) == 0) return std::atol(line.c_str() + n + 1);
  return -1;
}

nasa::MatWriteFormat parse_format(const std::string& s) {
  if (s == "v5") return nasa::MatWriteFormat::kV5;
  if (s == "v5c") return nasa::MatWriteFormat::kV5Compressed;
  if (s == "v73") return nasa::MatWriteFormat::kV73;
  throw UsageError("--format " + s + ": expected v5, v5c or v73");
}

int generate(const std::string& path, std::size_t steps, nasa::MatWriteFormat fmt) {
  const auto t0 = std::chrono::steady_clock::now();
  TwinProtocol p = realistic_protocol(steps);
  nasa::RwFile f;
  generate_twin_steps(p, [&](const nasa::Step& s) {
    if (f.steps.size() < steps) f.steps.push_back(s);
  });
  nasa::write_rw_mat(path, f, fmt);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::fprintf(stderr, "generated %s: %zu steps, %s, %.1f s\n", path.c_str(), f.steps.size(), nasa::to_string(fmt), s);
  return 0;
}

double cpu_s() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

struct RunResult {
  double seconds = 0, cpu_seconds = 0;
  long baseline_kb = 0, hwm_kb = 0;
  std::size_t largest_step_bytes = 0, output_bytes = 0, steps = 0;
};

/// Calibrates a small file of the same format first so that the code and the
/// libraries' pages are in memory: the measured increase is then the data's,
/// not the code's.
void warm_up(const std::string& path, nasa::MatWriteFormat fmt) {
  const std::string small = path + ".warmup.mat";
  TwinProtocol p;
  p.cycle_soh = {1.0, 0.99, 0.98};
  p.random_walk_steps = 2;
  p.dt_s = 20.0;
  nasa::RwFile f;
  generate_twin_steps(p, [&](const nasa::Step& s) { f.steps.push_back(s); });
  nasa::write_rw_mat(small, f, fmt);
  const CalibrationResult c = calibrate_nasa_file(small);
  (void)calibrated_cell_toml(c);
  (void)calibration_json(c).dump();
  std::remove(small.c_str());
}

RunResult run_once(const std::string& path, nasa::MatWriteFormat fmt, bool warm) {
  RunResult r;
  if (warm) warm_up(path, fmt);
  r.baseline_kb = status_kb("VmRSS:");
  const double c0 = cpu_s();
  const auto t0 = std::chrono::steady_clock::now();
  const CalibrationResult c = calibrate_nasa_file(path);
  const std::string toml = calibrated_cell_toml(c);
  const std::string json = calibration_json(c).dump();
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.cpu_seconds = cpu_s() - c0;
  r.hwm_kb = status_kb("VmHWM:");
  r.largest_step_bytes = c.file.largest_step_bytes;
  r.output_bytes = toml.size() + json.size();
  r.steps = c.file.steps;
  return r;
}

template <class F>
bool in_child(F f, RunResult* out) {
  int fds[2];
  if (::pipe(fds) != 0) return false;
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::close(fds[0]);
    int rc = 0;
    RunResult r;
    try {
      r = f();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "krbms_nasa_bench: %s\n", e.what());
      rc = 3;
    }
    if (::write(fds[1], &r, sizeof r) != static_cast<ssize_t>(sizeof r)) rc = 4;
    ::_exit(rc);
  }
  ::close(fds[1]);
  RunResult r;
  const bool got = ::read(fds[0], &r, sizeof r) == static_cast<ssize_t>(sizeof r);
  ::close(fds[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  if (out) *out = r;
  return got && WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

int corpus(const std::string& dir) {
  ::mkdir(dir.c_str(), 0755);
  TwinProtocol p;
  p.cycle_soh = {1.0};
  p.dt_s = 120.0;
  p.rest_post_charge_s = 600.0;
  p.rest_post_discharge_s = 600.0;
  p.random_walk_steps = 3;
  p.empty_step_every = 5;
  nasa::RwFile full, tiny;
  generate_twin_steps(p, [&](const nasa::Step& s) { full.steps.push_back(s); });
  tiny = full;
  for (auto& s : tiny.steps) {
    const std::size_t n = std::min<std::size_t>(s.samples(), 3);
    for (auto* v : {&s.relative_time_s, &s.time_s, &s.voltage_v, &s.current_a, &s.temperature_c}) v->resize(n);
  }
  tiny.steps.resize(std::min<std::size_t>(tiny.steps.size(), 3));
  int k = 0;
  for (const auto* f : {&full, &tiny})
    for (auto fmt : {nasa::MatWriteFormat::kV5, nasa::MatWriteFormat::kV5Compressed}) {
      const std::string path = dir + "/seed" + std::to_string(k++) + ".mat";
      nasa::write_rw_mat(path, *f, fmt);
    }
  std::printf("wrote %d seed files to %s\n", k, dir.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::vector<std::string> a(argv + 1, argv + argc);
    if (!a.empty() && a[0] == "corpus") {
      if (a.size() != 2) throw UsageError("usage: krbms_nasa_bench corpus DIR");
      return corpus(a[1]);
    }
    std::size_t steps = 50000, reps = 5;
    std::string fmt_name = "v5", path;
    bool keep = false, warm = true;
    for (std::size_t k = 0; k < a.size(); ++k) {
      auto val = [&]() -> std::string {
        if (k + 1 >= a.size()) throw UsageError(a[k] + " needs a value");
        return a[++k];
      };
      if (a[k] == "--steps") steps = std::stoul(val());
      else if (a[k] == "--format") fmt_name = val();
      else if (a[k] == "--file") path = val();
      else if (a[k] == "--reps") reps = std::max<std::size_t>(1, std::stoul(val()));
      else if (a[k] == "--keep") keep = true;
      else if (a[k] == "--no-warmup") warm = false;
      else throw UsageError("unknown argument " + a[k]);
    }
    const nasa::MatWriteFormat fmt = parse_format(fmt_name);
    const bool made = path.empty();
    if (made) path = "/tmp/krbms_nasa_bench_" + std::to_string(::getpid()) + "_" + fmt_name + ".mat";
    struct stat st {};
    if (made || ::stat(path.c_str(), &st) != 0) {
      if (!in_child([&] { generate(path, steps, fmt); return RunResult{}; }, nullptr))
        throw InputError(path + ": generation failed");
    }
    ::stat(path.c_str(), &st);
    const double mb = static_cast<double>(st.st_size) / 1e6;
    std::vector<RunResult> runs;
    for (std::size_t k = 0; k < reps; ++k) {
      RunResult r;
      if (!in_child([&] { return run_once(path, fmt, warm); }, &r)) throw InputError(path + ": calibration failed");
      runs.push_back(r);
      std::printf("rep %zu: %.3f s (cpu %.3f s)  %.1f MB/s  peak RSS %ld KB (+%ld KB over %ld KB before opening)\n", k + 1,
                  r.seconds, r.cpu_seconds, mb / r.seconds, r.hwm_kb, r.hwm_kb - r.baseline_kb, r.baseline_kb);
    }
    std::vector<double> t, cpu;
    long peak_inc = 0;
    for (const auto& r : runs) {
      t.push_back(r.seconds);
      cpu.push_back(r.cpu_seconds);
      peak_inc = std::max(peak_inc, r.hwm_kb - r.baseline_kb);
    }
    std::sort(t.begin(), t.end());
    std::sort(cpu.begin(), cpu.end());
    const double med = t[t.size() / 2], med_cpu = cpu[cpu.size() / 2];
    const RunResult& r0 = runs.front();
    const double budget_kb = (2.0 * static_cast<double>(r0.largest_step_bytes) + static_cast<double>(r0.output_bytes)) / 1024.0;
    std::printf("file %s: %.1f MB, %zu steps, format %s\n", path.c_str(), mb, r0.steps, fmt_name.c_str());
    std::printf("median %.3f s wall over %zu reps: %.1f MB/s (target >= 100); median CPU %.3f s: %.1f MB/s\n", med, reps,
                mb / med, med_cpu, mb / med_cpu);
    std::printf("peak memory increase %ld KB; largest step %.1f KB; budget 2 x largest step + output = %.1f KB (%s)\n",
                peak_inc, static_cast<double>(r0.largest_step_bytes) / 1024.0, budget_kb,
                static_cast<double>(peak_inc) <= budget_kb ? "within" : "ABOVE");
    if (made && !keep) std::remove(path.c_str());
    return 0;
  } catch (const UsageError& e) {
    std::fprintf(stderr, "krbms_nasa_bench: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "krbms_nasa_bench: %s\n", e.what());
    return 3;
  }
}
