#include "ldimesh/topology.h"

#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

namespace hpv::ldi {

namespace {

int find_root(std::vector<int>& parent, int x) {
  while (parent[x] != x) x = parent[x] = parent[parent[x]];
  return x;
}

// Face uses of each undirected edge, counted without sorting all edges: the edges are grouped
// by their smaller vertex (a counting sort), and each vertex's few larger partners are sorted.
void count_edges(const Mesh& m, Topology& t) {
  const std::size_t nv = m.vertices.size();
  std::vector<std::uint32_t> start(nv + 1, 0);
  for (const auto& f : m.faces) {
    const int n = corners(f);
    for (int c = 0; c < n; ++c) ++start[std::size_t(std::min(f[c], f[(c + 1) % n])) + 1];
  }
  for (std::size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  std::vector<int> partner(start[nv]);
  std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
  for (const auto& f : m.faces) {
    const int n = corners(f);
    for (int c = 0; c < n; ++c) {
      const int a = f[c], b = f[(c + 1) % n];
      partner[fill[std::min(a, b)]++] = std::max(a, b);
    }
  }
  for (std::size_t v = 0; v < nv; ++v) {
    auto lo = partner.begin() + start[v], hi = partner.begin() + start[v + 1];
    std::sort(lo, hi);
    for (auto i = lo; i != hi;) {
      auto j = i;
      while (j != hi && *j == *i) ++j;
      ++t.edges;
      if (j - i == 1) ++t.boundary_edges;
      if (j - i >= 3) ++t.non_manifold_edges;
      i = j;
    }
  }
}

// Used vertices and connected components (union-find over the face edges; parent -1: a vertex
// no face uses).
void count_components(const Mesh& m, Topology& t) {
  std::vector<int> parent(m.vertices.size(), -1);
  for (const auto& f : m.faces)
    for (int c = 0; c < corners(f); ++c)
      if (parent[f[c]] < 0) parent[f[c]] = f[c];
  for (const auto& f : m.faces) {
    const int n = corners(f);
    for (int c = 0; c < n; ++c) parent[find_root(parent, f[c])] = find_root(parent, f[(c + 1) % n]);
  }
  for (std::size_t v = 0; v < parent.size(); ++v) {
    if (parent[v] < 0) continue;
    ++t.vertices;
    if (find_root(parent, int(v)) == int(v)) ++t.components;
  }
}

}  // namespace

Topology topology(const Mesh& m) {
  Topology t, c;
  t.faces = m.faces.size();
  // Independent counts (different fields): one thread each.
#pragma omp parallel sections num_threads(std::min(2, omp_get_max_threads()))
  {
#pragma omp section
    count_edges(m, t);
#pragma omp section
    count_components(m, c);
  }
  t.vertices = c.vertices;
  t.components = c.components;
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
