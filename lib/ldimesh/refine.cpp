#include "ldimesh/refine.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "core/error.h"
#include "ldimesh/preview.h"
#include "ldimesh/refine_cells.h"
#include "ldimesh/refine_growth.h"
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
  const auto &a = cm.vert[c.c[0]], &b = cm.vert[c.c[2]];
  r.U = (a.U + b.U) / 2;
  r.V = (a.V + b.V) / 2;
  r.from = c.c;
  r.count = 4;
  r.reach = cell_size(lat, c);
  r.max_cost = max_match * cell_size(lat, c);
  return r;
}

// Requests the centres of the given leaves (one batch) and stores them in the cells.
void request_centers(CellMesh& cm, const std::vector<std::size_t>& leaves, const SampleContext& ctx, RefineStats* st) {
  std::vector<SampleRequest> req;
  for (std::size_t i : leaves) req.push_back(center_request(cm, ctx.lat, cm.leaves[i], ctx.p.max_match_pixels));
  std::vector<int> v = refine::resolve_samples(cm, req, ctx, st);
  for (std::size_t k = 0; k < leaves.size(); ++k) cm.leaves[leaves[k]].center = v[k];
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

// Requests the midpoints of the marked leaves' edges that have none yet (one batch).
void request_midpoints(CellMesh& cm, const std::vector<char>& marked, const SampleContext& ctx, RefineStats* st) {
  std::vector<SampleRequest> req;
  std::vector<std::uint64_t> keys;
  std::unordered_map<std::uint64_t, char> asked;
  for (std::size_t i = 0; i < cm.leaves.size(); ++i) {
    if (!marked[i]) continue;
    const Cell& c = cm.leaves[i];
    for (int k = 0; k < 4; ++k) {
      const int a = c.c[k], b = c.c[(k + 1) % 4];
      const std::uint64_t e = ukey(a, b);
      if (cm.midpoint.count(e) || !asked.emplace(e, 1).second) continue;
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
  }
  std::vector<int> v = refine::resolve_samples(cm, req, ctx, st);
  for (std::size_t k = 0; k < keys.size(); ++k) cm.midpoint.emplace(keys[k], v[k]);
}

// One refinement pass: criterion on the leaves of level `pass`, the 1-level-difference pass,
// samples, split.
void refine_pass(CellMesh& cm, int pass, const SampleContext& ctx, RefineStats* st) {
  const RefineParams& p = ctx.p;
  std::vector<std::size_t> fresh;
  for (std::size_t i = 0; i < cm.leaves.size(); ++i)
    if (cm.leaves[i].level == pass && cm.leaves[i].center < 0) fresh.push_back(i);
  request_centers(cm, fresh, ctx, st);
  std::vector<char> marked(cm.leaves.size(), 0);
  std::size_t split = 0;
  for (std::size_t i : fresh) {
    const Cell& c = cm.leaves[i];
    marked[i] = needs_split(cm, c, p.tol * ctx.lat.pixel(c.axis));
    split += marked[i];
  }
  const std::size_t forced = refine::balance(cm, p.levels, marked);
  // Leaves of earlier levels that the balance marks have their centres from their own pass.
  std::vector<std::size_t> missing;
  for (std::size_t i = 0; i < cm.leaves.size(); ++i)
    if (marked[i] && cm.leaves[i].center < 0) missing.push_back(i);
  if (!missing.empty()) request_centers(cm, missing, ctx, st);
  request_midpoints(cm, marked, ctx, st);
  refine::split_marked(cm, marked);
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
  lat.scale = 1 << p.levels;
  for (std::size_t k = 0; k < ldis.size(); ++k) lat.of_axis[ldis[k].axis] = int(k);
  CellMesh cm = refine::cells_from_preview(preview, face_axes, lat, src);
  st.cells_in = cm.leaves.size();
  const SampleContext ctx{src, iso, lat, p};
  if (p.grow) st.cells_grown = refine::grow_boundaries(cm, ctx);
  for (int pass = 0; pass < p.levels; ++pass) refine_pass(cm, pass, ctx, &st);

  refine::Emitted e = refine::emit_faces(cm, &st.faces_dropped_invalid);
  Mesh m;
  m.vertices = std::move(cm.pos);
  std::vector<int> axes;
  for (const Ldi& l : ldis) axes.push_back(l.axis);
  std::vector<int> fa;
  for (std::size_t f = 0; f < e.faces.size(); ++f) {
    if (is_degenerate(m, e.faces[f])) continue;
    // Grown faces only where the preview's trimming would have kept them: elsewhere another
    // direction's patch covers the surface better.
    if (e.grown[f] && !quad_passes_trim(m, e.faces[f], e.axes[f], axes, p.trim)) {
      ++st.faces_dropped_trim;
      continue;
    }
    m.faces.push_back(e.faces[f]);
    fa.push_back(e.axes[f]);
  }
  compact(m);
  for (const auto& f : m.faces) (Mesh::is_triangle(f) ? st.triangles : st.quads) += 1;
  if (out_face_axes) *out_face_axes = std::move(fa);
  if (stats) *stats = std::move(st);
  return m;
}

}  // namespace hpv::ldi
