#include "ldimesh/topology.h"

#include <algorithm>
#include <numeric>
#include <utility>
#include <vector>

namespace hpv::ldi {

namespace {

int find_root(std::vector<int>& parent, int x) {
  while (parent[x] != x) x = parent[x] = parent[parent[x]];
  return x;
}

}  // namespace

Topology topology(const Mesh& m) {
  Topology t;
  t.faces = m.faces.size();
  std::vector<std::pair<int, int>> edges;
  std::vector<int> parent(m.vertices.size());
  std::iota(parent.begin(), parent.end(), 0);
  std::vector<char> used(m.vertices.size(), 0);
  for (const auto& f : m.faces) {
    int n = Mesh::is_triangle(f) ? 3 : 4;
    for (int c = 0; c < n; ++c) {
      int a = f[c], b = f[(c + 1) % n];
      edges.emplace_back(std::min(a, b), std::max(a, b));
      used[a] = 1;
      parent[find_root(parent, a)] = find_root(parent, b);
    }
  }
  std::sort(edges.begin(), edges.end());
  for (std::size_t i = 0; i < edges.size();) {
    std::size_t j = i;
    while (j < edges.size() && edges[j] == edges[i]) ++j;
    ++t.edges;
    if (j - i == 1) ++t.boundary_edges;
    if (j - i >= 3) ++t.non_manifold_edges;
    i = j;
  }
  for (std::size_t v = 0; v < used.size(); ++v) {
    if (!used[v]) continue;
    ++t.vertices;
    if (find_root(parent, int(v)) == int(v)) ++t.components;
  }
  t.euler = long(t.vertices) - long(t.edges) + long(t.faces);
  return t;
}

nlohmann::json to_json(const Topology& t) {
  return {{"vertices", t.vertices},         {"edges", t.edges},
          {"faces", t.faces},               {"boundary_edges", t.boundary_edges},
          {"non_manifold_edges", t.non_manifold_edges}, {"components", t.components},
          {"euler_characteristic", t.euler}};
}

}  // namespace hpv::ldi
