#include "brick_grid.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/error.h"

namespace hpv {

std::array<int, 3> BrickGrid::owned_lo(int id) const {
  const auto c = coords(id);
  return {boundary(0, c[0]), boundary(1, c[1]), boundary(2, c[2])};
}

std::array<int, 3> BrickGrid::owned_hi(int id) const {
  const auto c = coords(id);
  return {boundary(0, c[0] + 1), boundary(1, c[1] + 1), boundary(2, c[2] + 1)};
}

std::array<int, 3> BrickGrid::stored_lo(int id) const {
  auto lo = owned_lo(id);
  for (int& v : lo) v = std::max(0, v - ghost);
  return lo;
}

std::array<int, 3> BrickGrid::stored_hi(int id) const {
  auto hi = owned_hi(id);
  for (int a = 0; a < 3; ++a) hi[a] = std::min(grid.dims[a], hi[a] + ghost);
  return hi;
}

std::uint64_t BrickGrid::stored_voxels(int id) const {
  const auto lo = stored_lo(id), hi = stored_hi(id);
  return std::uint64_t(hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
}

Vec3d BrickGrid::box_min(int id) const {
  const auto lo = owned_lo(id);
  return grid.origin + Vec3d(lo[0] * grid.spacing.x, lo[1] * grid.spacing.y, lo[2] * grid.spacing.z);
}

Vec3d BrickGrid::box_max(int id) const {
  const auto hi = owned_hi(id);
  return grid.origin + Vec3d(hi[0] * grid.spacing.x, hi[1] * grid.spacing.y, hi[2] * grid.spacing.z);
}

Vec3d BrickGrid::center_in_bricks(int id) const {
  const auto c = coords(id);
  return {c[0] + 0.5, c[1] + 0.5, c[2] + 0.5};
}

std::vector<Vec3d> BrickGrid::centers_in_bricks() const {
  std::vector<Vec3d> c(brick_count());
  for (int i = 0; i < brick_count(); ++i) c[i] = center_in_bricks(i);
  return c;
}

namespace {

// How far from a cube a brick of this factorization is: the ratio of its longest to its
// shortest side in world units.
double aspect_of(const Grid& g, const std::array<int, 3>& c) {
  const Vec3d e = g.extent();
  const double s[3] = {e.x / c[0], e.y / c[1], e.z / c[2]};
  return *std::max_element(s, s + 3) / *std::min_element(s, s + 3);
}

}  // namespace

BrickGrid make_brick_grid(const Grid& g, int bricks, int ghost) {
  g.validate("volume");
  require(bricks >= 1, "--bricks", "must be at least 1 (got " + std::to_string(bricks) + ")");
  require(ghost >= 0 && ghost <= 4, "ghost", "must lie in [0, 4] voxels");
  BrickGrid best;
  best.grid = g;
  best.ghost = ghost;
  double best_aspect = INFINITY;
  for (int cx = 1; cx <= bricks; ++cx) {
    if (bricks % cx) continue;
    for (int cy = 1; cy <= bricks / cx; ++cy) {
      if ((bricks / cx) % cy) continue;
      const std::array<int, 3> c{cx, cy, bricks / cx / cy};
      // Bricks thinner than 2 voxels own less than they store and cannot be cut further.
      if (c[0] * 2 > g.dims[0] || c[1] * 2 > g.dims[1] || c[2] * 2 > g.dims[2]) continue;
      const double a = aspect_of(g, c);
      if (a < best_aspect - 1e-12) {
        best_aspect = a;
        best.count = c;
      }
    }
  }
  if (!std::isfinite(best_aspect))
    throw InputError("--bricks: " + std::to_string(bricks) + " bricks cannot cut a " + std::to_string(g.dims[0]) + "x" +
                     std::to_string(g.dims[1]) + "x" + std::to_string(g.dims[2]) +
                     " volume into bricks at least 2 voxels thick along every axis (choose a count with other factors, or fewer)");
  return best;
}

}  // namespace hpv
