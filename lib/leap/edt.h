// Step 3 and 4 of leapgen: feature voxels and their exact Euclidean distance transform.
//
// Feature voxels are the voxels that have a 26-neighbour (inside the box) of another region. The
// distance d_f(c) is the exact Euclidean distance in world units (anisotropic spacing) from the
// centre of voxel c to the nearest feature voxel centre; the outside of the box is not a feature
// (rays end at the box). If no voxel is a feature (the whole volume is one region), d_f = +inf.
//
// Leap value: S(c) = floor((d_f(c) - |spacing|) / leap_unit), clamped to [0, 32767], where
// |spacing| = sqrt(sx^2 + sy^2 + sz^2) is the reach of the trilinear stencil and leap_unit =
// reference_length / 8. Guarantee: every point p within S(c) * leap_unit of c has a trilinear
// stencil made only of voxels of c's region. (A stencil voxel v of p is within |spacing| of p,
// so |v - c| <= S * leap_unit + |spacing| <= d_f(c). If v were in another region, the
// componentwise-monotone 26-connected path from c to v would cross a label change at a voxel u
// with |u - c| <= |v - c|, a feature; so d_f(c) <= |u - c| and equality is the zero-weight
// corner case.) The value is never overestimated.
//
// The EDT is Felzenszwalb & Huttenlocher's separable algorithm ("Distance transforms of sampled
// functions", Theory of Computing 8, 2012): three 1-D lower-envelope passes along x, y and z, each
// linear in the line length and parallel over lines. Instead of squared distances, the passes
// carry the nearest feature itself (its x index after pass 1, its in-slice index after pass 2) in
// 4 bytes a voxel, so the final squared distance is computed exactly like a brute-force search
// would: ((dx*sx)^2 + (dy*sy)^2) + (dz*sz)^2 in double precision.
#pragma once
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "core/volume.h"
#include "leap/lines.h"

namespace hpv::leap {

// Sets mask::kFeature (and uses kTmpA/kTmpB as scratch, cleared afterwards); returns the count.
// The test is separable: a voxel is no feature iff all of its (clipped) 3x3x3 neighbourhood has its
// label, which is checked as rows along x, then 3x3 slices, then the 3x3x3 block.
std::uint64_t mark_features(const Buffer<std::uint32_t>& labels, const Dims& d, Buffer<std::uint8_t>& m,
                            int threads);

// The constants of the leap values of a grid.
struct LeapGeometry {
  double sx = 1, sy = 1, sz = 1;
  double reach = 1;  // |spacing| = sqrt((sx^2 + sy^2) + sz^2)
  double unit = 1;   // leap_unit = reference_length / 8
};
LeapGeometry leap_geometry(const Grid& g);

// S for a squared distance d2 (+inf: no feature), as defined above.
inline std::uint32_t leap_steps(double d2, const LeapGeometry& geo) {
  if (!(d2 < std::numeric_limits<double>::infinity())) return 32767;
  const double t = (std::sqrt(d2) - geo.reach) / geo.unit;
  if (!(t > 0)) return 0;
  if (t >= 32767) return 32767;
  return std::uint32_t(t);  // = floor(t) for t > 0
}

// Squared world distance between voxel offsets, in the order every part of leapgen uses.
inline double squared_distance(long dx, long dy, long dz, const LeapGeometry& geo) {
  const double a = double(dx) * geo.sx, b = double(dy) * geo.sy, c = double(dz) * geo.sz;
  return (a * a + b * b) + c * c;
}

// S of every voxel by the exact EDT of the kFeature voxels of `m`.
Buffer<std::uint32_t> leap_values_edt(const Buffer<std::uint8_t>& m, const Grid& g, int threads);

// S of the kCandidate voxels of `m` (0 elsewhere) by searching Chebyshev shells around each
// candidate until no unvisited voxel can be nearer (exact: the same minimum and the same
// arithmetic as the EDT). Fast when candidates are few and close to features (noisy data, small
// ranges); gives up and returns false once `budget` voxels have been visited.
bool leap_values_local(const Buffer<std::uint8_t>& m, const Grid& g, int threads, std::uint64_t budget,
                       Buffer<std::uint32_t>& out);

// The exact S of the candidates: leap_values_local when candidates are at most 1/256 of the voxels
// and it succeeds within a budget of one visit per voxel, else leap_values_edt.
Buffer<std::uint32_t> leap_values_exact(const Buffer<std::uint8_t>& m, const Grid& g, std::uint64_t candidates,
                                        int threads);

}  // namespace hpv::leap
