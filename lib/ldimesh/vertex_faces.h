// The faces at each vertex of a mesh whose merge passes edit them one at a time (the quad
// paths' double-neighbour merges, the sewing's 3-to-1 merges): each row in face order, all
// rows in one array. Those passes only drop faces from rows and put at most as many back, so
// rows never outgrow their room: no list per vertex to allocate for a million vertices.
#pragma once
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace hpv::ldi {

class VertexFaces {
 public:
  // Rows for vertices 0 .. nv - 1; for_each_corner(visit) calls visit(face, vertex) for every
  // corner of every face, faces in increasing order.
  template <class ForEachCorner>
  VertexFaces(std::size_t nv, ForEachCorner&& for_each_corner) : start_(nv + 1, 0), size_(nv, 0) {
    for_each_corner([&](int, int v) { ++start_[v + 1]; });
    for (std::size_t v = 0; v < nv; ++v) start_[v + 1] += start_[v];
    faces_.resize(start_[nv]);
    for_each_corner([&](int f, int v) { faces_[start_[v] + size_[v]++] = f; });
  }

  std::size_t size(int v) const { return size_[v]; }
  int at(int v, std::size_t i) const { return faces_[start_[v] + i]; }

  // Drops every entry f of v's row, keeping the order of the others.
  void erase_all(int v, int f) {
    int* row = &faces_[start_[v]];
    size_[v] = std::uint32_t(std::remove(row, row + size_[v], f) - row);
  }
  // Drops the first entry f of v's row (which must hold one), keeping the order of the others.
  void erase_first(int v, int f) {
    int* row = &faces_[start_[v]];
    int* end = row + size_[v];
    int* first = std::find(row, end, f);
    std::copy(first + 1, end, first);
    --size_[v];
  }
  // Appends f to v's row; only into room an erase from that row left.
  void push(int v, int f) { faces_[start_[v] + size_[v]++] = f; }
  // Appends f to v's row unless it is there (room as for push).
  void add_unique(int v, int f) {
    const int* row = &faces_[start_[v]];
    if (std::find(row, row + size_[v], f) == row + size_[v]) push(v, f);
  }
  void clear(int v) { size_[v] = 0; }

 private:
  std::vector<std::uint32_t> start_, size_;
  std::vector<int> faces_;
};

}  // namespace hpv::ldi
