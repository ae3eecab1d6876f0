// The volume cut into a regular grid of bricks for the distributed renderer (thesis Sec. 7.2):
// brick boundaries at floor(k * n / count) voxels along each axis, so the bricks of an axis
// differ in size by at most one voxel and every requested brick exists.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "core/hd.h"
#include "core/vec.h"
#include "core/volume.h"

namespace hpv {

struct BrickGrid {
  Grid grid;                    // the whole volume's
  std::array<int, 3> count{1, 1, 1};  // bricks per axis
  int ghost = 1;                // voxels kept around each brick: 1 for trilinear, 2 with gradients

  int brick_count() const { return count[0] * count[1] * count[2]; }
  std::array<int, 3> coords(int id) const { return {id % count[0], (id / count[0]) % count[1], id / (count[0] * count[1])}; }
  // First voxel of brick k along axis a (k = count[a]: the axis's voxel count).
  int boundary(int a, int k) const { return int(std::int64_t(k) * grid.dims[a] / count[a]); }
  // The voxels the brick owns, [lo, hi) per axis, and the ones it stores (with the ghost layer).
  std::array<int, 3> owned_lo(int id) const;
  std::array<int, 3> owned_hi(int id) const;
  std::array<int, 3> stored_lo(int id) const;
  std::array<int, 3> stored_hi(int id) const;
  std::uint64_t stored_voxels(int id) const;
  // The world box of the owned voxels.
  Vec3d box_min(int id) const;
  Vec3d box_max(int id) const;
  // Brick centre in brick-index units (i + 0.5, ...): the positions the distribution spreads.
  Vec3d center_in_bricks(int id) const;
  std::vector<Vec3d> centers_in_bricks() const;
};

// Factors `bricks` into count_x * count_y * count_z with bricks as close to cubes (in voxels)
// as possible. Throws InputError if bricks < 1 or a brick would be thinner than 2 voxels.
// ghost: 1 without shading (trilinear reads the next voxel), 2 with it (central differences
// one voxel further).
BrickGrid make_brick_grid(const Grid& g, int bricks, int ghost);

// Which brick owns a sample: the one whose owned voxels contain the sample's position, the
// bricks of the volume's faces extended outwards (positions rounded just outside the box still
// have an owner). Evaluated in the ray's precision R by every rank with the same expression, so
// exactly one brick owns each sample.
template <class R>
struct BrickOwnership {
  Vec3<R> origin, inv_spacing;  // the whole volume's
  Vec3<R> lo, hi;               // owned voxel range [lo, hi) of the brick, in voxel units
  bool open_lo[3], open_hi[3];  // faces on the volume's boundary: unbounded

  HPV_HD bool owns(Vec3<R> p) const {
    for (int a = 0; a < 3; ++a) {
      const R u = (p[a] - origin[a]) * inv_spacing[a];
      if (!open_lo[a] && u < lo[a]) return false;
      if (!open_hi[a] && !(u < hi[a])) return false;
    }
    return true;
  }
};

template <class R>
BrickOwnership<R> brick_ownership(const BrickGrid& bg, int id) {
  BrickOwnership<R> o;
  o.origin = Vec3<R>(bg.grid.origin);
  o.inv_spacing = Vec3<R>(R(1 / bg.grid.spacing.x), R(1 / bg.grid.spacing.y), R(1 / bg.grid.spacing.z));
  const auto c = bg.coords(id);
  const auto lo = bg.owned_lo(id), hi = bg.owned_hi(id);
  o.lo = Vec3<R>(R(lo[0]), R(lo[1]), R(lo[2]));
  o.hi = Vec3<R>(R(hi[0]), R(hi[1]), R(hi[2]));
  for (int a = 0; a < 3; ++a) {
    o.open_lo[a] = c[a] == 0;
    o.open_hi[a] = c[a] == bg.count[a] - 1;
  }
  return o;
}

}  // namespace hpv
