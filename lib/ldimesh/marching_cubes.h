// Marching Cubes baseline (Lorensen & Cline 1987) on a regular lattice over a source's domain.
// The case table is generated at start-up from the cube's faces rather than typed in: on a face
// with four crossings the positive corners are kept apart, the same rule for both cells that
// share the face, so the mesh has no cracks (the classic table's ambiguity holes cannot occur).
#pragma once
#include <array>

#include "ldimesh/mesh.h"
#include "ldimesh/source.h"

namespace hpv::ldi {

struct McParams {
  int cells = 64;   // lattice cells along the domain's longest axis (others proportional)
  int threads = 0;  // 0: all; the field is sampled in parallel, the mesh is built serially
};

// Triangles with vertices on lattice edges (linear interpolation of the sampled values),
// oriented so their normal points toward larger values. Memory: two lattice slices.
Mesh marching_cubes(const ScalarSource& src, double iso, const McParams& p);

// Lattice cells per axis McParams::cells gives for a domain.
std::array<int, 3> mc_lattice(const Box& b, int cells);

// Runs MC with a lattice chosen so the triangle count is within `tolerance` (relative) of
// `target` where possible (a few secant steps on cells ~ sqrt(triangles)).
Mesh marching_cubes_matching(const ScalarSource& src, double iso, std::size_t target, double tolerance,
                             int threads, int* cells_used);

}  // namespace hpv::ldi
