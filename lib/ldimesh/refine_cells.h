// The cell structure of refinement (refine.h): vertices with integer lattice coordinates on their
// LDI's pixel grid (pixel index * 2^levels), leaf cells, shared edge midpoints, the
// 1-level-difference pass and the triangle templates.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "ldimesh/flat_map.h"
#include "ldimesh/ldi.h"
#include "ldimesh/mesh.h"
#include "ldimesh/refine.h"

namespace hpv::ldi::refine {

struct RefineVertex {
  int axis = 0;
  long U = 0, V = 0;   // lattice coordinates
  bool valid = true;   // on the surface; invalid: an interpolated stand-in whose faces are dropped
  Vec3d normal;
};

struct Cell {
  std::array<int, 4> c;  // corners in the face's (oriented) order
  int axis = 0, level = 0;
  bool grown = false;    // descends from a cell grown across an open edge
  int center = -1;       // the centre sample, once requested
};

// World <-> lattice of the LDIs.
struct Lattice {
  const std::vector<Ldi>* ldis = nullptr;
  std::array<int, 3> of_axis{-1, -1, -1};  // index into ldis
  long scale = 1;                           // lattice units per pixel
  const Ldi& ldi(int axis) const { return (*ldis)[of_axis[axis]]; }
  double u(int axis, long U) const;  // world coordinate on the LDI's u / v axis
  double v(int axis, long V) const;
  double pixel(int axis) const;      // the larger pixel spacing
  Vec3d position(int axis, long U, long V, double depth) const;
};

struct CellMesh {
  std::vector<Vec3d> pos;
  std::vector<RefineVertex> vert;
  std::vector<Cell> leaves;
  // ukey(a, b) -> the vertex halving edge a-b (millions at N = 512: open addressing, never iterated
  // in an order that matters).
  FlatMap<int> midpoint;
  int add_vertex(const Vec3d& p, const RefineVertex& v);
  int midpoint_of(int a, int b) const;  // -1 if the edge is not split
};

// The preview's quads as level-0 cells (each must be one pixel square of its LDI).
CellMesh cells_from_preview(const Mesh& preview, const std::vector<int>& face_axes, const Lattice& lat,
                            const ScalarSource& src);

// Marks further leaves until no leaf would neighbour one more than a level finer, or hold three
// or more hanging midpoints (which no template covers); `marked` grows to a fixpoint, the same
// for any marking order and thread count. Returns how many it added.
std::size_t balance(const CellMesh& cm, int levels, std::vector<char>& marked, int threads);

// Replaces each marked leaf by its four children; its centre and edge midpoints must exist.
void split_marked(CellMesh& cm, const std::vector<char>& marked);

struct Emitted {
  std::vector<std::array<int, 4>> faces;
  std::vector<int> axes;
  std::vector<char> grown;
};
// The faces of the leaves: the quad itself where no edge is split, else one of the templates
// (one hanging midpoint: 3 triangles; two on adjacent edges: 4 triangles; two on opposite
// edges: 2 quads). Faces with an invalid vertex are dropped (counted in *dropped).
Emitted emit_faces(const CellMesh& cm, std::size_t* dropped);

}  // namespace hpv::ldi::refine
