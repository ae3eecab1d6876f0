// OpenVDB's Marching Cubes variant as the second lattice baseline (issue 5: "our own, or
// OpenVDB's tools::volumeToMesh; the benchmark should show both"). The source is sampled on the
// lattice our Marching Cubes uses for the same cell count (make_mc_lattice) into a dense
// openvdb::FloatGrid, and volumeToMesh (adaptivity 0) meshes it: one vertex per cell and edge
// group (the average of its edges' linear crossings, so vertices lie inside the cells, not on
// lattice edges), one quad per lattice edge with a sign change.
// Built from vdb_mesh_vdb.cpp with OpenVDB; vdb_mesh_vdb_missing.cpp refuses otherwise.
#pragma once
#include <cstddef>

#include "ldimesh/marching_cubes.h"
#include "ldimesh/mesh.h"
#include "ldimesh/source.h"

namespace hpv::ldi {

// Whether this build has OpenVDB (otherwise vdb_volume_to_mesh throws InputError).
bool vdb_mesh_available();

// Lattice points a dense grid may hold: the dense copy and the grid's leaves take about
// 8 bytes a point (1025^3 points: about 9 GB), where our Marching Cubes keeps two slices.
constexpr double kVdbMaxLatticePoints = 1025.0 * 1025.0 * 1025.0;

// Triangles in the source's world coordinates, counter-clockwise seen from larger values (as
// marching_cubes): each quad of volumeToMesh is split along its shorter diagonal. Faces of the
// cells outside the lattice (OpenVDB's background beyond the box) are dropped, so the surface
// stays open where it leaves the domain, as ours does. p.threads bounds OpenVDB's TBB threads.
// InputError if the lattice has more than kVdbMaxLatticePoints points.
Mesh vdb_volume_to_mesh(const ScalarSource& src, double iso, const McParams& p);

}  // namespace hpv::ldi
