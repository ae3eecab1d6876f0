// HPV_LCCVD_TRACE=FILE: JSON lines of where a run's time goes, for diagnosis on the GPU machine
// (no profiler there): one line per timed phase of the initialization and of the slot
// exchange's one-time packing, and one per iteration of the slot exchange (exchange_slots.cpp).
// Unset, every call returns at once.
#pragma once
#include <chrono>
#include <cstdio>

namespace hpv::lccvd {

// The open trace file, or nullptr when HPV_LCCVD_TRACE is unset (opened once, appended to).
std::FILE* trace_file();

// Writes {"phase": name, "s": seconds since construction} when destroyed, if tracing.
class PhaseTrace {
 public:
  explicit PhaseTrace(const char* name) : name_(name), t0_(std::chrono::steady_clock::now()) {}
  ~PhaseTrace();
  PhaseTrace(const PhaseTrace&) = delete;
  PhaseTrace& operator=(const PhaseTrace&) = delete;

 private:
  const char* name_;
  std::chrono::steady_clock::time_point t0_;
};

}  // namespace hpv::lccvd
