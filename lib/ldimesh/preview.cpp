#include "ldimesh/preview.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace hpv::ldi {

namespace {

// Depth the tangent plane of a sample predicts at a pixel offset (du, dv) in world units.
// Where the normal is (almost) perpendicular to the ray the plane says nothing useful: the
// prediction stays at the sample's own depth and the match falls back to the nearest depth.
double predict_depth(const Ldi& l, const LdiSample& s, double du, double dv) {
  double na = s.normal[l.axis];
  if (std::fabs(na) < 1e-3) return s.depth;
  return s.depth - (s.normal[l.u_axis()] * du + s.normal[l.v_axis()] * dv) / na;
}

// Index (into l.samples) of the best match of s0 among the samples of pixel (i, j), -1 if none
// is acceptable. (du, dv) is the offset from s0's pixel to (i, j).
long best_match(const Ldi& l, const LdiSample& s0, int i, int j, double du, double dv, double max_cost) {
  if (i >= l.n || j >= l.n) return -1;
  std::size_t pix = std::size_t(j) * l.n + i;
  double best = max_cost;
  long found = -1;
  const double e0 = predict_depth(l, s0, du, dv);
  for (std::uint32_t k = l.offsets[pix]; k < l.offsets[pix + 1]; ++k) {
    const LdiSample& s = l.samples[k];
    // Crossings of opposite direction (entering versus leaving) never belong together.
    if (dot(s.normal, s0.normal) <= 0) continue;
    double cost = std::fabs(predict_depth(l, s, -du, -dv) - s0.depth) + std::fabs(e0 - s.depth);
    if (cost < best) {
      best = cost;
      found = long(k);
    }
  }
  return found;
}

// Appends the untrimmed quads of one LDI; vertex of sample k is base + k. Rows are matched in
// parallel and concatenated in order (the same quads for any thread count).
void ldi_quads(const Ldi& l, int base, double max_match_pixels, int threads,
               std::vector<std::array<int, 4>>& quads) {
  const double pu = l.pixel_u(), pv = l.pixel_v();
  const double max_cost = max_match_pixels * std::max(pu, pv);
  std::vector<std::vector<std::array<int, 4>>> rows(std::max(0, l.n - 1));
#pragma omp parallel for schedule(dynamic, 4) num_threads(threads)
  for (int j = 0; j < l.n - 1; ++j)
    for (int i = 0; i + 1 < l.n; ++i) {
      std::size_t pix = std::size_t(j) * l.n + i;
      for (std::uint32_t k = l.offsets[pix]; k < l.offsets[pix + 1]; ++k) {
        const LdiSample& s0 = l.samples[k];
        long m10 = best_match(l, s0, i + 1, j, pu, 0, max_cost);
        if (m10 < 0) continue;
        long m01 = best_match(l, s0, i, j + 1, 0, pv, max_cost);
        if (m01 < 0) continue;
        long m11 = best_match(l, s0, i + 1, j + 1, pu, pv, max_cost);
        if (m11 < 0) continue;
        // (i,j) -> (i+1,j) -> (i+1,j+1) -> (i,j+1) is counter-clockwise seen from +axis;
        // reversed where the gradient points to -axis.
        std::array<int, 4> q{base + int(k), base + int(m10), base + int(m11), base + int(m01)};
        if (s0.normal[l.axis] < 0) std::swap(q[1], q[3]);
        rows[j].push_back(q);
      }
    }
  std::size_t total = quads.size();
  for (const auto& r : rows) total += r.size();
  quads.reserve(total);  // one allocation: no regrowth copies
  for (const auto& r : rows) quads.insert(quads.end(), r.begin(), r.end());
}

}  // namespace

bool quad_passes_trim(const Mesh& m, const std::array<int, 4>& q, int axis, const std::vector<int>& axes,
                      double r) {
  // Triangles too (the refinement templates make them; combine re-trims the refined mesh).
  const int nc = corners(q);
  for (int c = 0; c < nc; ++c) {
    const Vec3d& v = m.vertices[q[c]];
    Vec3d n = cross(v - m.vertices[q[(c + nc - 1) % nc]], v - m.vertices[q[(c + 1) % nc]]);
    double best = 0;
    for (int d : axes) best = std::max(best, std::fabs(n[d]));
    if (!(best > 0) || std::fabs(n[axis]) < r * best) return false;
  }
  return true;
}

Mesh preview_mesh(const std::vector<Ldi>& ldis, const PreviewParams& p, PreviewStats* st,
                  std::vector<int>* face_axes) {
  std::vector<int> axes_of;
  Mesh m;
  std::vector<int> axes;
  std::vector<int> base;
  std::size_t samples = 0;
  for (const Ldi& l : ldis) samples += l.samples.size();
  m.vertices.reserve(samples);
  // Each quad starts at a sample of its LDI, one at most per sample: no regrowth copies (pages
  // reserved but never written cost nothing).
  m.faces.reserve(samples);
  axes_of.reserve(samples);
  for (const Ldi& l : ldis) {
    axes.push_back(l.axis);
    base.push_back(int(m.vertices.size()));
    for (int j = 0; j < l.n; ++j)
      for (int i = 0; i < l.n; ++i) {
        std::size_t pix = std::size_t(j) * l.n + i;
        for (std::uint32_t k = l.offsets[pix]; k < l.offsets[pix + 1]; ++k)
          m.vertices.push_back(l.position(i, j, l.samples[k].depth));
      }
  }
  std::size_t untrimmed = 0;
  const int threads = p.threads > 0 ? p.threads : omp_get_max_threads();
  for (std::size_t d = 0; d < ldis.size(); ++d) {
    std::vector<std::array<int, 4>> quads;
    ldi_quads(ldis[d], base[d], p.max_match_pixels, threads, quads);
    untrimmed += quads.size();
    // Each quad's test is independent: decided in parallel, kept in order.
    std::vector<char> keep(quads.size());
    const long nq = long(quads.size());
#pragma omp parallel for schedule(static) num_threads(threads)
    for (long q = 0; q < nq; ++q)
      keep[q] = quad_passes_trim(m, quads[q], ldis[d].axis, axes, p.trim) && !is_degenerate(m, quads[q]);
    for (long q = 0; q < nq; ++q)
      if (keep[q]) {
        m.faces.push_back(quads[q]);
        axes_of.push_back(ldis[d].axis);
      }
  }
  if (face_axes) *face_axes = std::move(axes_of);
  compact(m);
  if (st) {
    st->quads_untrimmed = untrimmed;
    st->quads = m.faces.size();
  }
  return m;
}

}  // namespace hpv::ldi
