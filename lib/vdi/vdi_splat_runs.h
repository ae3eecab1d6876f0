// The CPU splat's unit of work, a run of a list's supersegments (vdi_splat_cpu.cpp), shared
// by the driver and the auto method's cost estimate (vdi_method.cpp).
#pragma once
#include <cmath>
#include <cstdint>

#include "vdi/vdi_splat.h"

namespace hpv {

// Gaps between a list's supersegments that project to at most this many pixels (along x or y)
// stay inside one run: the pixels of such a gap cost a pyramid clip each and yield nothing,
// which is cheaper than a second footprint with its per-row column ranges.
constexpr SplatReal kRunGapPixels = 2;

// Where gp's pyramid axis (the mean of its 4 edges) at depth t projects in the new view; false
// at or behind a perspective eye.
inline bool project_axis(const GenPixel<SplatReal>& gp, const SplatView<SplatReal>& nv, SplatReal t, SplatReal* x,
                         SplatReal* y) {
  const Vec3<SplatReal> P = (gp.base[0] + gp.base[1] + gp.base[2] + gp.base[3] +
                             (gp.dir[0] + gp.dir[1] + gp.dir[2] + gp.dir[3]) * t) * SplatReal(0.25);
  if (nv.ortho) {
    *x = P.x;
    *y = P.y;
    return true;
  }
  if (!(P.z > nv.min_z)) return false;
  *x = P.x / P.z;
  *y = P.y / P.z;
  return true;
}

// Whether the gap between depths t0 < t1 of gp's pyramid is short enough in the new view to
// stay inside a run (kRunGapPixels); a gap reaching to or behind a perspective eye is not.
inline bool short_gap(const GenPixel<SplatReal>& gp, const SplatView<SplatReal>& nv, SplatReal t0, SplatReal t1) {
  SplatReal x0, y0, x1, y1;
  if (!project_axis(gp, nv, t0, &x0, &y0) || !project_axis(gp, nv, t1, &x1, &y1)) return false;
  return std::fabs(x1 - x0) <= kRunGapPixels && std::fabs(y1 - y0) <= kRunGapPixels;
}

// Calls run(first, count) for the runs of list [0, n) of gp, in order.
template <class Run>
void for_each_run(const GenPixel<SplatReal>& gp, const SplatView<SplatReal>& nv, const Supersegment* list,
                  std::uint32_t n, Run&& run) {
  std::uint32_t first = 0;
  for (std::uint32_t k = 1; k <= n; ++k)
    if (k == n || !short_gap(gp, nv, SplatReal(list[k - 1].t_back), SplatReal(list[k].t_front))) {
      run(first, k - first);
      first = k;
    }
}

// The footprint of the frustum holding a run's supersegments list[0, count).
inline Footprint<SplatReal> run_footprint(const GenPixel<SplatReal>& gp, const SplatView<SplatReal>& nv,
                                          const Supersegment* list, std::uint32_t count) {
  return frustum_footprint(gp, nv, SplatReal(list[0].t_front), SplatReal(list[count - 1].t_back));
}

}  // namespace hpv
