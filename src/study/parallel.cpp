#include "krbms/study/parallel.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <system_error>

#include "krbms/sim/error.hpp"
#include "krbms/sim/limits.hpp"

namespace krbms {

namespace {

std::atomic<bool> g_fewer_threads_noted{false};

void report_progress(const Progress& progress, std::size_t done, std::size_t n, FirstError& error) {
  try {
    progress(done, n);
  } catch (...) {
    error.capture();
  }
}

}  // namespace

void note_fewer_threads(unsigned asked, unsigned started) {
  if (g_fewer_threads_noted.exchange(true)) return;
  std::fprintf(stderr,
               "krbms: note: could start only %u of the %u worker threads asked for (the system refused more: "
               "memory or a thread limit); running on %u, the results do not depend on the thread count\n",
               started, asked, started ? started : 1u);
  std::fflush(stderr);
}

void parallel_for(std::size_t n, unsigned threads, const std::function<void(std::size_t)>& job,
                  const Progress& progress, const std::atomic<bool>* cancel) {
  limits::check_limit("threads", threads, limits::kMaxThreads, "worker threads");
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  threads = static_cast<unsigned>(std::min<std::size_t>(threads, std::max<std::size_t>(n, 1)));
  std::atomic<std::size_t> next{0}, done{0};
  FirstError error;
  auto stopped = [&] { return error.failed() || (cancel && cancel->load()); };
  auto worker = [&] {
    while (!stopped()) {
      const std::size_t k = next.fetch_add(1);
      if (k >= n) return;
      try {
        job(k);
      } catch (...) {
        error.capture();
      }
      done.fetch_add(1);
    }
  };
  // A thread that cannot be started (std::system_error: out of memory for its
  // stack, a process or thread limit) is not needed: the jobs are shared out
  // dynamically and each writes only its own slot, so fewer threads give the
  // same results (issue 25; before, the joinable threads of the half-built
  // pool were destroyed and the program aborted).
  std::vector<std::thread> pool;
  pool.reserve(threads);
  for (unsigned t = 0; t < threads; ++t) {
    try {
      pool.emplace_back(worker);
    } catch (const std::system_error&) {
      note_fewer_threads(threads, static_cast<unsigned>(pool.size()));
      break;
    }
  }
  if (pool.empty()) {  // not even one: the calling thread does the work (no live progress)
    worker();
    if (progress && !error.failed()) report_progress(progress, done.load(), n, error);
    error.rethrow();
    if (cancel && cancel->load()) throw InputError("interrupted");
    return;
  }
  // The calling thread only reports. A callback that throws (a cancelled
  // job's, jobs/job.hpp cancellable) stops the workers like a failed job:
  // they finish their current charge, are joined, and its exception is rethrown.
  auto report = [&] { report_progress(progress, done.load(), n, error); };
  if (progress) {
    while (done.load() < n && !stopped()) {
      report();
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }
  for (auto& th : pool) th.join();
  if (progress && !error.failed()) report();
  error.rethrow();
  if (cancel && cancel->load()) throw InputError("interrupted");
}

}  // namespace krbms
