// Laplacian smoothing that keeps vertices on the isosurface: each step toward the neighbours'
// mean is projected back onto f = iso with the exact source (snap_to_surface), and refused where
// a face would turn against the surface. Used by the combination's quality pass and after the
// quad conversion (thesis Sec. 5.2.3 (iii), (iv)).
#pragma once
#include <algorithm>
#include <array>
#include <cstddef>
#include <limits>
#include <vector>

#include "core/vec.h"
#include "ldimesh/source.h"

namespace hpv::ldi {

// How well triangle (a, b, c) agrees with the surface: the smallest cosine between its normal
// and the gradient normals at its corners (-inf without area). Inline: the smoothing's move
// tests and the flips call it tens of millions of times at --res 512, a fifth of their time.
inline double triangle_agreement(const Vec3d& a, const Vec3d& b, const Vec3d& c, const Vec3d& na,
                                 const Vec3d& nb, const Vec3d& nc) {
  Vec3d n = cross(b - a, c - a);
  double len = length(n);
  if (!(len > 0)) return -std::numeric_limits<double>::infinity();
  n = n * (1 / len);
  return std::min({dot(n, na), dot(n, nb), dot(n, nc)});
}

// Flips, merges and smoothing leave faces at least this close to the surface's orientation
// (about 75 degrees at most between a triangle and the gradient), or no worse than they were.
constexpr double kMinAgreement = 0.25;

struct SurfaceSmoothParams {
  int iterations = 5;
  double lambda = 0.5;    // step toward the neighbours' mean
  double spacing = 0.01;  // the farthest a projection may move a point
  int threads = 0;        // 0: all
};

struct SurfaceSmoothStats {
  std::size_t moved = 0, refused = 0;  // over all iterations
};

// Smooths the `candidate` vertices that are interior (every edge has two faces). `faces` must
// hold every face incident to a candidate (quads or triangles, Mesh conventions); V and N
// (unit gradient normals) are updated. Proposals are computed in parallel (Jacobi) and accepted
// as in vertex order (groups of vertices that share no face in parallel): the result does not
// depend on the thread count.
SurfaceSmoothStats smooth_on_surface(const std::vector<std::array<int, 4>>& faces, const std::vector<char>& candidate,
                                     std::vector<Vec3d>& V, std::vector<Vec3d>& N, const ScalarSource& src,
                                     double iso, const SurfaceSmoothParams& p);

}  // namespace hpv::ldi
