#include "ldimesh/refine.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "core/error.h"
#include "core/timing.h"
#include "ldimesh/preview.h"
#include "ldimesh/refine_cells.h"
#include "ldimesh/refine_growth.h"
#include "ldimesh/refine_quads.h"
#include "ldimesh/refine_samples.h"

namespace hpv::ldi {

namespace {

using refine::Cell;
using refine::CellMesh;
using refine::Lattice;
using refine::SampleContext;
using refine::SampleRequest;

// The lattice spacing (world) of a cell's edges at its level.
double cell_size(const Lattice& lat, const Cell& c) { return lat.pixel(c.axis) / double(1 << c.level); }

SampleRequest center_request(const CellMesh& cm, const Lattice& lat, const Cell& c, double max_match) {
  SampleRequest r;
  r.axis = c.axis;
  // The mean of the corners (the quad templates make cells that are not squares of the lattice).
  r.U = r.V = 0;
  for (int v : c.c) {
    r.U += cm.vert[v].U;
    r.V += cm.vert[v].V;
  }
  r.U /= 4;
  r.V /= 4;
  r.from = c.c;
  r.count = 4;
  r.reach = cell_size(lat, c);
  r.max_cost = max_match * cell_size(lat, c);
  return r;
}

// Requests the centres of the given leaves (one batch) and stores them in the cells.
void request_centers(CellMesh& cm, const std::vector<std::size_t>& leaves, const SampleContext& ctx, RefineStats* st) {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<SampleRequest> req;
  req.reserve(leaves.size());
  for (std::size_t i : leaves) req.push_back(center_request(cm, ctx.lat, cm.leaves[i], ctx.p.max_match_pixels));
  std::vector<int> v = refine::resolve_samples(cm, req, ctx, st);
  for (std::size_t k = 0; k < leaves.size(); ++k) cm.leaves[leaves[k]].center = v[k];
  st->seconds_samples += seconds_since(t0);
}

// The refinement criterion: a cell with valid and invalid samples (it reaches past the surface's
// boundary, or across a crest its samples do not resolve), or whose centre sample lies farther
// than `tol` from the cell's bilinear midpoint, measured along the surface normal. A cell without
// a valid corner lies wholly beyond the boundary: splitting it could only make more invalid
// cells (the count would grow fourfold per level).
bool needs_split(const CellMesh& cm, const Cell& c, double tol) {
  int valid = 0;
  for (int v : c.c) valid += cm.vert[v].valid;
  if (valid == 0) return false;
  const int x = c.center;
  if (valid < 4 || !cm.vert[x].valid) return true;
  Vec3d mid = (cm.pos[c.c[0]] + cm.pos[c.c[1]] + cm.pos[c.c[2]] + cm.pos[c.c[3]]) * 0.25;
  return std::fabs(dot(cm.pos[x] - mid, cm.vert[x].normal)) > tol;
}

// Requests the midpoints of the given edges (of the given cells) that have none yet (one batch).
void request_midpoints(CellMesh& cm, const std::vector<std::pair<int, int>>& edges, const std::vector<const Cell*>& of,
                       const SampleContext& ctx, RefineStats* st) {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<SampleRequest> req;
  std::vector<std::uint64_t> keys;
  req.reserve(edges.size() / 2);  // most edges are shared by two of the cells
  keys.reserve(edges.size() / 2);
  FlatMap<char> asked(edges.size());
  for (std::size_t i = 0; i < edges.size(); ++i) {
    const auto [a, b] = edges[i];
    const Cell& c = *of[i];
    const std::uint64_t e = ukey(a, b);
    if (cm.midpoint.contains(e) || asked.contains(e)) continue;
    asked[e] = 1;
    SampleRequest r;
    r.axis = c.axis;
    r.U = (cm.vert[a].U + cm.vert[b].U) / 2;
    r.V = (cm.vert[a].V + cm.vert[b].V) / 2;
    r.from = {a, b, -1, -1};
    r.count = 2;
    r.reach = 0.5 * cell_size(ctx.lat, c);
    r.max_cost = ctx.p.max_match_pixels * cell_size(ctx.lat, c);
    req.push_back(r);
    keys.push_back(e);
  }
  std::vector<int> v = refine::resolve_samples(cm, req, ctx, st);
  for (std::size_t k = 0; k < keys.size(); ++k) cm.midpoint[keys[k]] = v[k];  // each key new (asked once)
  st->seconds_samples += seconds_since(t0);
}

// Marks the leaves of `fresh` that the criterion selects (below the level limit).
std::size_t mark_by_criterion(const CellMesh& cm, const std::vector<std::size_t>& fresh, const SampleContext& ctx,
                              std::vector<char>& marked) {
  std::size_t n = 0;
  for (std::size_t i : fresh) {
    const Cell& c = cm.leaves[i];
    marked[i] = c.level < ctx.p.levels && needs_split(cm, c, ctx.p.tol * ctx.lat.pixel(c.axis));
    n += marked[i];
  }
  return n;
}

// Centres for those of `leaves` that have none (one batch).
void ensure_centers(CellMesh& cm, const std::vector<std::size_t>& leaves, const SampleContext& ctx, RefineStats* st) {
  std::vector<std::size_t> missing;
  for (std::size_t i : leaves)
    if (cm.leaves[i].center < 0) missing.push_back(i);
  if (!missing.empty()) request_centers(cm, missing, ctx, st);
}

// One pass with the quad 2-refinement templates: criterion on the leaves without a centre
// sample, active edge nodes, the transition cells around them, their samples, split.
void refine_pass_quads(CellMesh& cm, std::vector<char>& edge_node, const SampleContext& ctx, RefineStats* st) {
  std::vector<std::size_t> fresh;
  for (std::size_t i = 0; i < cm.leaves.size(); ++i)
    if (cm.leaves[i].level < ctx.p.levels && cm.leaves[i].center < 0) fresh.push_back(i);
  request_centers(cm, fresh, ctx, st);
  auto t0 = std::chrono::steady_clock::now();
  std::vector<char> marked(cm.leaves.size(), 0);
  const std::size_t by_criterion = mark_by_criterion(cm, fresh, ctx, marked);
  st->seconds_criterion += seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  const std::vector<char> active = refine::active_nodes(cm, edge_node, marked);
  const refine::Transition t = refine::transition_cells(cm, active);
  st->seconds_balance += seconds_since(t0);
  ensure_centers(cm, t.leaves, ctx, st);
  // Each edge's cell, for the size of its sample window.
  std::vector<const Cell*> of;
  {
    FlatMap<const Cell*> at(t.edges.size());  // active vertex -> the first leaf around it
    for (std::size_t i : t.leaves)
      for (int v : cm.leaves[i].c)
        if (active[v] && !at.contains(std::uint64_t(v))) at[std::uint64_t(v)] = &cm.leaves[i];
    for (const auto& e : t.edges) of.push_back(*at.find(std::uint64_t(e.first)));
  }
  request_midpoints(cm, t.edges, of, ctx, st);
  t0 = std::chrono::steady_clock::now();
  refine::split_transitions(cm, active, edge_node);
  st->seconds_split += seconds_since(t0);
  st->split_per_pass.push_back(t.leaves.size());
  st->balance_per_pass.push_back(t.leaves.size() - by_criterion);
}

// One refinement pass: criterion on the leaves of level `pass`, the 1-level-difference pass,
// samples, split.
void refine_pass(CellMesh& cm, int pass, const SampleContext& ctx, RefineStats* st) {
  const RefineParams& p = ctx.p;
  std::vector<std::size_t> fresh;
  for (std::size_t i = 0; i < cm.leaves.size(); ++i)
    if (cm.leaves[i].level == pass && cm.leaves[i].center < 0) fresh.push_back(i);
  request_centers(cm, fresh, ctx, st);
  auto t = std::chrono::steady_clock::now();
  std::vector<char> marked(cm.leaves.size(), 0);
  const std::size_t split = mark_by_criterion(cm, fresh, ctx, marked);
  st->seconds_criterion += seconds_since(t);
  t = std::chrono::steady_clock::now();
  const std::size_t forced = refine::balance(cm, p.levels, marked, p.threads);
  st->seconds_balance += seconds_since(t);
  // Leaves of earlier levels that the balance marks have their centres from their own pass.
  std::vector<std::size_t> split_leaves;
  for (std::size_t i = 0; i < cm.leaves.size(); ++i)
    if (marked[i]) split_leaves.push_back(i);
  ensure_centers(cm, split_leaves, ctx, st);
  std::vector<std::pair<int, int>> edges;
  std::vector<const Cell*> of;
  for (std::size_t i : split_leaves)
    for (int k = 0; k < 4; ++k) {
      const Cell& c = cm.leaves[i];
      edges.emplace_back(c.c[k], c.c[(k + 1) % 4]);
      of.push_back(&c);
    }
  request_midpoints(cm, edges, of, ctx, st);
  t = std::chrono::steady_clock::now();
  refine::split_marked(cm, marked);
  st->seconds_split += seconds_since(t);
  st->split_per_pass.push_back(split + forced);
  st->balance_per_pass.push_back(forced);
}

}  // namespace

Mesh refine_mesh(const Mesh& preview, const std::vector<int>& face_axes, const std::vector<Ldi>& ldis,
                 const ScalarSource& src, double iso, const RefineParams& p, RefineStats* stats,
                 std::vector<int>* out_face_axes) {
  require(p.levels >= 1 && p.levels <= 8, "--refine-levels", "must be in [1, 8] (got " + std::to_string(p.levels) + ")");
  require(std::isfinite(p.tol) && p.tol > 0 && p.tol <= 100, "--refine-tol", "must be in (0, 100] pixels");
  RefineStats st;
  Lattice lat;
  lat.ldis = &ldis;
  // Lattice units per pixel: the triangle templates halve square cells (one bit per level); the
  // quad templates make cells whose corner means need up to three more bits per level.
  lat.scale = p.quad_templates ? 1L << (3 * p.levels) : 1L << p.levels;
  for (std::size_t k = 0; k < ldis.size(); ++k) lat.of_axis[ldis[k].axis] = int(k);
  auto t = std::chrono::steady_clock::now();
  CellMesh cm = refine::cells_from_preview(preview, face_axes, lat, src);
  st.cells_in = cm.leaves.size();
  st.seconds_cells = seconds_since(t);
  const SampleContext ctx{src, iso, lat, p};
  t = std::chrono::steady_clock::now();
  if (p.grow) st.cells_grown = refine::grow_boundaries(cm, ctx);
  st.seconds_grow = seconds_since(t);
  if (p.quad_templates) {
    std::vector<char> edge_node = refine::chessboard_edge_nodes(cm, lat.scale);
    for (int pass = 0; pass < p.levels; ++pass) refine_pass_quads(cm, edge_node, ctx, &st);
  } else {
    for (int pass = 0; pass < p.levels; ++pass) refine_pass(cm, pass, ctx, &st);
  }

  t = std::chrono::steady_clock::now();
  refine::Emitted e = refine::emit_faces(cm, &st.faces_dropped_invalid);
  Mesh m;
  m.vertices = std::move(cm.pos);
  std::vector<int> axes;
  for (const Ldi& l : ldis) axes.push_back(l.axis);
  // Each face's tests are independent: decided in parallel (0 keep, 1 degenerate, 2 trimmed),
  // kept in order.
  std::vector<char> verdict(e.faces.size());
  const long ne = long(e.faces.size());
  const int threads = p.threads > 0 ? p.threads : omp_get_max_threads();
#pragma omp parallel for schedule(static) num_threads(threads)
  for (long f = 0; f < ne; ++f) {
    // Grown faces only where the preview's trimming would have kept them: elsewhere another
    // direction's patch covers the surface better.
    verdict[f] = is_degenerate(m, e.faces[f])                                                ? 1
                 : e.grown[f] && !quad_passes_trim(m, e.faces[f], e.axes[f], axes, p.trim) ? 2
                                                                                           : 0;
  }
  std::vector<int> fa;
  m.faces.reserve(e.faces.size());
  fa.reserve(e.faces.size());
  for (std::size_t f = 0; f < e.faces.size(); ++f) {
    st.faces_dropped_trim += verdict[f] == 2;
    if (verdict[f] != 0) continue;
    m.faces.push_back(e.faces[f]);
    fa.push_back(e.axes[f]);
  }
  compact(m);
  for (const auto& f : m.faces) (Mesh::is_triangle(f) ? st.triangles : st.quads) += 1;
  st.seconds_faces = seconds_since(t);
  if (out_face_axes) *out_face_axes = std::move(fa);
  if (stats) *stats = std::move(st);
  return m;
}

}  // namespace hpv::ldi
