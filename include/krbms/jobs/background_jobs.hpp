// A background worker for side jobs (krbms reproduce draws its figures with
// it while the charges of the next experiments run).
#pragma once
#include <condition_variable>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace krbms {

/// Runs jobs on a background thread while the caller goes on (the gnuplot
/// runs of finished experiments overlap the next experiments' charges);
/// finish() helps with what is left, waits for the rest and rethrows the
/// first job's exception. Destroyed unfinished, it drops the queued jobs and
/// waits only for the running one.
class BackgroundJobs {
 public:
  BackgroundJobs() : worker_([this] { work(false); }) {}
  BackgroundJobs(const BackgroundJobs&) = delete;
  BackgroundJobs& operator=(const BackgroundJobs&) = delete;
  ~BackgroundJobs() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      queue_.clear();
      closed_ = true;
    }
    wake_.notify_all();
    if (worker_.joinable()) worker_.join();
  }
  void push(std::vector<std::function<void()>> jobs) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (auto& j : jobs) queue_.push_back(std::move(j));
    }
    wake_.notify_all();
  }
  void finish() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      closed_ = true;
    }
    wake_.notify_all();
    work(true);
    if (worker_.joinable()) worker_.join();
    if (error_) std::rethrow_exception(error_);
  }

 private:
  void work(bool helper) {
    for (;;) {
      std::function<void()> job;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        if (!helper) wake_.wait(lock, [this] { return closed_ || !queue_.empty(); });
        if (queue_.empty() || error_) return;
        job = std::move(queue_.front());
        queue_.pop_front();
      }
      try {
        job();
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex_);
        if (!error_) error_ = std::current_exception();
      }
    }
  }
  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::function<void()>> queue_;
  bool closed_ = false;
  std::exception_ptr error_;
  std::thread worker_;  // last: starts after the members it uses
};

}  // namespace krbms
