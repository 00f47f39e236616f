#include "krbms/study/parallel.hpp"

#include <algorithm>
#include <chrono>

#include "krbms/sim/error.hpp"

namespace krbms {

void parallel_for(std::size_t n, unsigned threads, const std::function<void(std::size_t)>& job,
                  const Progress& progress, const std::atomic<bool>* cancel) {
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
  std::vector<std::thread> pool;
  for (unsigned t = 0; t < threads; ++t) pool.emplace_back(worker);
  // The calling thread only reports. A callback that throws (a cancelled
  // job's, jobs/job.hpp cancellable) stops the workers like a failed job:
  // they finish their current charge, are joined, and its exception is rethrown.
  auto report = [&] {
    try {
      progress(done.load(), n);
    } catch (...) {
      error.capture();
    }
  };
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
