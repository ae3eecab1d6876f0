// Nearest-site queries on a uniform cell grid (about two sites per cell), with toroidal
// distances on periodic axes: the relaxation's "closest other site" and the metrics' Voronoi
// cells (delta_c) and minimum distances (alpha) need periodic images, which the k-d tree of the
// initialization does not handle. The search visits shells of cells around the query's cell
// until no closer site can remain.
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "lccvd/geometry.h"

namespace hpv::lccvd {

template <int D>
class SiteGrid {
 public:
  using Pos = std::array<double, D>;

  SiteGrid(const Geometry& geo, const std::vector<Pos>& sites) : geo_(geo), sites_(sites) {
    const std::size_t S = sites.size();
    for (int a = 0; a < D; ++a) {
      if (geo.periodic[a]) { lo_[a] = geo.lo[a]; ext_[a] = geo.len[a]; continue; }
      double mn = std::numeric_limits<double>::max(), mx = -mn;
      for (const Pos& s : sites) { mn = std::min(mn, s[a]); mx = std::max(mx, s[a]); }
      if (S == 0) mn = mx = 0;
      lo_[a] = mn;
      ext_[a] = std::max(mx - mn, 1e-300);
    }
    // Cell size from the volume per site, so that a cell holds about two sites.
    double vol = 1;
    for (int a = 0; a < D; ++a) vol *= ext_[a];
    const double h = std::pow(vol * 2.0 / double(std::max<std::size_t>(S, 1)), 1.0 / D);
    std::size_t cells = 1;
    for (int a = 0; a < D; ++a) {
      n_[a] = int(std::clamp(std::floor(ext_[a] / std::max(h, 1e-300)), 1.0, 4096.0));
      h_[a] = ext_[a] / n_[a];
      cells *= std::size_t(n_[a]);
    }
    start_.assign(cells + 1, 0);
    std::vector<std::uint32_t> cell_of(S);
    for (std::size_t i = 0; i < S; ++i) {
      cell_of[i] = std::uint32_t(cell_index(sites[i].data()));
      ++start_[cell_of[i] + 1];
    }
    for (std::size_t c = 0; c < cells; ++c) start_[c + 1] += start_[c];
    items_.resize(S);
    std::vector<std::uint32_t> fill(start_.begin(), start_.end() - 1);
    for (std::size_t i = 0; i < S; ++i) items_[fill[cell_of[i]]++] = std::uint32_t(i);
  }

  // Nearest site to q other than `exclude` (pass UINT32_MAX for none): (index, squared distance).
  // Ties go to the lower index. Returns (UINT32_MAX, inf) when there is no other site.
  std::pair<std::uint32_t, double> nearest(const double* q, std::uint32_t exclude = UINT32_MAX) const {
    std::uint32_t best = UINT32_MAX;
    double best_d2 = std::numeric_limits<double>::infinity();
    int c[D];
    double outside = 0;  // distance from q to the grid box on non-periodic axes
    for (int a = 0; a < D; ++a) {
      double t = (geo_.periodic[a] ? geo_.wrap(a, q[a]) : q[a]) - lo_[a];
      if (!geo_.periodic[a]) outside = std::max(outside, std::max(-t, t - ext_[a]));
      c[a] = std::clamp(int(std::floor(t / h_[a])), 0, n_[a] - 1);
    }
    double hmin = h_[0];
    int nmax = n_[0];
    for (int a = 1; a < D; ++a) { hmin = std::min(hmin, h_[a]); nmax = std::max(nmax, n_[a]); }
    for (int r = 0; r <= nmax; ++r) {
      visit_shell(c, r, [&](std::size_t cell) {
        for (std::uint32_t s = start_[cell]; s < start_[cell + 1]; ++s) {
          const std::uint32_t i = items_[s];
          if (i == exclude) continue;
          const double d2 = distance2(q, sites_[i].data());
          if (d2 < best_d2 || (d2 == best_d2 && i < best)) { best_d2 = d2; best = i; }
        }
      });
      // Sites in shells beyond r are at least r * hmin - outside away.
      const double bound = r * hmin - outside;
      if (best != UINT32_MAX && bound > 0 && best_d2 <= bound * bound) break;
    }
    return {best, best_d2};
  }

  double distance2(const double* a, const double* b) const {
    double d2 = 0;
    for (int k = 0; k < D; ++k) {
      const double d = geo_.delta(k, a[k], b[k]);
      d2 += d * d;
    }
    return d2;
  }

 private:
  std::size_t cell_index(const double* p) const {
    std::size_t idx = 0;
    for (int a = D - 1; a >= 0; --a) {
      double t = (geo_.periodic[a] ? geo_.wrap(a, p[a]) : p[a]) - lo_[a];
      int ci = std::clamp(int(std::floor(t / h_[a])), 0, n_[a] - 1);
      idx = idx * std::size_t(n_[a]) + std::size_t(ci);
    }
    return idx;
  }

  // Calls f(cell) for every cell at Chebyshev distance exactly r from c (wrapping on periodic
  // axes; cells outside a non-periodic grid are skipped).
  template <class F>
  void visit_shell(const int* c, int r, F&& f) const {
    int off[D];
    for (int a = 0; a < D; ++a) off[a] = -r;
    while (true) {
      int cheb = 0;
      for (int a = 0; a < D; ++a) cheb = std::max(cheb, std::abs(off[a]));
      if (cheb == r) {
        std::size_t idx = 0;
        bool ok = true;
        for (int a = D - 1; a >= 0 && ok; --a) {
          int ci = c[a] + off[a];
          if (geo_.periodic[a]) {
            if (2 * std::abs(off[a]) > n_[a] + 1) { ok = false; break; }  // beyond half the box: seen already
            ci = ((ci % n_[a]) + n_[a]) % n_[a];
          } else if (ci < 0 || ci >= n_[a]) {
            ok = false;
            break;
          }
          idx = idx * std::size_t(n_[a]) + std::size_t(ci);
        }
        if (ok) f(idx);
      }
      int a = 0;
      while (a < D && ++off[a] > r) { off[a] = -r; ++a; }
      if (a == D) break;
    }
  }

  Geometry geo_;
  const std::vector<Pos>& sites_;
  std::array<double, D> lo_{}, ext_{}, h_{};
  std::array<int, D> n_{};
  std::vector<std::uint32_t> start_, items_;
};

}  // namespace hpv::lccvd
