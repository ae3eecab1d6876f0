#include "render/macrocell.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace hpv {

template <class T>
MacrocellGrid build_macrocells(const Volume<T>& v, int brick) {
  if (brick < 1) throw InputError("macrocell brick size must be >= 1");
  MacrocellGrid g;
  g.brick = brick;
  const int nx = v.grid.dims[0], ny = v.grid.dims[1], nz = v.grid.dims[2];
  g.bx = (nx + brick - 1) / brick;
  g.by = (ny + brick - 1) / brick;
  g.bz = (nz + brick - 1) / brick;
  g.origin = v.grid.origin;
  g.brick_size = v.grid.spacing * double(brick);
  const std::size_t nb = std::size_t(g.bx) * g.by * g.bz;
  g.lo.assign(nb, 0.f);
  g.hi.assign(nb, 0.f);
#pragma omp parallel for schedule(dynamic, 1)
  for (int bk = 0; bk < g.bz; ++bk) {
    for (int bj = 0; bj < g.by; ++bj) {
      for (int bi = 0; bi < g.bx; ++bi) {
        const int i0 = std::max(bi * brick - 1, 0), i1 = std::min((bi + 1) * brick, nx - 1);
        const int j0 = std::max(bj * brick - 1, 0), j1 = std::min((bj + 1) * brick, ny - 1);
        const int k0 = std::max(bk * brick - 1, 0), k1 = std::min((bk + 1) * brick, nz - 1);
        T lo = v.at(i0, j0, k0), hi = lo;
        for (int k = k0; k <= k1; ++k)
          for (int j = j0; j <= j1; ++j) {
            const T* row = &v.data[(std::size_t(k) * ny + j) * nx];
            for (int i = i0; i <= i1; ++i) {
              lo = std::min(lo, row[i]);
              hi = std::max(hi, row[i]);
            }
          }
        const std::size_t b = (std::size_t(bk) * g.by + bj) * g.bx + bi;
        g.lo[b] = float(lo);
        g.hi[b] = float(hi);
      }
    }
  }
  return g;
}

template MacrocellGrid build_macrocells(const Volume<std::uint8_t>&, int);
template MacrocellGrid build_macrocells(const Volume<std::uint16_t>&, int);
template MacrocellGrid build_macrocells(const Volume<float>&, int);

MacrocellGrid build_macrocells(const AnyVolume& v, int brick) {
  return std::visit([&](const auto& x) { return build_macrocells(x, brick); }, v);
}

namespace {

// Largest alpha of the exact TF over [a, b]: piecewise linear, so the maximum is at an end or
// at a control point inside.
double max_alpha_exact(const TransferFunction& tf, double a, double b) {
  double m = std::max(tf.eval(a).w, tf.eval(b).w);
  for (const TFPoint& p : tf.points)
    if (p.x > a && p.x < b) m = std::max(m, p.a);
  return m;
}

// Largest alpha the lookup table can return for x in [a, b] (it interpolates neighbours).
double max_alpha_lut(const std::vector<Vec4f>& lut, double a, double b) {
  const int n = int(lut.size());
  int i0 = std::clamp(int(std::floor(a * (n - 1))), 0, n - 1);
  int i1 = std::clamp(int(std::ceil(b * (n - 1))), 0, n - 1);
  float m = 0;
  for (int i = i0; i <= i1; ++i) m = std::max(m, lut[i].w);
  return m;
}

}  // namespace

bool range_is_transparent(const TransferFunction& tf, const std::vector<Vec4f>& lut, double lo, double hi,
                          double tf_scale, double tf_offset) {
  // Pad the interval: float interpolation may overshoot a brick's range by an ulp.
  const double pad = 1e-5;
  double a = lo * tf_scale + tf_offset, c = hi * tf_scale + tf_offset;
  if (a > c) std::swap(a, c);
  a = std::clamp(a - pad, 0.0, 1.0);
  c = std::clamp(c + pad, 0.0, 1.0);
  return max_alpha_exact(tf, a, c) <= 0 && (lut.empty() || max_alpha_lut(lut, a, c) <= 0);
}

void classify_macrocells(MacrocellGrid& g, const TransferFunction& tf, const std::vector<Vec4f>& lut,
                         double tf_scale, double tf_offset) {
  g.opaque.assign(g.lo.size(), 1);
  for (std::size_t b = 0; b < g.lo.size(); ++b)
    g.opaque[b] = range_is_transparent(tf, lut, g.lo[b], g.hi[b], tf_scale, tf_offset) ? 0 : 1;
}

MacrocellView macrocell_view(const MacrocellGrid& g) {
  MacrocellView v;
  v.opaque = g.opaque.data();
  v.bx = g.bx;
  v.by = g.by;
  v.bz = g.bz;
  v.origin = g.origin;
  v.brick_size = g.brick_size;
  return v;
}

double transparent_fraction(const MacrocellGrid& g) {
  if (g.opaque.empty()) return 0;
  std::size_t n = std::count(g.opaque.begin(), g.opaque.end(), std::uint8_t(0));
  return double(n) / double(g.opaque.size());
}

}  // namespace hpv
