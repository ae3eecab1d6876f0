// Marching Cubes baseline (Lorensen & Cline 1987) on a regular lattice over a source's domain.
// The case table is generated at start-up from the cube's faces rather than typed in: on a face
// with four crossings the positive corners are kept apart, the same rule for both cells that
// share the face, so the mesh has no cracks (the classic table's ambiguity holes cannot occur).
#pragma once
#include <array>
#include <vector>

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

// The lattice of McParams::cells over a box: n cells per axis from lo with spacing h (per axis,
// so that the lattice ends exactly on the box). Both lattice baselines, ours and OpenVDB's
// (vdb_mesh.h), sample these points, so their meshes are comparable.
struct McLattice {
  std::array<int, 3> n;
  Vec3d lo, h;
  Vec3d point(int i, int j, int k) const { return {lo.x + i * h.x, lo.y + j * h.y, lo.z + k * h.z}; }
};
McLattice make_mc_lattice(const Box& b, int cells);
// The source's values at the lattice points of slice k, out[j * (n[0] + 1) + i].
void sample_mc_slice(const ScalarSource& src, const McLattice& L, int k, std::vector<double>& out, int threads);

// The lattice isosurface baselines: our Marching Cubes, or OpenVDB's tools::volumeToMesh.
enum class LatticeMethod { mc, vdb };
Mesh lattice_mesh(const ScalarSource& src, double iso, const McParams& p, LatticeMethod method);

// Runs `method` with a lattice chosen so the triangle count is within `tolerance` (relative) of
// `target` where possible (a few secant steps on cells ~ sqrt(triangles)).
Mesh marching_cubes_matching(const ScalarSource& src, double iso, std::size_t target, double tolerance,
                             int threads, int* cells_used, LatticeMethod method = LatticeMethod::mc);

}  // namespace hpv::ldi
