#pragma once
/// \file
/// Progress on stderr for long runs: stage, percent and ETA, at most a few lines per second,
/// silent when quiet. Thread-safe `advance` so TBB loops can report.

#include <atomic>
#include <chrono>
#include <cstdio>
#include <mutex>
#include <string>

namespace sweepmap {

class Progress {
 public:
  /// `total` units of work in stage `stage`; nothing is printed when `quiet`.
  Progress(std::string stage, std::size_t total, bool quiet)
      : stage_(std::move(stage)), total_(total), quiet_(quiet), start_(Clock::now()) {}
  ~Progress() { finish(); }
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  /// Adds `n` finished units; prints when at least 0.5 s passed since the last line.
  void advance(std::size_t n = 1) {
    const std::size_t done = done_.fetch_add(n) + n;
    if (quiet_) return;
    const auto now = Clock::now();
    std::unique_lock lock(mutex_, std::try_to_lock);
    if (!lock.owns_lock() || now - last_ < std::chrono::milliseconds(500)) return;
    last_ = now;
    print(done, now, false);
  }

  bool quiet() const { return quiet_; }

  /// Prints the closing line once (also called by the destructor).
  void finish() {
    if (quiet_ || finished_.exchange(true)) return;
    std::lock_guard lock(mutex_);
    print(done_.load(), Clock::now(), true);
  }

 private:
  using Clock = std::chrono::steady_clock;

  void print(std::size_t done, Clock::time_point now, bool final) {
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    const double frac = total_ ? static_cast<double>(done) / total_ : 1.0;
    if (final) {
      std::fprintf(stderr, "[%s] done in %.1f s\n", stage_.c_str(), elapsed);
    } else if (frac > 0.0) {
      std::fprintf(stderr, "[%s] %5.1f %%  ETA %.0f s\n", stage_.c_str(), 100.0 * frac,
                   elapsed * (1.0 - frac) / frac);
    }
  }

  std::string stage_;
  std::size_t total_;
  bool quiet_;
  Clock::time_point start_;
  Clock::time_point last_ = start_;
  std::atomic<std::size_t> done_{0};
  std::atomic<bool> finished_{false};
  std::mutex mutex_;
};

}  // namespace sweepmap
