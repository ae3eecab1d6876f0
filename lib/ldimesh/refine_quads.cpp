#include "ldimesh/refine_quads.h"

#include <string>

#include "core/error.h"

namespace hpv::ldi::refine {

std::vector<char> chessboard_edge_nodes(const CellMesh& cm, long scale) {
  std::vector<char> e(cm.vert.size());
  for (std::size_t v = 0; v < e.size(); ++v) e[v] = ((cm.vert[v].U / scale + cm.vert[v].V / scale) % 2) == 0;
  return e;
}

std::vector<char> active_nodes(const CellMesh& cm, const std::vector<char>& edge_node, const std::vector<char>& marked) {
  std::vector<char> a(cm.vert.size(), 0);
  for (std::size_t i = 0; i < cm.leaves.size(); ++i)
    if (marked[i])
      for (int v : cm.leaves[i].c)
        if (edge_node[v]) a[v] = 1;
  return a;
}

Transition transition_cells(const CellMesh& cm, const std::vector<char>& active) {
  Transition t;
  FlatMap<char> seen;
  for (std::size_t i = 0; i < cm.leaves.size(); ++i) {
    const auto& c = cm.leaves[i].c;
    bool any = false;
    for (int k = 0; k < 4; ++k) {
      if (!active[c[k]]) continue;
      any = true;
      for (int n : {c[(k + 1) % 4], c[(k + 3) % 4]})
        if (!seen.contains(ukey(c[k], n))) {
          seen[ukey(c[k], n)] = 1;
          t.edges.emplace_back(c[k], n);
        }
    }
    if (any) t.leaves.push_back(i);
  }
  return t;
}

void split_transitions(CellMesh& cm, const std::vector<char>& active, std::vector<char>& edge_node) {
  edge_node.resize(cm.vert.size(), 0);
  std::vector<Cell> next;
  next.reserve(cm.leaves.size() * 2);
  std::vector<int> fresh_midpoints;
  for (const Cell& p : cm.leaves) {
    int n = 0, k0 = -1;
    for (int k = 0; k < 4; ++k)
      if (active[p.c[k]]) {
        ++n;
        if (k0 < 0) k0 = k;
      }
    if (n == 0) {
      next.push_back(p);
      continue;
    }
    const int x = p.center;
    if (x < 0) throw Error("refine: internal: transition cell without a centre");
    auto mid = [&](int a, int b) {
      int m = cm.midpoint_of(a, b);
      if (m < 0) throw Error("refine: internal: transition cell without an edge midpoint");
      fresh_midpoints.push_back(m);
      return m;
    };
    const auto& c = p.c;
    if (n == 2) {
      // Both edge nodes (diagonal corners) active: every edge has one of them, all are halved.
      const int m0 = mid(c[0], c[1]), m1 = mid(c[1], c[2]), m2 = mid(c[2], c[3]), m3 = mid(c[3], c[0]);
      const std::array<std::array<int, 4>, 4> kids{
          {{c[0], m0, x, m3}, {m0, c[1], m1, x}, {x, m1, c[2], m2}, {m3, x, m2, c[3]}}};
      for (const auto& k : kids) next.push_back({k, p.axis, p.level + 1, p.grown, -1});
      continue;
    }
    if (n != 1) throw Error("refine: internal: " + std::to_string(n) + " active corners (edge nodes not diagonal)");
    // The corner template at the active corner a = c[k0]: q = a, b, o (opposite), d.
    const int a = c[k0], b = c[(k0 + 1) % 4], o = c[(k0 + 2) % 4], d = c[(k0 + 3) % 4];
    const int mb = mid(a, b), md = mid(d, a);
    const std::array<std::array<int, 4>, 3> kids{{{a, mb, x, md}, {mb, b, o, x}, {md, x, o, d}}};
    for (const auto& k : kids) next.push_back({k, p.axis, p.level + 1, p.grown, -1});
  }
  cm.leaves = std::move(next);
  edge_node.resize(cm.vert.size(), 0);
  for (std::size_t v = 0; v < active.size(); ++v)
    if (active[v]) edge_node[v] = 0;
  for (int m : fresh_midpoints) edge_node[m] = 1;
}

}  // namespace hpv::ldi::refine
