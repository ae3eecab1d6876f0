// Wall-clock seconds for the tools' and drivers' phase timings (--stats).
#pragma once
#include <chrono>

namespace hpv {

inline double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

}  // namespace hpv
