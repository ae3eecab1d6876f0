// The pieces of the pair exchange (exchange.cpp's header comment) that the CPU exchange and the
// slot-array exchange of the GPU path (slot_arrays.h) share, so both decide alike.
#pragma once
#include <cstdint>

#include "core/hd.h"

namespace hpv::lccvd {

// Relative margin an exchange must gain (in units of D^2): far above double rounding, so an
// exchange cannot be undone by rounding and the iteration cannot cycle.
constexpr double kGainEps = 1e-9;

// Bounding-sphere criterion with radius bounds ri, rj at distance `dist`: false when no swap
// (dist >= ri + rj) and no capacity-permitted move (dist >= 2 r of the giving side) can gain.
HPV_HD bool bounds_allow_exchange(double dist, double ri, double rj, std::uint32_t ni, std::uint32_t nj,
                                  std::uint32_t cmin, std::uint32_t cmax) {
  if (dist < (ri + rj) * (1 + 1e-12)) return true;
  if (ni > cmin && nj < cmax && 2 * ri > dist) return true;
  if (nj > cmin && ni < cmax && 2 * rj > dist) return true;
  return false;
}

// What a pair may still do once both sides' largest projections P (of i onto u) and Q (of j onto
// -u) are known, and the projection thresholds above which a point is a candidate.
struct ExchangeScope {
  bool any = false;
  double thr_i = 0, thr_j = 0;
};

HPV_HD ExchangeScope exchange_scope(double P, double Q, double dist, std::uint32_t ni, std::uint32_t nj,
                                    std::uint32_t cmin, std::uint32_t cmax) {
  const double tol = kGainEps * dist;
  const bool free_ij = ni > cmin && nj < cmax, free_ji = nj > cmin && ni < cmax;
  const bool can_swap = ni > 0 && nj > 0 && P + Q > dist + tol;
  const bool can_ij = free_ij && P > 0.5 * dist + tol, can_ji = free_ji && Q > 0.5 * dist + tol;
  ExchangeScope s;
  s.any = can_swap || can_ij || can_ji;
  const double inf = 1e300;
  s.thr_i = hmin(can_swap ? dist - Q + tol : inf, can_ij ? 0.5 * dist + tol : inf);
  s.thr_j = hmin(can_swap ? dist - P + tol : inf, can_ji ? 0.5 * dist + tol : inf);
  return s;
}

// A point-for-point swap of the next candidates (projections p, q, largest first) still gains.
HPV_HD bool swap_gains(double p, double q, double dist) { return p + q > dist + kGainEps * dist; }
// Moving the next candidate (projection p) into a free slot of the other site still gains and
// keeps both capacities (`from` holding nf - moved points, `to` nt + moved).
HPV_HD bool move_gains(double p, double dist, std::uint32_t nf, std::uint32_t nt, std::uint32_t moved,
                       std::uint32_t cmin, std::uint32_t cmax) {
  return p > 0.5 * dist + kGainEps * dist && nf - moved > cmin && nt + moved < cmax;
}

}  // namespace hpv::lccvd
