#include "ldimesh/distance.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>

#include "ldimesh/marching_cubes.h"

namespace hpv::ldi {

nlohmann::json to_json(const ErrorStats& e) {
  return {{"count", e.count}, {"mean", e.mean}, {"rms", e.rms}, {"max", e.max}};
}

ErrorStats summarize(const std::vector<double>& d, double unit) {
  ErrorStats e;
  e.count = d.size();
  if (d.empty()) return e;
  double s = 0, s2 = 0, mx = 0;
  for (double x : d) {
    s += x;
    s2 += x * x;
    mx = std::max(mx, x);
  }
  e.mean = s / d.size() / unit;
  e.rms = std::sqrt(s2 / d.size()) / unit;
  e.max = mx / unit;
  return e;
}

// Closest point on a triangle by Voronoi regions (Ericson, Real-Time Collision Detection 5.1.5).
double point_triangle_distance(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  Vec3d ab = b - a, ac = c - a, ap = p - a;
  double d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return length(ap);
  Vec3d bp = p - b;
  double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return length(bp);
  double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return length(p - (a + ab * (d1 / (d1 - d3))));
  Vec3d cp = p - c;
  double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return length(cp);
  double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return length(p - (a + ac * (d2 / (d2 - d6))));
  double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return length(p - (b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))));
  double denom = 1 / (va + vb + vc);
  return length(p - (a + ab * (vb * denom) + ac * (vc * denom)));
}

TriangleIndex::TriangleIndex(const Mesh& m) {
  Mesh t = triangulate(m);
  v_ = t.vertices;
  for (const auto& f : t.faces) tris_.push_back({f[0], f[1], f[2]});
  if (tris_.empty()) return;
  Vec3d lo = v_[tris_[0][0]], hi = lo;
  double edge = 0;
  for (const auto& tr : tris_) {
    for (int c = 0; c < 3; ++c)
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], v_[tr[c]][a]);
        hi[a] = std::max(hi[a], v_[tr[c]][a]);
      }
    edge += length(v_[tr[1]] - v_[tr[0]]);
  }
  edge /= tris_.size();
  Vec3d ext = hi - lo;
  // Cells about two mean edges wide, at most ~4 cells per triangle (bounded memory).
  double ext_max = std::max(ext.x, std::max(ext.y, ext.z));
  cell_ = std::max({2 * edge, ext_max / 1024, 1e-12});
  auto cells_for = [&](double c) {
    double total = 1;
    for (int a = 0; a < 3; ++a) total *= std::floor(ext[a] / c) + 1;
    return total;
  };
  while (cells_for(cell_) > 4.0 * tris_.size() + 64) cell_ *= 1.25;
  for (int a = 0; a < 3; ++a) n_[a] = int(std::floor(ext[a] / cell_)) + 1;
  lo_ = lo;
  const std::size_t ncell = std::size_t(n_[0]) * n_[1] * n_[2];
  auto cell_range = [&](const std::array<int, 3>& tr, std::array<int, 3>& c0, std::array<int, 3>& c1) {
    for (int a = 0; a < 3; ++a) {
      double mn = std::min({v_[tr[0]][a], v_[tr[1]][a], v_[tr[2]][a]});
      double mx = std::max({v_[tr[0]][a], v_[tr[1]][a], v_[tr[2]][a]});
      c0[a] = std::clamp(int((mn - lo_[a]) / cell_), 0, n_[a] - 1);
      c1[a] = std::clamp(int((mx - lo_[a]) / cell_), 0, n_[a] - 1);
    }
  };
  std::vector<std::uint32_t> count(ncell + 1, 0);
  for (int pass = 0; pass < 2; ++pass) {
    for (std::uint32_t t = 0; t < tris_.size(); ++t) {
      std::array<int, 3> c0, c1;
      cell_range(tris_[t], c0, c1);
      for (int z = c0[2]; z <= c1[2]; ++z)
        for (int y = c0[1]; y <= c1[1]; ++y)
          for (int x = c0[0]; x <= c1[0]; ++x) {
            std::size_t c = (std::size_t(z) * n_[1] + y) * n_[0] + x;
            if (pass == 0) ++count[c + 1];
            else items_[count[c]++] = t;
          }
    }
    if (pass == 0) {
      for (std::size_t c = 0; c < ncell; ++c) count[c + 1] += count[c];
      start_ = count;
      items_.resize(count[ncell]);
    }
  }
}

double TriangleIndex::distance(const Vec3d& p) const {
  if (tris_.empty()) return INFINITY;
  std::array<int, 3> pc;
  for (int a = 0; a < 3; ++a) pc[a] = std::clamp(int(std::floor((p[a] - lo_[a]) / cell_)), 0, n_[a] - 1);
  double best = INFINITY;
  const int max_ring = std::max({n_[0], n_[1], n_[2]});
  for (int r = 0; r <= max_ring; ++r) {
    // Cells of Chebyshev ring r around pc.
    for (int z = pc[2] - r; z <= pc[2] + r; ++z) {
      if (z < 0 || z >= n_[2]) continue;
      for (int y = pc[1] - r; y <= pc[1] + r; ++y) {
        if (y < 0 || y >= n_[1]) continue;
        bool shell_zy = std::abs(z - pc[2]) == r || std::abs(y - pc[1]) == r;
        for (int x = pc[0] - r; x <= pc[0] + r; x += (shell_zy ? 1 : std::max(1, 2 * r))) {
          if (x < 0 || x >= n_[0]) continue;
          std::size_t c = (std::size_t(z) * n_[1] + y) * n_[0] + x;
          for (std::uint32_t k = start_[c]; k < start_[c + 1]; ++k) {
            const auto& t = tris_[items_[k]];
            best = std::min(best, point_triangle_distance(p, v_[t[0]], v_[t[1]], v_[t[2]]));
          }
        }
      }
    }
    // Every cell of ring r+1 is at least r cells away from p along some axis.
    if (best <= r * cell_) break;
  }
  return best;
}

namespace {

// Newton steps onto f = iso from p. The source is evaluated at every point but the last, unless
// the last step left the point unchanged (converged to the last bit): then f - iso and the
// gradient there are kept (`evaluated`), and a caller checking the result needs no evaluation.
struct Projection {
  Vec3d p;
  bool evaluated = false;
  double f = 0;  // value - iso at p, if evaluated
  Vec3d grad;    // gradient at p, if evaluated
};

// Bit for bit equal (a signed zero counts as a change: a source may tell them apart).
bool same_bits(const Vec3d& a, const Vec3d& b) {
  const double x[3] = {a.x, a.y, a.z}, y[3] = {b.x, b.y, b.z};
  return std::memcmp(x, y, sizeof x) == 0;
}

Projection newton_projection(const ScalarSource& src, double iso, Vec3d p) {
  Projection r;
  for (int it = 0; it < 50; ++it) {
    Vec3d g;
    double f = src.value_and_gradient(p, &g) - iso;
    double g2 = dot(g, g);
    if (!(g2 > 0)) {
      r = {p, true, f, g};
      return r;
    }
    Vec3d step = g * (f / g2);
    const Vec3d next = p - step;
    const bool unchanged = same_bits(next, p);
    p = next;
    if (length(step) < 1e-14) {
      r.p = p;
      if (unchanged) {
        r.evaluated = true;
        r.f = f;
        r.grad = g;
      }
      return r;
    }
  }
  r.p = p;
  return r;
}

// Converged: the linearized distance |f| / |grad f| to the surface is below `tol`.
bool converged(double f, const Vec3d& grad, double tol) {
  double g = length(grad);
  return std::isfinite(f) && (f == 0 || (g > 0 && std::fabs(f) / g <= tol));
}

// The same at p, evaluated there; *grad receives the gradient at p.
bool on_surface(const ScalarSource& src, double iso, const Vec3d& p, double tol, Vec3d* grad) {
  double f = src.value_and_gradient(p, grad) - iso;
  return converged(f, *grad, tol);
}

}  // namespace

Vec3d project_to_surface(const ScalarSource& src, double iso, Vec3d p) { return newton_projection(src, iso, p).p; }

bool snap_to_surface(const ScalarSource& src, double iso, const Vec3d& p, double max_move, Vec3d* q,
                     Vec3d* grad_q) {
  const double tol = 1e-9 * max_move;
  const Projection proj = newton_projection(src, iso, p);
  const Vec3d& n = proj.p;
  Vec3d grad_n = proj.grad;
  if (length(n - p) <= max_move &&
      (proj.evaluated ? converged(proj.f, grad_n, tol) : on_surface(src, iso, n, tol, &grad_n))) {
    *q = n;
    if (grad_q) *grad_q = grad_n;
    return true;
  }
  Vec3d g = src.gradient(p);
  if (!(length(g) > 0)) return false;
  if (!snap_along(src, iso, p, normalize(g), max_move, q)) return false;
  if (grad_q) *grad_q = src.gradient(*q);
  return true;
}

bool snap_along(const ScalarSource& src, double iso, const Vec3d& p, const Vec3d& dir, double max_move, Vec3d* q) {
  const double f0 = src.value(p) - iso;
  if (f0 == 0) {
    *q = p;
    return true;
  }
  const bool pos = f0 > 0;
  const int steps = 8;
  for (int k = 1; k <= steps; ++k) {
    for (double sgn : {1.0, -1.0}) {
      double b = sgn * max_move * k / steps, a = sgn * max_move * (k - 1) / steps;
      if ((src.value(p + dir * b) - iso > 0) == pos) continue;
      // The points at a and b, whose sides are known (at a = 0, p itself): once the halvings of
      // t get finer than the points' coordinates, a midpoint is one of them bit for bit and has
      // its side without an evaluation.
      Vec3d pa = k == 1 ? p : p + dir * a, pb = p + dir * b;
      for (int it = 0; it < 60; ++it) {  // a on p's side, b beyond the crossing
        double m = 0.5 * (a + b);
        // a and b adjacent: further halvings cannot change 0.5 * (a + b), so stopping here
        // gives the same point as the full 60 rounds.
        if (m == a || m == b) break;
        const Vec3d pm = p + dir * m;
        if (same_bits(pm, pa) || (!same_bits(pm, pb) && (src.value(pm) - iso > 0) == pos)) {
          a = m;
          pa = pm;
        } else {
          b = m;
          pb = pm;
        }
      }
      *q = p + dir * (0.5 * (a + b));
      return true;
    }
  }
  return false;
}

Reference make_reference(const ScalarSource& src, double iso, int cells, int threads) {
  Reference r;
  McParams p;
  p.cells = cells;
  p.threads = threads;
  r.mesh = marching_cubes(src, iso, p);
  r.cells = cells;
  r.surface_points = r.mesh.vertices;
  if (src.analytic()) {
    const long n = long(r.surface_points.size());
#pragma omp parallel for schedule(static) num_threads(threads > 0 ? threads : omp_get_max_threads())
    for (long i = 0; i < n; ++i) r.surface_points[i] = project_to_surface(src, iso, r.surface_points[i]);
  }
  return r;
}

Accuracy measure_accuracy(const Mesh& m, const ScalarSource& src, double iso, const Reference& ref,
                          int threads) {
  const int nt = threads > 0 ? threads : omp_get_max_threads();
  const double unit = src.domain().size();
  Accuracy acc;
  std::vector<Vec3d> centroids;
  for (const auto& f : triangulate(m).faces)
    centroids.push_back((m.vertices[f[0]] + m.vertices[f[1]] + m.vertices[f[2]]) * (1.0 / 3));
  std::unique_ptr<TriangleIndex> ref_idx;
  if (!src.analytic()) ref_idx = std::make_unique<TriangleIndex>(ref.mesh);
  auto forward = [&](const std::vector<Vec3d>& pts) {
    std::vector<double> d(pts.size());
    const long n = long(pts.size());
#pragma omp parallel for schedule(dynamic, 256) num_threads(nt)
    for (long i = 0; i < n; ++i)
      d[i] = ref_idx ? ref_idx->distance(pts[i]) : length(project_to_surface(src, iso, pts[i]) - pts[i]);
    return summarize(d, unit);
  };
  acc.forward = forward(m.vertices);
  acc.forward_centroids = forward(centroids);
  if (!m.faces.empty()) {
    TriangleIndex idx(m);
    std::vector<double> bwd(ref.surface_points.size());
    const long nr = long(bwd.size());
#pragma omp parallel for schedule(dynamic, 256) num_threads(nt)
    for (long i = 0; i < nr; ++i) bwd[i] = idx.distance(ref.surface_points[i]);
    acc.backward = summarize(bwd, unit);
  }
  return acc;
}

}  // namespace hpv::ldi
