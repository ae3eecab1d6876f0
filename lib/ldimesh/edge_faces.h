// The faces at each undirected edge of a mesh that is edited one face at a time (the quad paths
// and the quad flips). Each edge {a, b}, a < b, lives in the row of vertex a, a short list in one
// array with a little room to grow: vertices of nearby indices lie near each other on the
// surface, so passes in vertex or edge-key order read the table nearly sequentially, where a hash
// table of millions of edges costs a cache and TLB miss per lookup.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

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
  EdgeFaceTable(std::size_t nv, const std::vector<std::array<int, 4>>& faces);

  // Counts face `id` (with corners q) at each of its edges; unlink removes it again, and an edge
  // that no face uses any more is dropped.
  void link(int id, const std::array<int, 4>& q);
  void unlink(int id, const std::array<int, 4>& q);

  const EdgeFaces* find(int a, int b) const;
  bool contains(int a, int b) const { return find(a, b) != nullptr; }
  // Rows for the vertices appended to the mesh since (indices up to nv - 1).
  void add_vertices(std::size_t nv);

  // f(a, b, faces) for every edge, a < b, in no particular order.
  template <class F>
  void for_each(F&& f) const {
    for (std::size_t a = 0; a < size_.size(); ++a)
      for (std::uint32_t k = start_[a]; k < start_[a] + size_[a]; ++k) f(int(a), slots_[k].b, slots_[k].faces);
  }
  // The keys ukey(a, b) of all edges, ascending.
  std::vector<std::uint64_t> sorted_keys() const;

 private:
  struct Slot {
    int b;
    EdgeFaces faces;
  };
  EdgeFaces& at(int a, int b);  // inserted empty if absent
  void erase(int a, int b);
  void grow_row(int a);

  std::vector<std::uint32_t> start_, size_, capacity_;
  std::vector<Slot> slots_;
};

}  // namespace hpv::ldi
