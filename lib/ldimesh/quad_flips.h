// Valence-improving quad edge flips (thesis Sec. 5.2.3 (iv), after the quad paths): two quads
// sharing an edge form a hexagon, whose middle edge can turn to either other diagonal; a turn is
// made where it brings the valences of the six vertices closer to four (sum of squared
// deviations), keeps both quads convex and oriented with the surface, and adds no existing edge.
#pragma once
#include <cstddef>

#include "ldimesh/mesh.h"
#include "ldimesh/source.h"

namespace hpv::ldi {

struct QuadFlipStats {
  std::size_t flips = 0;
  std::size_t irregular_before = 0, irregular_after = 0;  // interior vertices of valence != 4
};

// Flips in edge order, passes until none improves (at most `passes`). Triangles and border
// vertices stay as they are.
void flip_quads_for_valence(Mesh& m, const ScalarSource& src, int passes = 4, QuadFlipStats* st = nullptr);

}  // namespace hpv::ldi
