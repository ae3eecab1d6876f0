#include "lccvd/trace.h"

#include <cstdlib>

#include "core/timing.h"

namespace hpv::lccvd {

std::FILE* trace_file() {
  // Opened on first use and left open for the process: the lines are diagnostics, flushed by
  // the C library at exit (and after each line below).
  static std::FILE* f = [] {
    const char* path = std::getenv("HPV_LCCVD_TRACE");
    return path && *path ? std::fopen(path, "a") : nullptr;
  }();
  return f;
}

PhaseTrace::~PhaseTrace() {
  std::FILE* f = trace_file();
  if (!f) return;
  std::fprintf(f, "{\"phase\": \"%s\", \"s\": %.6f}\n", name_, seconds_since(t0_));
  std::fflush(f);
}

}  // namespace hpv::lccvd
