// Empty-space skipping with macrocells: a grid of bricks of B^3 voxels, each flagged transparent
// when the transfer function gives alpha 0 over the whole value range its samples can take. A ray
// walks the bricks with a 3D DDA (Amanatides & Woo 1987) and samples only the segments whose
// midpoints fall in non-transparent bricks — on the same lattice as the plain integrator, so the
// image equals the plain one exactly (the skipped samples would all have been transparent).
#pragma once
#include <cstdint>

#include "core/raycast.h"

namespace hpv {

struct MacrocellView {
  const std::uint8_t* opaque = nullptr;  // 1 = brick may contribute, 0 = fully transparent
  int bx = 0, by = 0, bz = 0;            // bricks per axis
  Vec3d origin;                          // volume origin
  Vec3d brick_size;                      // world size of a brick (B * spacing)

  HPV_HD bool brick_opaque(int i, int j, int k) const {
    return opaque[(std::size_t(k) * by + j) * std::size_t(bx) + i] != 0;
  }
};

// Integrates one ray, skipping transparent bricks. Stats count only the samples taken.
template <class R, class Vol, class TF>
HPV_HD Vec4<R> integrate_ray_macrocell(const Vol& vol, const TF& tf, const MacrocellView& mc, Vec3<R> o,
                                       Vec3<R> d, const RayParams& p, RayStats* stats) {
  RayMarch<R> m;
  if (m.begin(o, d, p)) {
    // DDA set-up in brick coordinates, from the entry point.
    const int nb[3] = {mc.bx, mc.by, mc.bz};
    int cell[3], stepdir[3];
    R tmax[3], tdelta[3];
    Vec3<R> entry = o + d * m.t0;
    for (int a = 0; a < 3; ++a) {
      R bs = R(mc.brick_size[a]);
      R u = (entry[a] - R(mc.origin[a])) / bs;
      cell[a] = hclamp(int(hfloor(u)), 0, nb[a] - 1);
      if (d[a] > R(0)) {
        stepdir[a] = 1;
        tmax[a] = (R(mc.origin[a]) + R(cell[a] + 1) * bs - o[a]) / d[a];
        tdelta[a] = bs / d[a];
      } else if (d[a] < R(0)) {
        stepdir[a] = -1;
        tmax[a] = (R(mc.origin[a]) + R(cell[a]) * bs - o[a]) / d[a];
        tdelta[a] = -bs / d[a];
      } else {
        stepdir[a] = 0;
        tmax[a] = R(1e30);
        tdelta[a] = R(1e30);
      }
    }
    // One loop over the segments, the DDA advanced inside it: on a GPU every lane of a warp
    // stays in the same loop, and only the short DDA step diverges. (A loop per brick, left
    // when the brick ends, made the warp wait for its slowest lane at every brick boundary:
    // measured on the H100, --skip macrocell took 1.6x the plain kernel's time.) The axes are
    // stepped with explicit branches: indexing the per-axis arrays by a run-time axis would
    // put them in local memory on the GPU. Same samples as before: those whose midpoints lie in
    // opaque bricks.
    auto exit_axis = [&] { return tmax[0] < tmax[1] ? (tmax[0] < tmax[2] ? 0 : 2) : (tmax[1] < tmax[2] ? 1 : 2); };
    int axis = exit_axis();
    R t_exit = hmin(axis == 0 ? tmax[0] : axis == 1 ? tmax[1] : tmax[2], m.t1);
    bool opaque = mc.brick_opaque(cell[0], cell[1], cell[2]);
    std::int64_t i = 0;  // next segment to consider
    while (i < m.n) {
      const R seg = m.seg_length(i);
      if (!(seg > R(0))) break;
      if (m.seg_start(i) + R(0.5) * seg >= t_exit) {
        // The segment's midpoint lies beyond this brick: step to the next brick.
        if (t_exit >= m.t1) break;
        bool inside;
        if (axis == 0) { cell[0] += stepdir[0]; tmax[0] += tdelta[0]; inside = cell[0] >= 0 && cell[0] < nb[0]; }
        else if (axis == 1) { cell[1] += stepdir[1]; tmax[1] += tdelta[1]; inside = cell[1] >= 0 && cell[1] < nb[1]; }
        else { cell[2] += stepdir[2]; tmax[2] += tdelta[2]; inside = cell[2] >= 0 && cell[2] < nb[2]; }
        if (!inside) break;
        axis = exit_axis();
        t_exit = hmin(axis == 0 ? tmax[0] : axis == 1 ? tmax[1] : tmax[2], m.t1);
        opaque = mc.brick_opaque(cell[0], cell[1], cell[2]);
        continue;
      }
      if (!opaque) {
        // Jump past every segment whose midpoint is inside this transparent brick.
        R k = hfloor((t_exit - m.t0) / m.step - R(0.5));
        std::int64_t first_after = std::int64_t(k) + 1;
        while (first_after > i && m.seg_start(first_after - 1) + R(0.5) * m.seg_length(first_after - 1) >= t_exit)
          --first_after;  // guard against rounding at the brick face
        i = first_after > i ? first_after : i + 1;
        continue;
      }
      m.sample_segment(vol, tf, i, seg, p);
      if (m.terminated()) break;
      ++i;
    }
  }
  return m.finish(p, stats);
}

}  // namespace hpv
