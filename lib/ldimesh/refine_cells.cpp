#include "ldimesh/refine_cells.h"

#include <omp.h>

#include <algorithm>
#include <memory>
#include <cmath>
#include <string>

#include "core/error.h"

namespace hpv::ldi::refine {

double Lattice::u(int axis, long U) const {
  const Ldi& l = ldi(axis);
  return l.box.lo[l.u_axis()] + (double(U) / scale + 0.5) * l.pixel_u();
}
double Lattice::v(int axis, long V) const {
  const Ldi& l = ldi(axis);
  return l.box.lo[l.v_axis()] + (double(V) / scale + 0.5) * l.pixel_v();
}
double Lattice::pixel(int axis) const { return std::max(ldi(axis).pixel_u(), ldi(axis).pixel_v()); }
Vec3d Lattice::position(int axis, long U, long V, double depth) const {
  const Ldi& l = ldi(axis);
  Vec3d p;
  p[axis] = depth;
  p[l.u_axis()] = u(axis, U);
  p[l.v_axis()] = v(axis, V);
  return p;
}

int CellMesh::add_vertex(const Vec3d& p, const RefineVertex& v) {
  pos.push_back(p);
  vert.push_back(v);
  return int(pos.size()) - 1;
}

int CellMesh::midpoint_of(int a, int b) const {
  const int* m = midpoint.find(ukey(a, b));
  return m ? *m : -1;
}

CellMesh cells_from_preview(const Mesh& preview, const std::vector<int>& face_axes, const Lattice& lat,
                            const ScalarSource& src) {
  if (face_axes.size() != preview.faces.size())
    throw Error("refine: " + std::to_string(face_axes.size()) + " face axes for " +
                std::to_string(preview.faces.size()) + " faces");
  CellMesh cm;
  cm.pos = preview.vertices;
  cm.vert.assign(preview.vertices.size(), RefineVertex{});
  // Each vertex's axis from its first face; then its lattice position and normal, independent
  // per vertex (in parallel).
  std::vector<int> axis_of(preview.vertices.size(), -1);
  for (std::size_t f = 0; f < preview.faces.size(); ++f) {
    const auto& q = preview.faces[f];
    const int a = face_axes[f];
    if (Mesh::is_triangle(q) || a < 0 || a > 2 || lat.of_axis[a] < 0)
      throw Error("refine: face " + std::to_string(f) + " is not a quad of one of the LDIs");
    for (int v : q)
      if (axis_of[v] < 0) axis_of[v] = a;
  }
  const long nv = long(preview.vertices.size());
#pragma omp parallel for schedule(static)
  for (long v = 0; v < nv; ++v) {
    const int a = axis_of[v];
    if (a < 0) continue;
    const Ldi& l = lat.ldi(a);
    const Vec3d& p = preview.vertices[v];
    // Preview vertices sit on pixel centres (ldi.h position).
    long i = std::lround((p[l.u_axis()] - l.box.lo[l.u_axis()]) / l.pixel_u() - 0.5);
    long j = std::lround((p[l.v_axis()] - l.box.lo[l.v_axis()]) / l.pixel_v() - 0.5);
    cm.vert[v] = {a, i * lat.scale, j * lat.scale, true, normalize(src.gradient(p))};
  }
  cm.leaves.reserve(preview.faces.size());
  for (std::size_t f = 0; f < preview.faces.size(); ++f) {
    const auto& q = preview.faces[f];
    const int a = face_axes[f];
    // A pixel square: consecutive corners one pixel apart along u or v.
    for (int c = 0; c < 4; ++c) {
      const RefineVertex &x = cm.vert[q[c]], &y = cm.vert[q[(c + 1) % 4]];
      if (x.axis != a || std::labs(x.U - y.U) + std::labs(x.V - y.V) != lat.scale)
        throw Error("refine: face " + std::to_string(f) + " is not one pixel cell of its LDI");
    }
    cm.leaves.push_back({q, a, 0, false, -1});
  }
  return cm;
}

namespace {

std::array<std::uint64_t, 4> edge_keys(const Cell& c) {
  return {ukey(c.c[0], c.c[1]), ukey(c.c[1], c.c[2]), ukey(c.c[2], c.c[3]), ukey(c.c[3], c.c[0])};
}

// Edges that will carry a midpoint after this pass: those that have one (cm.midpoint) and those
// of the marked leaves (only these are stored: copying the midpoints into one set cost more than
// the whole test at N = 512).
struct SplitEdges {
  const CellMesh& cm;
  FlatMap<char> of_marked;
  bool has(std::uint64_t k) const { return cm.midpoint.contains(k) || of_marked.contains(k); }
};

// Whether an unmarked leaf must be split so that, after this pass, no neighbour is more than one
// level finer and at most two of its edges are halved.
bool violates(const CellMesh& cm, const Cell& cell, const SplitEdges& split) {
  int halved = 0;
  for (int k = 0; k < 4; ++k) {
    int a = cell.c[k], b = cell.c[(k + 1) % 4];
    if (!split.has(ukey(a, b))) continue;
    ++halved;
    int m = cm.midpoint_of(a, b);
    // The finer neighbour's edge halves are halved again: two levels finer.
    if (m >= 0 && (split.has(ukey(a, m)) || split.has(ukey(m, b)))) return true;
  }
  return halved >= 3;
}

// The leaves around each vertex (compressed rows: leaves of vertex v at at[first[v]..first[v+1])).
struct VertexLeaves {
  std::vector<std::uint32_t> first;
  std::vector<std::uint32_t> at;
  VertexLeaves(const CellMesh& cm) : first(cm.vert.size() + 1, 0) {
    for (const Cell& c : cm.leaves)
      for (int v : c.c) ++first[std::size_t(v) + 1];
    for (std::size_t v = 0; v + 1 < first.size(); ++v) first[v + 1] += first[v];
    at.resize(first.back());
    std::vector<std::uint32_t> fill(first.begin(), first.end() - 1);
    for (std::size_t i = 0; i < cm.leaves.size(); ++i)
      for (int v : cm.leaves[i].c) at[fill[v]++] = std::uint32_t(i);
  }
};

}  // namespace

std::size_t balance(const CellMesh& cm, int levels, std::vector<char>& marked, int threads) {
  const int nt = threads > 0 ? threads : omp_get_max_threads();
  SplitEdges split{cm, FlatMap<char>(4 * std::size_t(std::count(marked.begin(), marked.end(), 1)))};
  auto mark = [&](std::size_t i) {
    marked[i] = 1;
    for (auto k : edge_keys(cm.leaves[i])) split.of_marked[k] = 1;
  };
  for (std::size_t i = 0; i < cm.leaves.size(); ++i)
    if (marked[i]) mark(i);
  // In rounds: the candidates are tested against the edges of the earlier rounds (in parallel),
  // then the violators are marked together. A violation only needs more split edges to persist,
  // so the rounds reach the same fixpoint as marking one leaf at a time, for any thread count.
  // The first round tests every leaf; a later one only those sharing a corner with a leaf marked
  // in the round before (a violation needs a split edge at one of its corners).
  std::vector<std::size_t> cand(cm.leaves.size());
  for (std::size_t i = 0; i < cand.size(); ++i) cand[i] = i;
  std::vector<char> hit;
  std::unique_ptr<VertexLeaves> around;  // built only if a second round is needed
  std::vector<std::uint32_t> seen;       // round stamp per leaf (candidate lists without repeats)
  std::size_t added = 0;
  for (std::uint32_t round = 1; !cand.empty(); ++round) {
    hit.assign(cand.size(), 0);
    const long nc = long(cand.size());
#pragma omp parallel for schedule(dynamic, 4096) num_threads(nt)
    for (long k = 0; k < nc; ++k) {
      const Cell& c = cm.leaves[cand[k]];
      hit[k] = !marked[cand[k]] && c.level < levels && violates(cm, c, split);
    }
    std::vector<std::size_t> fresh;
    for (std::size_t k = 0; k < cand.size(); ++k)
      if (hit[k]) fresh.push_back(cand[k]);
    for (std::size_t i : fresh) mark(i);
    added += fresh.size();
    cand.clear();
    if (fresh.empty()) break;
    if (!around) {
      around = std::make_unique<VertexLeaves>(cm);
      seen.assign(cm.leaves.size(), 0);
    }
    for (std::size_t i : fresh)
      for (int v : cm.leaves[i].c)
        for (std::uint32_t j = around->first[v]; j < around->first[v + 1]; ++j) {
          const std::uint32_t n = around->at[j];
          if (seen[n] == round || marked[n]) continue;
          seen[n] = round;
          cand.push_back(n);
        }
  }
  return added;
}

void split_marked(CellMesh& cm, const std::vector<char>& marked) {
  std::vector<Cell> next;
  next.reserve(cm.leaves.size() * 2);
  for (std::size_t i = 0; i < cm.leaves.size(); ++i) {
    const Cell& p = cm.leaves[i];
    if (!marked[i]) {
      next.push_back(p);
      continue;
    }
    std::array<int, 4> m;
    for (int k = 0; k < 4; ++k) m[k] = cm.midpoint_of(p.c[k], p.c[(k + 1) % 4]);
    const int x = p.center;
    if (x < 0 || *std::min_element(m.begin(), m.end()) < 0) throw Error("refine: internal: split without samples");
    // Children keep the parent's corner order (and so its orientation).
    const std::array<std::array<int, 4>, 4> kids{{{p.c[0], m[0], x, m[3]},
                                                  {m[0], p.c[1], m[1], x},
                                                  {x, m[1], p.c[2], m[2]},
                                                  {m[3], x, m[2], p.c[3]}}};
    for (const auto& k : kids) next.push_back({k, p.axis, p.level + 1, p.grown, -1});
  }
  cm.leaves = std::move(next);
}

namespace {

// Rotates the corners by r: corner k of the result is corner (k + r) % 4 of c.
std::array<int, 4> rotate(const std::array<int, 4>& c, int r) {
  return {c[r % 4], c[(r + 1) % 4], c[(r + 2) % 4], c[(r + 3) % 4]};
}

// Template faces of a leaf with corners p and edge midpoints m (m[k] halves p[k]-p[k+1], -1 if not).
void template_faces(const std::array<int, 4>& p, const std::array<int, 4>& m,
                    std::vector<std::array<int, 4>>& out) {
  int n = 0;
  for (int x : m) n += x >= 0;
  if (n == 0) {
    out.push_back(p);
    return;
  }
  int r = 0;  // rotate so the (first) halved edge is edge 0
  if (n == 1) {
    while (m[r] < 0) ++r;
  } else if (n == 2) {
    // Adjacent halved edges as edges 0 and 1, opposite ones as 0 and 2.
    while (!(m[r] >= 0 && (m[(r + 1) % 4] >= 0 || m[(r + 2) % 4] >= 0))) ++r;
  } else {
    throw Error("refine: internal: a leaf with " + std::to_string(n) + " hanging midpoints");
  }
  const auto q = rotate(p, r), h = rotate(m, r);
  if (n == 1) {
    // Midpoint on q0-q1: a fan from it to the far corners.
    out.push_back({q[0], h[0], q[3], -1});
    out.push_back({h[0], q[1], q[2], -1});
    out.push_back({h[0], q[2], q[3], -1});
  } else if (h[1] >= 0) {
    // Midpoints on q0-q1 and q1-q2: the corner q1 cut off, the rest fanned from q3.
    out.push_back({h[0], q[1], h[1], -1});
    out.push_back({q[3], q[0], h[0], -1});
    out.push_back({q[3], h[0], h[1], -1});
    out.push_back({q[3], h[1], q[2], -1});
  } else {
    // Midpoints on q0-q1 and q2-q3: two half quads.
    out.push_back({q[0], h[0], h[2], q[3]});
    out.push_back({h[0], q[1], q[2], h[2]});
  }
}

}  // namespace

Emitted emit_faces(const CellMesh& cm, std::size_t* dropped) {
  Emitted e;
  // The edge midpoints of every leaf first, in parallel (four lookups in a table of millions
  // each); the templates are then emitted in leaf order.
  std::vector<std::array<int, 4>> mids(cm.leaves.size());
  const long nl = long(cm.leaves.size());
#pragma omp parallel for schedule(static)
  for (long i = 0; i < nl; ++i)
    for (int k = 0; k < 4; ++k) mids[i][k] = cm.midpoint_of(cm.leaves[i].c[k], cm.leaves[i].c[(k + 1) % 4]);
  e.faces.reserve(cm.leaves.size() + cm.leaves.size() / 4);
  e.axes.reserve(e.faces.capacity());
  e.grown.reserve(e.faces.capacity());
  std::vector<std::array<int, 4>> faces;
  for (std::size_t i = 0; i < cm.leaves.size(); ++i) {
    const Cell& c = cm.leaves[i];
    faces.clear();
    template_faces(c.c, mids[i], faces);
    for (const auto& f : faces) {
      bool ok = true;
      for (int k = 0; k < corners(f); ++k) ok &= cm.vert[f[k]].valid;
      if (!ok) {
        ++*dropped;
        continue;
      }
      e.faces.push_back(f);
      e.axes.push_back(c.axis);
      e.grown.push_back(c.grown);
    }
  }
  return e;
}

}  // namespace hpv::ldi::refine
