#include "progress.h"

#include <unistd.h>

#include <cstdio>

namespace hpv {

Progress::Progress(std::string label, std::uint64_t total, bool enabled)
    : label_(std::move(label)), total_(total ? total : 1), enabled_(enabled), tty_(::isatty(2) == 1) {
  start_ = last_ = std::chrono::steady_clock::now();
}

Progress::~Progress() {
  if (enabled_) print(done_.load(), true);
}

void Progress::advance(std::uint64_t n) {
  std::uint64_t d = done_.fetch_add(n) + n;
  if (!enabled_) return;
  // Only one thread prints; the others never wait for it.
  std::unique_lock<std::mutex> lock(print_mutex_, std::try_to_lock);
  if (!lock.owns_lock()) return;
  auto now = std::chrono::steady_clock::now();
  double since = std::chrono::duration<double>(now - last_).count();
  if (since < (tty_ ? 0.1 : 5.0)) return;
  last_ = now;
  print(d, false);
}

void Progress::print(std::uint64_t done, bool final) {
  double frac = double(done) / double(total_);
  if (frac > 1) frac = 1;
  double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  if (!final && !tty_ && secs < 5.0) return;
  if (tty_) {
    const int width = 30;
    int filled = int(frac * width);
    std::fprintf(stderr, "\r%s [%.*s%*s] %5.1f%% %6.1fs", label_.c_str(), filled,
                 "==============================", width - filled, "", 100 * frac, secs);
    if (final) std::fputc('\n', stderr);
  } else if (!final || secs >= 5.0) {
    std::fprintf(stderr, "%s: %.1f%% after %.1fs\n", label_.c_str(), 100 * frac, secs);
  }
  std::fflush(stderr);
}

}  // namespace hpv
