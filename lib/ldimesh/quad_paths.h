// Quad conversion, second part of thesis Sec. 5.2.3 (iv): the triangles greedy pairing leaves are
// joined in pairs along the shortest edge-connected path of faces between them (Dijkstra on the
// face graph, centroid distances). Every edge the path crosses is split at a new point of the
// surface: the two end triangles become quads, a quad passed straight becomes two, a quad
// passed around a corner three (with a centre vertex; the quad 2-refinement template of
// Fig. 5.8(d)); then Laplacian smoothing on the surface of the faces made, and quads sharing two
// edges are merged. Valence-improving flips follow in quad_flips.h.
#pragma once
#include <cstddef>

#include "ldimesh/mesh.h"
#include "ldimesh/source.h"

namespace hpv::ldi {

struct QuadPathParams {
  // Paths longer than this (world units, sum of centroid distances) are not searched: the
  // triangle stays.
  double max_path = 0.1;
  // Laplacian smoothing (projected onto the surface) of the corners of the faces made.
  int smooth_iterations = 5;
  double spacing = 0.01;  // LDI pixel size: the farthest a projection may move a point
  int threads = 0;
};

struct QuadPathStats {
  std::size_t triangles_in = 0, paths = 0, triangles_left = 0, vertices_added = 0;
  std::size_t smoothed = 0, refused = 0;  // smoothing moves accepted / refused
  std::size_t merges = 0;  // quads sharing two edges merged
};

// Takes m by value: pass it with std::move where it is not needed after (its arrays are reused).
Mesh split_along_paths(Mesh m, const ScalarSource& src, double iso, const QuadPathParams& p,
                       QuadPathStats* st = nullptr);

}  // namespace hpv::ldi
