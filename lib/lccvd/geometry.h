// The domain of a reduction: per-axis box and periodicity, with the minimum-image convention on
// periodic axes (toroidal distances). Shared by the exchange, the relaxation and the metrics.
#pragma once
#include <array>
#include <cmath>

#include "lccvd/particles.h"

namespace hpv::lccvd {

struct Geometry {
  int dim = 3;
  std::array<double, 3> lo{0, 0, 0}, len{0, 0, 0};
  std::array<bool, 3> periodic{false, false, false};
  bool any_periodic = false;

  static Geometry from(const Particles& p) {
    Geometry g;
    g.dim = p.dim;
    for (int a = 0; a < 3; ++a) {
      g.lo[a] = p.box.lo[a];
      g.len[a] = p.box.hi[a] - p.box.lo[a];
      g.periodic[a] = p.box.known && p.box.periodic[a] && a < p.dim;
    }
    g.any_periodic = g.periodic[0] || g.periodic[1] || g.periodic[2];
    return g;
  }
  // Difference b - a of coordinates along axis `a`, the nearest image on periodic axes.
  double delta(int a, double from, double to) const {
    double d = to - from;
    if (periodic[a]) d -= len[a] * std::nearbyint(d / len[a]);
    return d;
  }
  // Wraps a coordinate into [lo, lo + len) on a periodic axis.
  double wrap(int a, double x) const {
    if (!periodic[a]) return x;
    double r = x - lo[a];
    r -= len[a] * std::floor(r / len[a]);
    if (r >= len[a]) r = 0;
    return lo[a] + r;
  }
};

}  // namespace hpv::lccvd
