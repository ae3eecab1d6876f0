#include "ldimesh/edge_faces.h"

#include <algorithm>

#include "ldimesh/mesh.h"

namespace hpv::ldi {

EdgeFaceTable::EdgeFaceTable(std::size_t nv, const std::vector<std::array<int, 4>>& faces)
    : start_(nv, 0), size_(nv, 0), capacity_(nv, 0) {
  // A row holds the edges whose smaller vertex it is. Interior edges appear in two faces, so
  // half the face sides there, plus one, leaves room for a few edges made later.
  std::vector<std::uint32_t> sides(nv, 0);
  for (const auto& q : faces)
    for (int c = 0; c < corners(q); ++c) ++sides[std::min(q[c], q[(c + 1) % corners(q)])];
  std::size_t total = 0;
  for (std::size_t a = 0; a < nv; ++a) {
    start_[a] = std::uint32_t(total);
    capacity_[a] = (sides[a] + 1) / 2 + 1;
    total += capacity_[a];
  }
  // Rows that overflow move to the end (grow_row): room reserved for them keeps the first
  // overflows from copying the whole table, and pages never written cost nothing.
  slots_.reserve(2 * total);
  slots_.resize(total);
}

void EdgeFaceTable::add_vertices(std::size_t nv) {
  // New vertices get an empty row; the first edge gives it room (grow_row).
  start_.resize(nv, std::uint32_t(slots_.size()));
  size_.resize(nv, 0);
  capacity_.resize(nv, 0);
}

const EdgeFaces* EdgeFaceTable::find(int a, int b) const {
  if (a > b) std::swap(a, b);
  for (std::uint32_t k = start_[a]; k < start_[a] + size_[a]; ++k)
    if (slots_[k].b == b) return &slots_[k].faces;
  return nullptr;
}

EdgeFaces& EdgeFaceTable::at(int a, int b) {
  if (a > b) std::swap(a, b);
  for (std::uint32_t k = start_[a]; k < start_[a] + size_[a]; ++k)
    if (slots_[k].b == b) return slots_[k].faces;
  if (size_[a] == capacity_[a]) grow_row(a);
  Slot& s = slots_[start_[a] + size_[a]++];
  s = Slot{b, EdgeFaces{}};
  return s.faces;
}

void EdgeFaceTable::erase(int a, int b) {
  if (a > b) std::swap(a, b);
  const std::uint32_t last = start_[a] + size_[a] - 1;
  for (std::uint32_t k = start_[a]; k <= last; ++k)
    if (slots_[k].b == b) {
      slots_[k] = slots_[last];  // rows are unordered
      --size_[a];
      return;
    }
}

void EdgeFaceTable::grow_row(int a) {
  // The row moves to the end, twice as large; its old place stays unused (rare: a row overflows
  // only where flips or splits add several edges at one vertex).
  const std::uint32_t capacity = std::max<std::uint32_t>(2, 2 * capacity_[a]);
  const std::uint32_t start = std::uint32_t(slots_.size());
  slots_.resize(slots_.size() + capacity);
  std::copy(slots_.begin() + start_[a], slots_.begin() + start_[a] + size_[a], slots_.begin() + start);
  start_[a] = start;
  capacity_[a] = capacity;
}

void EdgeFaceTable::link(int id, const std::array<int, 4>& q) {
  const int n = corners(q);
  for (int c = 0; c < n; ++c) {
    EdgeFaces& e = at(q[c], q[(c + 1) % n]);
    if (e.n < 2) e.f[e.n] = id;
    ++e.n;
  }
}

void EdgeFaceTable::unlink(int id, const std::array<int, 4>& q) {
  const int n = corners(q);
  for (int c = 0; c < n; ++c) {
    const int a = q[c], b = q[(c + 1) % n];
    EdgeFaces& e = at(a, b);  // link() made it
    if (e.f[0] == id) {
      e.f[0] = e.f[1];
      e.f[1] = -1;
    } else if (e.f[1] == id) {
      e.f[1] = -1;
    }
    if (--e.n == 0) erase(a, b);
  }
}

std::vector<std::uint64_t> EdgeFaceTable::sorted_keys() const {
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

}  // namespace hpv::ldi
