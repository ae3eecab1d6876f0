// The iteration control of (B), shared by the CPU exchange (exchange.cpp) and the slot-array
// exchange of the GPU path (exchange_slots.cpp): statistics, energy history, progress and the
// stop rules (a displacement cycle without an exchange, --tolerance, --time-limit,
// --max-iterations).
#pragma once
#include <chrono>
#include <cstdint>
#include <memory>

#include "lccvd/lccvd.h"

namespace hpv {
class Progress;
}

namespace hpv::lccvd {

// What the pairs of one group (or of all groups, summed in group order) did in one iteration.
struct GroupStats {
  std::uint64_t exchanged = 0, checked = 0, pruned = 0, stable = 0;
  GroupStats& operator+=(const GroupStats& o) {
    exchanged += o.exchanged;
    checked += o.checked;
    pruned += o.pruned;
    stable += o.stable;
    return *this;
  }
};

// Usage: loop.start(energy); while (loop.more(S)) { ...one iteration...; loop.finish(stats, energy); }
class ExchangeLoop {
 public:
  ExchangeLoop(const Params& p, int dim, StepStats* st);
  ~ExchangeLoop();
  void start(double energy);            // the energy before the first iteration
  bool more(std::size_t sites);         // false once a stop rule (or the iteration limit) holds
  bool finish(const GroupStats& s, double energy);  // after an iteration; true: stop
  int iteration() const { return iteration_; }

 private:
  using Clock = std::chrono::steady_clock;
  const Params& p_;
  StepStats* st_;
  int cycle_, quiet_ = 0, iteration_ = 0;
  bool done_ = false;
  Clock::time_point t0_;
  std::unique_ptr<Progress> progress_;
};

}  // namespace hpv::lccvd
