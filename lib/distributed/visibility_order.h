// Front-to-back order of a brick grid for a camera, the order sort-last compositing blends the
// bricks' fragments in.
//
// Why one order serves every pixel: along axis a, a ray leaves the eye's slab of bricks and then
// only moves away from it (rays are straight), so the distance |k_a - e_a| of the slab it is in
// from the eye's slab e_a never decreases; with e_a clamped to the grid, the same holds for an
// eye outside the volume, and for an orthographic camera (parallel rays) the slab index itself
// grows in the direction of the ray. A ray thus visits bricks with every key component
// non-decreasing, so any order that sorts the keys lexicographically lists the bricks of every
// ray in the order the ray meets them. (Owned samples are decided on the ray's own points, which
// follow the same traversal, so the order holds for them too; test
// BrickVisibility.AgreesWithEveryRaysFirstSegments checks it per pixel.)
#pragma once
#include <vector>

#include "core/camera.h"
#include "distributed/brick_grid.h"

namespace hpv {

// position[id]: the brick's place in front-to-back order (0 = first).
std::vector<int> brick_visibility_order(const BrickGrid& bg, const Camera& cam);

}  // namespace hpv
