// Progress on stderr for long work: a bar on a terminal, a line every few seconds otherwise
// (job logs), nothing with --quiet. advance() is safe to call from OpenMP threads.
#pragma once
#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace hpv {

class Progress {
 public:
  Progress(std::string label, std::uint64_t total, bool enabled);
  ~Progress();  // finishes the line
  void advance(std::uint64_t n = 1);

 private:
  void print(std::uint64_t done, bool final);
  std::string label_;
  std::uint64_t total_;
  bool enabled_, tty_;
  std::atomic<std::uint64_t> done_{0};
  std::mutex print_mutex_;
  std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace hpv
