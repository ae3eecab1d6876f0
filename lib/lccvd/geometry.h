// The domain of a reduction: per-axis box and periodicity, with the minimum-image convention on
// periodic axes (toroidal distances). Shared by the exchange, the relaxation and the metrics.
// delta and wrap also run on the GPU (lib/cuda/lccvd_kernel.cu), hence HPV_HD and plain arrays.
#pragma once
#include "core/hd.h"
#include "lccvd/particles.h"

namespace hpv::lccvd {

struct Geometry {
  int dim = 3;
  double lo[3] = {0, 0, 0}, len[3] = {0, 0, 0};
  bool periodic[3] = {false, false, false};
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
  // (rint rounds half to even as nearbyint does, and exists on the device.)
  HPV_HD double delta(int a, double from, double to) const {
    double d = to - from;
    // Within half the box (nearly always) rint(d / len) is 0 and d the result: the division is
    // skipped. Zero takes the general path, which turns -0 into +0 (the same bits as before;
    // test LccvdGeometry.DeltaShortcutGivesTheGeneralFormula).
    if (periodic[a] && !(d != 0 && habs(d) < 0.5 * len[a])) d -= len[a] * rint(d / len[a]);
    return d;
  }
  // Wraps a coordinate into [lo, lo + len) on a periodic axis.
  HPV_HD double wrap(int a, double x) const {
    if (!periodic[a]) return x;
    double r = x - lo[a];
    // Already inside (nearly always): the division and floor below would subtract 0. For
    // 0 <= r < len, r / len rounds below 1 (the largest double below len, over len, is at most
    // 1 - 2^-53), so the floor is 0 and these are the general case's bits (the partition wraps
    // every site twice per iteration; test LccvdGeometry.WrapShortcutGivesTheGeneralFormula).
    if (r >= 0 && r < len[a]) return lo[a] + r;
    r -= len[a] * hfloor(r / len[a]);
    if (r >= len[a]) r = 0;
    return lo[a] + r;
  }
};

// The geometry of a site pair (i, j) for an exchange: the unit direction u from i to j (nearest
// image), the distance (0 for coincident sites; u is then left unset), and the re-imaging shift
// that takes a point from i's frame to j's on periodic axes (add shift; 0 elsewhere).
template <int D>
struct PairFrame {
  double u[D], shift[D], dist;
};

template <int D>
HPV_HD PairFrame<D> pair_frame_between(const Geometry& geo, const double* si, const double* sj) {
  PairFrame<D> f;
  double d2 = 0, delta[D];
  for (int a = 0; a < D; ++a) {
    delta[a] = geo.delta(a, si[a], sj[a]);
    f.shift[a] = (sj[a] - si[a]) - delta[a];
    d2 += delta[a] * delta[a];
  }
  f.dist = hsqrt(d2);
  if (f.dist > 0)
    for (int a = 0; a < D; ++a) f.u[a] = delta[a] / f.dist;
  return f;
}

}  // namespace hpv::lccvd
