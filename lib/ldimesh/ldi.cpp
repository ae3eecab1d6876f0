#include "ldimesh/ldi.h"

#include <omp.h>

#include <cmath>

namespace hpv::ldi {

double Ldi::pixel_u() const { return box.extent()[u_axis()] / n; }
double Ldi::pixel_v() const { return box.extent()[v_axis()] / n; }

Vec3d Ldi::position(int i, int j, double depth) const {
  Vec3d p;
  p[axis] = depth;
  p[u_axis()] = box.lo[u_axis()] + (i + 0.5) * pixel_u();
  p[v_axis()] = box.lo[v_axis()] + (j + 0.5) * pixel_v();
  return p;
}

namespace {

// A crossing's depth t, with the gradient there where the refinement's last evaluation was at t
// itself (Newton's last step usually rounds to no change at all): the sample's normal then needs
// no evaluation of its own.
struct Crossing {
  double t;
  Vec3d grad;
  bool grad_known = false;
};

// Refines a bracketed crossing t in [a, b] (fa, fb of opposite sign, relative to iso) by
// safeguarded Newton steps (bisection where Newton leaves the bracket) to machine precision.
// `line` holds the source's terms of the ray's line.
Crossing refine_crossing(const ScalarSource& src, const ScalarSource::LineTerms& line, Vec3d p, int axis, double a,
                         double b, double fa, double iso) {
  Crossing x;
  x.t = 0.5 * (a + b);
  for (int it = 0; it < 60 && b - a > 1e-15 * (1 + std::fabs(a)); ++it) {
    const double t = x.t;
    p[axis] = t;
    Vec3d grad;
    double f = src.value_and_gradient_on_line(line, p, axis, &grad) - iso;
    if (f == 0) return {t, grad, true};
    if ((f < 0) == (fa < 0)) {
      a = t;
      fa = f;
    } else {
      b = t;
    }
    double g = grad[axis];
    double tn = g != 0 ? t - f / g : 0.5 * (a + b);
    if (!(tn > a && tn < b)) tn = 0.5 * (a + b);
    // Newton converges quadratically; stop once its step is negligible.
    bool done = std::fabs(tn - t) <= 1e-15 * (1 + std::fabs(t));
    x.t = tn;
    if (done) {
      if (tn == t) {
        x.grad = grad;
        x.grad_known = true;
      }
      break;
    }
  }
  return x;
}

// Every crossing on the segment of the ray through p (p's coordinate along axis a ignored) from
// depth lo to hi, appended by increasing depth.
void march_segment(const ScalarSource& src, double iso, int a, Vec3d p, double lo, double hi, double step,
                   std::vector<LdiSample>& out) {
  const double inv_l = 1 / src.lipschitz(a);  // 0 without a bound
  p[a] = lo;
  // A line that cannot reach iso has no sign change: the march would find nothing (the bound
  // holds for the whole line, so also for a segment of it).
  const auto [f_lo, f_hi] = src.line_range(p, a);
  if (!(iso >= f_lo && iso <= f_hi)) return;
  // Terms constant on the line are evaluated once, not at every step.
  const ScalarSource::LineTerms line = src.line_terms(p, a);
  double t0 = lo, f0 = src.value_on_line(line, p, a) - iso;
  while (t0 < hi) {
    // Within |f0| / L of t0 the field cannot reach iso; the 0.99 absorbs rounding.
    double t1 = std::min(hi, t0 + std::max(step, 0.99 * std::fabs(f0) * inv_l));
    p[a] = t1;
    double f1 = src.value_on_line(line, p, a) - iso;
    // A crossing: the sign changes (a sample exactly at iso counts with the positive side).
    if ((f0 < 0) != (f1 < 0)) {
      Crossing x = refine_crossing(src, line, p, a, t0, t1, f0, iso);
      if (!x.grad_known) {
        Vec3d q = p;
        q[a] = x.t;
        src.value_and_gradient_on_line(line, q, a, &x.grad);  // the gradient as gradient(q) gives it
      }
      out.push_back({x.t, normalize(x.grad)});
    }
    t0 = t1;
    f0 = f1;
  }
}

void march_ray(const ScalarSource& src, double iso, const Ldi& ldi, int i, int j, double step,
               std::vector<LdiSample>& out) {
  const int a = ldi.axis;
  march_segment(src, iso, a, ldi.position(i, j, 0), ldi.box.lo[a], ldi.box.hi[a], step, out);
}

}  // namespace

Ldi build_ldi(const ScalarSource& src, double iso, int axis, const LdiParams& prm) {
  Ldi ldi;
  ldi.axis = axis;
  ldi.n = prm.n;
  ldi.box = src.domain();
  const int n = prm.n;
  const double step = prm.step * ldi.box.extent()[axis] / n;
  // One row of rays per task; rows are concatenated in order, so the result does not depend on
  // the thread count.
  std::vector<std::vector<LdiSample>> rows(n);
  std::vector<std::vector<std::uint32_t>> counts(n, std::vector<std::uint32_t>(n));
  const int threads = prm.threads > 0 ? prm.threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      std::size_t before = rows[j].size();
      march_ray(src, iso, ldi, i, j, step, rows[j]);
      counts[j][i] = std::uint32_t(rows[j].size() - before);
    }
  }
  ldi.offsets.assign(std::size_t(n) * n + 1, 0);
  std::size_t total = 0;
  for (int j = 0; j < n; ++j) total += rows[j].size();
  ldi.samples.reserve(total);
  std::uint32_t k = 0;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      ldi.offsets[std::size_t(j) * n + i] = k;
      k += counts[j][i];
    }
    ldi.samples.insert(ldi.samples.end(), rows[j].begin(), rows[j].end());
  }
  ldi.offsets[std::size_t(n) * n] = k;
  return ldi;
}

std::vector<std::vector<LdiSample>> cast_segments(const ScalarSource& src, double iso, int axis,
                                                  const std::vector<RaySegment>& rays, double step, int threads) {
  std::vector<std::vector<LdiSample>> out(rays.size());
  const long n = long(rays.size());
  const int nt = threads > 0 ? threads : omp_get_max_threads();
  // Each segment writes only its own list: the result does not depend on the thread count.
#pragma omp parallel for schedule(dynamic, 64) num_threads(nt)
  for (long r = 0; r < n; ++r) {
    const RaySegment& s = rays[r];
    Vec3d p;
    p[(axis + 1) % 3] = s.u;
    p[(axis + 2) % 3] = s.v;
    march_segment(src, iso, axis, p, s.t0, s.t1, step, out[r]);
  }
  return out;
}

}  // namespace hpv::ldi
