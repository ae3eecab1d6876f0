// A value per undirected edge of a mesh that is edited one edge or face at a time (the quad paths,
// the quad flips, the sewing's flips and splits). Each edge {a, b}, a < b, lives in the row of
// vertex a, a short list in one array with a little room to grow: vertices of nearby indices lie
// near each other on the surface, so passes in vertex or edge-key order read the table nearly
// sequentially, where a hash table of millions of edges costs a cache and TLB miss per lookup.
#pragma once
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "ldimesh/mesh.h"

namespace hpv::ldi {

template <class T>
class EdgeRows {
 public:
  // Face sides per vertex that is their smaller end: the measure of the rows' sizes. Add the
  // faces (triangles or quads, Mesh conventions: size 3, or 4 with the last -1 for a triangle)
  // of each list that will be linked.
  template <class F>
  static void count_sides(const std::vector<F>& faces, std::vector<std::uint32_t>& sides) {
    for (const F& q : faces) {
      const int n = sides_of(q);
      for (int c = 0; c < n; ++c) ++sides[std::min(q[c], q[(c + 1) % n])];
    }
  }

  // Rows for vertices 0 .. sides.size() - 1, sized for the sides counted.
  explicit EdgeRows(const std::vector<std::uint32_t>& sides)
      : start_(sides.size(), 0), size_(sides.size(), 0), capacity_(sides.size(), 0) {
    // Interior edges appear in two faces, so half the face sides of a row, plus one, leaves room
    // for a few edges made later.
    std::size_t total = 0;
    for (std::size_t a = 0; a < sides.size(); ++a) {
      start_[a] = std::uint32_t(total);
      capacity_[a] = (sides[a] + 1) / 2 + 1;
      total += capacity_[a];
    }
    // Rows that overflow move to the end (grow_row): room reserved for them keeps the first
    // overflows from copying the whole table, and pages never written cost nothing.
    slots_.reserve(2 * total);
    slots_.resize(total);
  }
  // Rows for vertices 0 .. nv - 1, sized for the edges of `faces`.
  template <class F>
  EdgeRows(std::size_t nv, const std::vector<F>& faces) : EdgeRows(sides_in(nv, faces)) {}

  const T* find(int a, int b) const {
    if (a > b) std::swap(a, b);
    for (std::uint32_t k = start_[a]; k < start_[a] + size_[a]; ++k)
      if (slots_[k].b == b) return &slots_[k].value;
    return nullptr;
  }
  T* find(int a, int b) { return const_cast<T*>(static_cast<const EdgeRows*>(this)->find(a, b)); }
  bool contains(int a, int b) const { return find(a, b) != nullptr; }
  // The same by edge key (key or ukey of mesh.h: either order of the ends).
  const T* find(std::uint64_t k) const { return find(int(k >> 32), int(k & 0xffffffffu)); }
  T* find(std::uint64_t k) { return find(int(k >> 32), int(k & 0xffffffffu)); }
  bool contains(std::uint64_t k) const { return find(k) != nullptr; }

  // The value of edge {a, b}, inserted as T{} if absent. The reference lives until the next
  // insertion.
  T& at(int a, int b) {
    if (a > b) std::swap(a, b);
    for (std::uint32_t k = start_[a]; k < start_[a] + size_[a]; ++k)
      if (slots_[k].b == b) return slots_[k].value;
    if (size_[a] == capacity_[a]) grow_row(a);
    Slot& s = slots_[start_[a] + size_[a]++];
    s = Slot{b, T{}};
    return s.value;
  }

  T& at(std::uint64_t k) { return at(int(k >> 32), int(k & 0xffffffffu)); }

  // Removes edge {a, b} if present.
  void erase(int a, int b) {
    if (a > b) std::swap(a, b);
    const std::uint32_t end = start_[a] + size_[a];
    for (std::uint32_t k = start_[a]; k < end; ++k)
      if (slots_[k].b == b) {
        slots_[k] = slots_[end - 1];  // rows are unordered
        --size_[a];
        return;
      }
  }

  void erase(std::uint64_t k) { erase(int(k >> 32), int(k & 0xffffffffu)); }

  // Rows for the vertices appended to the mesh since (indices up to nv - 1).
  void add_vertices(std::size_t nv) {
    // New vertices get an empty row; the first edge gives it room (grow_row).
    start_.resize(nv, std::uint32_t(slots_.size()));
    size_.resize(nv, 0);
    capacity_.resize(nv, 0);
  }

  // f(a, b, value) for every edge, a < b, in no particular order.
  template <class Fn>
  void for_each(Fn&& f) const {
    for (std::size_t a = 0; a < size_.size(); ++a)
      for (std::uint32_t k = start_[a]; k < start_[a] + size_[a]; ++k) f(int(a), slots_[k].b, slots_[k].value);
  }

  // The keys key(a, b) of all edges (a < b, so the same as ukey), ascending.
  std::vector<std::uint64_t> sorted_keys() const {
    std::size_t edges = 0;
    for (std::uint32_t n : size_) edges += n;
    std::vector<std::uint64_t> keys;
    keys.reserve(edges);
    for (std::size_t a = 0; a < size_.size(); ++a) {
      const std::size_t first = keys.size();
      for (std::uint32_t k = start_[a]; k < start_[a] + size_[a]; ++k) keys.push_back(key(int(a), slots_[k].b));
      std::sort(keys.begin() + first, keys.end());  // rows are in vertex order, each a few edges
    }
    return keys;
  }

 private:
  struct Slot {
    int b;
    T value;
  };

  static int sides_of(const std::array<int, 3>&) { return 3; }
  static int sides_of(const std::array<int, 4>& q) { return corners(q); }
  template <class F>
  static std::vector<std::uint32_t> sides_in(std::size_t nv, const std::vector<F>& faces) {
    std::vector<std::uint32_t> sides(nv, 0);
    count_sides(faces, sides);
    return sides;
  }

  void grow_row(int a) {
    // The row moves to the end, twice as large; its old place stays unused (rare: a row
    // overflows only where flips or splits add several edges at one vertex).
    const std::uint32_t capacity = std::max<std::uint32_t>(2, 2 * capacity_[a]);
    const std::uint32_t start = std::uint32_t(slots_.size());
    slots_.resize(slots_.size() + capacity);
    std::copy(slots_.begin() + start_[a], slots_.begin() + start_[a] + size_[a], slots_.begin() + start);
    start_[a] = start;
    capacity_[a] = capacity;
  }

  std::vector<std::uint32_t> start_, size_, capacity_;
  std::vector<Slot> slots_;
};

}  // namespace hpv::ldi
