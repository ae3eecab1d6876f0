// Quad conversion, first part of thesis Sec. 5.2.3 (iv): greedy pairing of edge-adjacent
// triangles into the quads with the best quality (ratio of shortest to longest edge), convex
// and nearly planar ones only. Not implemented: Dijkstra splitting of the triangles left over,
// merging of quads sharing two edges, valence flips, Laplacian smoothing.
#pragma once
#include <cstddef>

#include "ldimesh/mesh.h"

namespace hpv::ldi {

struct QuadStats {
  std::size_t triangles_in = 0, pairs = 0, triangles_left = 0;
};

// Takes m by value: pass it with std::move where it is not needed after (its arrays are reused).
Mesh pair_triangles(Mesh m, QuadStats* st = nullptr);

}  // namespace hpv::ldi
