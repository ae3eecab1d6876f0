// The faces at each undirected edge of a mesh that is edited one face at a time (the quad paths
// and the quad flips), kept in the per-vertex rows of edge_rows.h.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "ldimesh/edge_rows.h"

namespace hpv::ldi {

// The faces of an edge (the first two linked; n counts all, so n != 2 marks a border or a
// non-manifold edge).
struct EdgeFaces {
  int f[2] = {-1, -1};
  int n = 0;
};

class EdgeFaceTable {
 public:
  // Rows for vertices 0 .. nv - 1, sized for the edges of `faces` (which are not linked yet).
  EdgeFaceTable(std::size_t nv, const std::vector<std::array<int, 4>>& faces) : rows_(nv, faces) {}

  // Counts face `id` (with corners q) at each of its edges; unlink removes it again, and an edge
  // that no face uses any more is dropped.
  void link(int id, const std::array<int, 4>& q);
  void unlink(int id, const std::array<int, 4>& q);

  const EdgeFaces* find(int a, int b) const { return rows_.find(a, b); }
  bool contains(int a, int b) const { return rows_.contains(a, b); }
  // Rows for the vertices appended to the mesh since (indices up to nv - 1).
  void add_vertices(std::size_t nv) { rows_.add_vertices(nv); }

  // f(a, b, faces) for every edge, a < b, in no particular order.
  template <class F>
  void for_each(F&& f) const {
    rows_.for_each(f);
  }
  // The keys ukey(a, b) of all edges, ascending.
  std::vector<std::uint64_t> sorted_keys() const { return rows_.sorted_keys(); }

 private:
  EdgeRows<EdgeFaces> rows_;
};

}  // namespace hpv::ldi
