#include "ldimesh/refine_growth.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "ldimesh/preview.h"

namespace hpv::ldi::refine {

namespace {

// Key of LDI sample k of pixel (i, j) of the LDI along `axis` (n pixels per side).
std::uint64_t sample_key(int axis, int n, long i, long j, std::uint32_t k) {
  return ((std::uint64_t(axis) * n + std::uint64_t(j)) * n + std::uint64_t(i)) * (std::uint64_t(1) << 24) + k;
}

struct Growth {
  CellMesh& cm;
  const SampleContext& ctx;
  FlatMap<int> sample_vertex;   // LDI sample -> its vertex
  FlatMap<int> stand_in;        // (pixel, near vertex) -> invalid vertex

  // The preview's vertices are LDI samples: their depth is the sample's exactly.
  void index_preview_vertices() {
    for (std::size_t v = 0; v < cm.vert.size(); ++v) {
      const RefineVertex& x = cm.vert[v];
      const Ldi& l = ctx.lat.ldi(x.axis);
      const long i = x.U / ctx.lat.scale, j = x.V / ctx.lat.scale;
      const std::size_t pix = std::size_t(j) * l.n + i;
      for (std::uint32_t k = l.offsets[pix]; k < l.offsets[pix + 1]; ++k)
        if (l.samples[k].depth == cm.pos[v][x.axis]) {
          const std::uint64_t s = sample_key(x.axis, l.n, i, j, k - l.offsets[pix]);
          if (!sample_vertex.contains(s)) sample_vertex[s] = int(v);
          break;
        }
    }
  }

  // The corner of a grown cell at pixel (i, j) next to the near vertex e: the sample of that
  // pixel matching e best (as the preview matches), else an invalid stand-in at e's predicted
  // depth (one per pixel and near vertex, so that neighbouring grown cells share it).
  int far_corner(int e, long i, long j) {
    const RefineVertex& x = cm.vert[e];
    const Ldi& l = ctx.lat.ldi(x.axis);
    const long U = i * ctx.lat.scale, V = j * ctx.lat.scale;
    const double pred = predict_depth(cm, ctx.lat, e, U, V);
    const double du = ctx.lat.u(x.axis, x.U) - ctx.lat.u(x.axis, U), dv = ctx.lat.v(x.axis, x.V) - ctx.lat.v(x.axis, V);
    const std::size_t pix = std::size_t(j) * l.n + i;
    double best = ctx.p.max_match_pixels * ctx.lat.pixel(x.axis);
    long found = -1;
    for (std::uint32_t k = l.offsets[pix]; k < l.offsets[pix + 1]; ++k) {
      const LdiSample& s = l.samples[k];
      if (dot(s.normal, x.normal) <= 0) continue;
      double back = s.depth;
      if (std::fabs(s.normal[x.axis]) >= 1e-3)
        back = s.depth - (s.normal[l.u_axis()] * du + s.normal[l.v_axis()] * dv) / s.normal[x.axis];
      double cost = std::fabs(back - cm.pos[e][x.axis]) + std::fabs(pred - s.depth);
      if (cost < best) {
        best = cost;
        found = long(k);
      }
    }
    if (found >= 0) {
      const std::uint32_t k = std::uint32_t(found) - l.offsets[pix];
      const std::uint64_t key = sample_key(x.axis, l.n, i, j, k);
      if (const int* v = sample_vertex.find(key)) return *v;
      const LdiSample& s = l.samples[found];
      return sample_vertex[key] = cm.add_vertex(l.position(int(i), int(j), s.depth), {x.axis, U, V, true, s.normal});
    }
    const std::uint64_t key = ((std::uint64_t(x.axis) * l.n + j) * l.n + i) << 32 | std::uint32_t(e);
    if (const int* v = stand_in.find(key)) return *v;
    return stand_in[key] = cm.add_vertex(ctx.lat.position(x.axis, U, V, pred), {x.axis, U, V, false, x.normal});
  }
};

}  // namespace

std::size_t grow_boundaries(CellMesh& cm, const SampleContext& ctx) {
  Growth g{cm, ctx, FlatMap<int>(cm.vert.size()), FlatMap<int>()};
  g.index_preview_vertices();
  // Directed edges of the cells (compressed rows), and of the grown ones as they come.
  const HalfEdges of_cells = [&] {
    std::vector<std::array<int, 4>> quads(cm.leaves.size());
    for (std::size_t i = 0; i < quads.size(); ++i) quads[i] = cm.leaves[i].c;
    return HalfEdges(cm.vert.size(), quads);
  }();
  FlatMap<char> of_grown;
  // (Far corners made during growth have no row in of_cells.)
  auto directed = [&](int u, int v) {
    return (std::size_t(u) + 1 < of_cells.start.size() && of_cells.has(u, v)) || of_grown.contains(key(u, v));
  };
  std::vector<int> axes;
  for (int a = 0; a < 3; ++a)
    if (ctx.lat.of_axis[a] >= 0) axes.push_back(a);
  const std::size_t original = cm.leaves.size();
  std::size_t grown = 0;
  for (std::size_t ci = 0; ci < original; ++ci) {
    for (int k = 0; k < 4; ++k) {
      const Cell c = cm.leaves[ci];  // a copy: push_back below may reallocate
      const int a = c.c[k], b = c.c[(k + 1) % 4], d = c.c[(k + 3) % 4];
      if (directed(b, a)) continue;  // not an open edge
      const RefineVertex &va = cm.vert[a], &vb = cm.vert[b], &vd = cm.vert[d];
      const Ldi& l = ctx.lat.ldi(c.axis);
      // One pixel away from the cell, across edge a-b.
      const long di = (va.U - vd.U) / ctx.lat.scale, dj = (va.V - vd.V) / ctx.lat.scale;
      const long ia = va.U / ctx.lat.scale + di, ja = va.V / ctx.lat.scale + dj;
      const long ib = vb.U / ctx.lat.scale + di, jb = vb.V / ctx.lat.scale + dj;
      if (std::min({ia, ja, ib, jb}) < 0 || std::max({ia, ja, ib, jb}) >= l.n) continue;
      const int fa = g.far_corner(a, ia, ja), fb = g.far_corner(b, ib, jb);
      // The new cell runs along a-b the other way round: b, a, then the far corners.
      const std::array<int, 4> q{b, a, fa, fb};
      if (fa == fb || fa == a || fa == b || fb == a || fb == b) continue;
      bool taken = false;
      for (int e = 0; e < 4; ++e) taken |= directed(q[e], q[(e + 1) % 4]);
      if (taken) continue;
      if (cm.vert[fa].valid && cm.vert[fb].valid) {
        Mesh quad;
        quad.vertices = {cm.pos[b], cm.pos[a], cm.pos[fa], cm.pos[fb]};
        if (is_degenerate(quad, {0, 1, 2, 3}) || !quad_passes_trim(quad, {0, 1, 2, 3}, c.axis, axes, ctx.p.trim))
          continue;
      }
      for (int e = 0; e < 4; ++e) of_grown[key(q[e], q[(e + 1) % 4])] = 1;
      cm.leaves.push_back({q, c.axis, 0, true, -1});
      ++grown;
    }
  }
  return grown;
}

}  // namespace hpv::ldi::refine
