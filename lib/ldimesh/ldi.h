// Layered depth images of an isosurface (thesis Sec. 5.2.1): for one axis, orthographic rays
// through the centres of an N x N pixel grid over the domain record every crossing of the
// isovalue with its depth and gradient normal.
#pragma once
#include <cstdint>
#include <vector>

#include "ldimesh/source.h"

namespace hpv::ldi {

struct LdiSample {
  double depth;  // world coordinate along the ray's axis
  Vec3d normal;  // normalized gradient (zero where the gradient vanishes)
};

struct Ldi {
  int axis = 2;  // the rays run along this axis; pixel (i, j) spans axes u = (axis+1)%3, v = (axis+2)%3
  int n = 0;
  Box box;
  // Samples of pixel (i, j) are samples[offsets[j*n+i] .. offsets[j*n+i+1]), by increasing depth.
  std::vector<std::uint32_t> offsets;
  std::vector<LdiSample> samples;

  int u_axis() const { return (axis + 1) % 3; }
  int v_axis() const { return (axis + 2) % 3; }
  double pixel_u() const;  // pixel spacing along u, v
  double pixel_v() const;
  // World position of a sample of pixel (i, j).
  Vec3d position(int i, int j, double depth) const;
};

struct LdiParams {
  int n = 128;
  // Ray step as a fraction of the pixel spacing along the ray axis (sign changes are searched
  // at this step, then refined).
  double step = 0.5;
  int threads = 0;  // 0: all
};

// Deterministic for any thread count (each ray is independent; rows are stored in order).
Ldi build_ldi(const ScalarSource& src, double iso, int axis, const LdiParams& p);

// A ray segment along `axis` at world coordinates (u, v) on the other two axes (u = (axis+1)%3,
// v = (axis+2)%3), from depth t0 to t1: the LDI extension samples of refinement (Sec. 5.2.2 (ii))
// are rays at sub-pixel positions, searched only near the depth their neighbours predict.
struct RaySegment {
  double u, v, t0, t1;
};
// The crossings of each segment (by increasing depth), found exactly as build_ldi's rays find
// them (same step, Lipschitz skipping and Newton refinement). One batch runs in parallel;
// deterministic for any thread count.
std::vector<std::vector<LdiSample>> cast_segments(const ScalarSource& src, double iso, int axis,
                                                  const std::vector<RaySegment>& rays, double step, int threads);

}  // namespace hpv::ldi
