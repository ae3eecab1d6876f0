// (C) Temporary c_min relaxation (thesis Sec. 3.2.2 C). A site at its minimum capacity is bad
// when its farthest point p is much closer to another site: |s_other - p| / |s - p| < z
// (z = 0.85 in the thesis). For every bad site, in index order: (1) it releases each point that
// is closer to another site below c_max (the site moves after every release, so it ends up
// holding only the points it is closest to), temporarily below c_min; (2) it takes points back
// from the sites nearest to it, nearest site first and each site's points in order of
// proximity, as long as that site stays at or above c_min, until it holds c_min again. Step (2)
// always completes because N >= S * c_min. The caller runs another exchange phase afterwards.
#include <algorithm>
#include <numeric>

#include "lccvd/diagram.h"
#include "lccvd/site_grid.h"

namespace hpv::lccvd {

namespace {

template <int D>
double dist2_to(const Geometry& geo, const float* x, const std::array<double, D>& s) {
  double d2 = 0;
  for (int a = 0; a < D; ++a) {
    const double d = geo.delta(a, s[a], x[a]);
    d2 += d * d;
  }
  return d2;
}

template <int D>
std::vector<std::uint32_t> find_bad_sites(const Diagram<D>& g, const SiteGrid<D>& grid, double z) {
  std::vector<std::uint32_t> bad;
  for (std::uint32_t s = 0; s < g.sites(); ++s) {
    if (g.pts[s].size() != g.cmin || g.pts[s].empty()) continue;
    std::size_t far = 0;
    double far_d2 = -1;
    for (std::size_t k = 0; k < g.pts[s].size(); ++k) {
      const double d2 = dist2_to<D>(g.geo, g.pts[s][k].x, g.site[s]);
      if (d2 > far_d2) { far_d2 = d2; far = k; }
    }
    double q[D];
    for (int a = 0; a < D; ++a) q[a] = g.pts[s][far].x[a];
    const auto [o, od2] = grid.nearest(q, s);
    if (o != UINT32_MAX && far_d2 > 0 && od2 < z * z * far_d2) bad.push_back(s);
  }
  return bad;
}

template <int D>
void release_points(Diagram<D>& g, const SiteGrid<D>& grid, std::uint32_t s) {
  for (std::size_t k = g.pts[s].size(); k-- > 0;) {
    if (k >= g.pts[s].size()) continue;
    double q[D];
    for (int a = 0; a < D; ++a) q[a] = g.pts[s][k].x[a];
    const auto [o, od2] = grid.nearest(q, s);
    if (o == UINT32_MAX || g.pts[o].size() >= g.cmax) continue;
    // The grid holds positions from the start of the round; compare with the current ones.
    if (dist2_to<D>(g.geo, g.pts[s][k].x, g.site[o]) < dist2_to<D>(g.geo, g.pts[s][k].x, g.site[s]) && g.pts[s].size() > 1)
      move_point(g, s, k, o);
  }
}

template <int D>
void refill(Diagram<D>& g, std::uint32_t s) {
  if (g.pts[s].size() >= g.cmin) return;
  std::vector<std::uint32_t> order(g.sites());
  std::iota(order.begin(), order.end(), 0u);
  std::vector<double> d2(g.sites());
  for (std::uint32_t o = 0; o < g.sites(); ++o) {
    double e = 0;
    for (int a = 0; a < D; ++a) {
      const double d = g.geo.delta(a, g.site[s][a], g.site[o][a]);
      e += d * d;
    }
    d2[o] = e;
  }
  std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) { return d2[a] < d2[b] || (d2[a] == d2[b] && a < b); });
  for (std::uint32_t o : order) {
    if (o == s || g.pts[o].size() <= g.cmin) continue;
    // o's points by distance to the bad site's current position.
    std::vector<std::pair<double, std::uint32_t>> cand;
    for (std::size_t k = 0; k < g.pts[o].size(); ++k)
      cand.push_back({dist2_to<D>(g.geo, g.pts[o][k].x, g.site[s]), g.pts[o][k].id});
    std::sort(cand.begin(), cand.end());
    for (const auto& [d, id] : cand) {
      if (g.pts[s].size() >= g.cmin || g.pts[o].size() <= g.cmin) break;
      std::size_t k = 0;
      while (g.pts[o][k].id != id) ++k;  // slots move when others leave: find it again
      move_point(g, o, k, s);
    }
    if (g.pts[s].size() >= g.cmin) break;
  }
}

}  // namespace

template <int D>
std::uint32_t relax_round(Diagram<D>& g, double z) {
  refresh_sites(g);
  const std::vector<std::array<double, D>> snapshot = g.site;
  SiteGrid<D> grid(g.geo, snapshot);
  const auto bad = find_bad_sites(g, grid, z);
  for (std::uint32_t s : bad) {
    release_points(g, grid, s);
    refill(g, s);
  }
  refresh_sites(g);
  return std::uint32_t(bad.size());
}

template std::uint32_t relax_round<2>(Diagram<2>&, double);
template std::uint32_t relax_round<3>(Diagram<3>&, double);

}  // namespace hpv::lccvd
