#include "visibility_order.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>

namespace hpv {

namespace {

// The slab (brick index along axis a) that holds voxel coordinate u, clamped to the grid.
int slab_of(const BrickGrid& bg, int a, double u) {
  int k = 0;
  while (k + 1 < bg.count[a] && u >= bg.boundary(a, k + 1)) ++k;
  return k;
}

}  // namespace

std::vector<int> brick_visibility_order(const BrickGrid& bg, const Camera& cam) {
  const RayGen<double> rg = make_raygen<double>(cam);
  const Grid& g = bg.grid;
  std::array<int, 3> eye_slab{0, 0, 0};
  const double eye[3] = {(rg.eye.x - g.origin.x) / g.spacing.x, (rg.eye.y - g.origin.y) / g.spacing.y,
                         (rg.eye.z - g.origin.z) / g.spacing.z};
  const double dir[3] = {rg.forward.x, rg.forward.y, rg.forward.z};
  for (int a = 0; a < 3; ++a) eye_slab[a] = slab_of(bg, a, eye[a]);
  auto key = [&](int id, int a) {
    const int k = bg.coords(id)[a];
    if (rg.ortho) return dir[a] >= 0 ? k : bg.count[a] - 1 - k;
    return std::abs(k - eye_slab[a]);
  };
  std::vector<int> ids(bg.brick_count());
  std::iota(ids.begin(), ids.end(), 0);
  std::sort(ids.begin(), ids.end(), [&](int p, int q) {
    for (int a = 0; a < 3; ++a)
      if (key(p, a) != key(q, a)) return key(p, a) < key(q, a);
    return p < q;
  });
  std::vector<int> position(ids.size());
  for (std::size_t i = 0; i < ids.size(); ++i) position[ids[i]] = int(i);
  return position;
}

}  // namespace hpv
