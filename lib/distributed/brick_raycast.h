// The part of one ray that a brick owns (thesis Sec. 7.2, sort-last): the ray's segments are
// the whole volume's (RayMarch over the volume box, so every brick puts samples exactly where
// the single-process renderer does), and a brick integrates those whose midpoints it owns.
// The owned segments are consecutive. The fragment keeps the index of the first: tests check with
// it that the bricks' visibility order (visibility_order.h) is every ray's order.
#pragma once
#include <cstdint>

#include "core/raycast.h"
#include "distributed/brick_grid.h"

namespace hpv {

template <class R>
struct BrickFragment {
  Vec4<R> rgba{R(0), R(0), R(0), R(0)};  // premultiplied colour, opacity 1 - transmittance
  std::int64_t first = -1;               // index of the first owned segment; -1: none
};

// Early termination stops at the brick's own accumulated opacity: the bricks in front are
// rendered elsewhere at the same time. Against the single-process image a pixel then differs by
// at most (1 - ert) times its colour (the contribution the single ray skipped), and not at all
// with ert = 1.
template <class R, class Vol, class TF>
HPV_HD BrickFragment<R> integrate_ray_brick(const Vol& vol, const TF& tf, Vec3<R> o, Vec3<R> d, const RayParams& p,
                                            const BrickOwnership<R>& own, Vec3<R> brick_min, Vec3<R> brick_max,
                                            RayStats* stats) {
  BrickFragment<R> f;
  RayMarch<R> m;
  if (!m.begin(o, d, p)) return f;
  // Candidate segments from the ray's interval in the brick's box, widened by a step on each
  // side so that rounding cannot lose one; ownership decides each candidate.
  const Vec3<R> pad(m.step, m.step, m.step);
  R b0, b1;
  if (!intersect_box(o, d, brick_min - pad, brick_max + pad, &b0, &b1)) return f;
  std::int64_t i = hmax(std::int64_t(0), std::int64_t(hfloor((b0 - m.t0) / m.step)) - 1);
  const std::int64_t end = hmin(m.n, std::int64_t(hceil((b1 - m.t0) / m.step)) + 1);
  for (; i < end; ++i) {
    const R seg = m.seg_length(i);
    if (!(seg > R(0))) break;
    if (!own.owns(m.midpoint(i, seg))) {
      if (f.first >= 0) break;  // past the brick
      continue;
    }
    if (f.first < 0) f.first = i;
    m.sample_segment(vol, tf, i, seg, p);
    if (m.terminated()) break;
  }
  if (stats) {
    stats->samples += m.taken;
    stats->shaded += m.shaded;
  }
  f.rgba = Vec4<R>(m.c.x, m.c.y, m.c.z, R(1) - m.trans);
  return f;
}

}  // namespace hpv
