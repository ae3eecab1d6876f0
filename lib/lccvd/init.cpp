// (A) Site initialization (thesis Sec. 3.2.2 A): sites at S distinct random points; in site
// order each takes its c_min nearest unassigned points (k-d tree with removal); the points left
// go, in index order, to the nearest site (at its initial position) that is below c_max, full
// sites leaving the tree. Frames after the first carry the assignment over instead. The first
// phase runs its queries in parallel with the sequential loop's result (take_nearest_points).
#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <optional>
#include <random>

#include "core/error.h"
#include "lccvd/diagram.h"
#include "lccvd/kdtree.h"
#include "lccvd/trace.h"

namespace hpv::lccvd {

namespace {

// Point k's coordinates, imaged nearest to `near` on periodic axes.
template <int D>
Slot<D> slot_near(const Geometry& geo, const float* pos, std::uint32_t k, const double* near) {
  Slot<D> s;
  s.id = k;
  for (int a = 0; a < D; ++a) {
    const double x = pos[std::size_t(k) * D + a];
    s.x[a] = float(near[a] + geo.delta(a, near[a], x));
  }
  return s;
}

}  // namespace

std::vector<std::uint32_t> random_points(std::size_t n, std::size_t S, std::uint64_t seed) {
  std::vector<std::uint32_t> idx(n);
  std::iota(idx.begin(), idx.end(), 0u);
  std::mt19937_64 rng(seed);
  for (std::size_t k = 0; k < S; ++k) {
    std::uniform_int_distribution<std::size_t> pick(k, n - 1);
    std::swap(idx[k], idx[pick(rng)]);
  }
  idx.resize(S);
  return idx;
}

namespace {

// The common start of both initializations: S sites at distinct random points (seeded), empty;
// returns their positions as floats (for a k-d tree over the sites).
template <int D>
std::vector<float> place_random_sites(Diagram<D>& g, const float* pos, std::size_t n, std::uint64_t seed) {
  const std::size_t S = g.sites();
  require(S >= 1 && n >= S && std::size_t(g.cmin) * S <= n && std::size_t(g.cmax) * S >= n, "lccvd",
          "inconsistent capacities");
  const auto seeds = random_points(n, S, seed);
  std::vector<float> start(S * D);
  for (std::size_t s = 0; s < S; ++s) {
    for (int a = 0; a < D; ++a) {
      g.site[s][a] = pos[std::size_t(seeds[s]) * D + a];
      start[s * D + a] = pos[std::size_t(seeds[s]) * D + a];
    }
    g.pts[s].clear();
    g.pts[s].reserve(g.cmin);
    g.version[s] = 0;
    g.stable[s].clear();
  }
  return start;
}

}  // namespace

// Whether the balls (centre a, radius ra) and (b, rb) may share a point (Euclidean, as the
// tree's queries), with a margin far above the rounding of the distances.
template <int D>
bool balls_may_touch(const std::array<double, D>& a, double ra, const std::array<double, D>& b, double rb) {
  double d2 = 0;
  for (int k = 0; k < D; ++k) d2 += (a[k] - b[k]) * (a[k] - b[k]);
  const double reach = (ra + rb) * (1 + 1e-6) + 1e-300;
  return d2 <= reach * reach;
}

// (A)'s first phase: in site order, each site takes its c_min nearest unassigned points. Run in
// rounds: the queries of the next sites run in parallel on the tree as it stands, then the
// longest prefix of them whose balls (site, distance to its c_min-th point) are pairwise
// disjoint is taken in order, and the first site of a touching pair starts the next round.
// A site's nearest points can only change through a removal inside its ball, and an earlier
// site of the prefix removes points inside its own ball only, so every taken result is the one
// the sequential loop gets: the same assignment for any thread count.
template <int D>
void take_nearest_points(Diagram<D>& g, KdTree<D>& points, const float* pos) {
  const std::size_t S = g.sites();
  // Below kParallelQueryPoints a query costs less than waking the other threads for it (and
  // their spinning afterwards slows the serial part on a loaded machine): rounds of one.
  constexpr std::uint32_t kParallelQueryPoints = 256;
  const std::size_t threads =
      g.cmin >= kParallelQueryPoints ? std::size_t(std::max(1, omp_get_max_threads())) : std::size_t(1);
  std::vector<std::vector<std::uint32_t>> near;
  std::vector<double> r;
  std::size_t next = 0, batch = threads;
  while (next < S) {
    const std::size_t B = std::min(batch, S - next);
    if (near.size() < B) near.resize(B);
    r.assign(B, 0);
#pragma omp parallel for schedule(dynamic, 1) if (threads > 1)
    for (std::ptrdiff_t b = 0; b < std::ptrdiff_t(B); ++b) {
      double kth_d2 = 0;
      points.nearest(g.site[next + b].data(), g.cmin, &near[b], &kth_d2);
      r[b] = std::sqrt(kth_d2);
    }
    std::size_t take = 1;  // the first query of a round is exact
    for (; take < B; ++take) {
      if (near[take].size() < g.cmin) break;  // it saw every point left: any removal changes it
      bool touches = false;
      for (std::size_t t = 0; t < take && !touches; ++t)
        touches = balls_may_touch<D>(g.site[next + take], r[take], g.site[next + t], r[t]);
      if (touches) break;
    }
    // The prefix's point sets are disjoint: each site takes its own in parallel.
#pragma omp parallel for schedule(dynamic, 1) if (threads > 1 && take > 1)
    for (std::ptrdiff_t t = 0; t < std::ptrdiff_t(take); ++t) {
      const std::size_t s = next + std::size_t(t);
      for (std::uint32_t k : near[t]) g.pts[s].push_back(slot_near<D>(g.geo, pos, k, g.site[s].data()));
      points.remove_all(near[t]);
    }
    next += take;
    // Rounds grow while whole rounds are taken and shrink to what was taken (plus a margin);
    // the size only affects the time, never the result.
    if (threads > 1)
      batch = take == B ? std::min<std::size_t>(2 * B, 64 * threads) : std::max(threads, take + take / 2 + 1);
  }
}

constexpr int kPointLeaf = 128;

template <int D>
void initialize(Diagram<D>& g, const float* pos, std::size_t n, std::uint64_t seed) {
  const std::size_t S = g.sites();
  const std::vector<float> start = place_random_sites(g, pos, n, seed);
  std::optional<PhaseTrace> phase(std::in_place, "init_point_tree");
  // Leaves of 128 points: the queries ask for c_min (tens to thousands) neighbours, and the
  // build's selections are a level per halving (2-core VM, 4M points: 128 against 16 per leaf
  // cut the tree 0.39 -> 0.34 s and the queries 0.54 -> 0.46 s at c_min 1024, 1.25 -> 1.14 s at
  // 64; the same points, the tree only changes which leaves a query reads).
  KdTree<D> points(pos, n, kPointLeaf);
  std::vector<std::uint32_t> near;
  phase.emplace("init_nearest");
  take_nearest_points(g, points, pos);
  phase.emplace("init_rest");
  if (points.alive_count() > 0) {
    KdTree<D> open_sites(start.data(), S);
    for (std::size_t s = 0; s < S; ++s)
      if (g.pts[s].size() >= g.cmax) open_sites.remove(std::uint32_t(s));
    double q[D];
    for (std::uint32_t k = 0; k < n; ++k) {
      if (!points.alive(k)) continue;
      for (int a = 0; a < D; ++a) q[a] = pos[std::size_t(k) * D + a];
      open_sites.nearest(q, 1, &near);
      const std::uint32_t s = near.at(0);  // S * c_max >= N: an open site remains
      g.pts[s].push_back(slot_near<D>(g.geo, pos, k, g.site[s].data()));
      if (g.pts[s].size() >= g.cmax) open_sites.remove(s);
    }
  }
  phase.emplace("init_refresh");
  refresh_sites(g);
}

template <int D>
void initialize_balzer(Diagram<D>& g, const float* pos, std::size_t n, std::uint64_t seed) {
  const std::size_t S = g.sites();
  const std::vector<float> start = place_random_sites(g, pos, n, seed);
  std::vector<std::uint32_t> share(S);
  std::size_t left = n;
  for (std::size_t s = 0; s < S; ++s) {
    share[s] = std::uint32_t(left / (S - s));  // floor(N/S) or ceil(N/S): within [c_min, c_max]
    left -= share[s];
  }
  // The visiting order: a seeded permutation of the points (a different stream than the sites').
  std::vector<std::uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ull);
  for (std::size_t k = n; k > 1; --k) {
    std::uniform_int_distribution<std::size_t> pick(0, k - 1);
    std::swap(order[k - 1], order[pick(rng)]);
  }
  KdTree<D> open_sites(start.data(), S);
  std::vector<std::uint32_t> near;
  double q[D];
  for (std::uint32_t k : order) {
    for (int a = 0; a < D; ++a) q[a] = pos[std::size_t(k) * D + a];
    open_sites.nearest(q, 1, &near);
    const std::uint32_t s = near.at(0);  // the shares sum to N: an open site remains
    g.pts[s].push_back(slot_near<D>(g.geo, pos, k, g.site[s].data()));
    if (g.pts[s].size() >= share[s]) open_sites.remove(s);
  }
  refresh_sites(g);
}

template <int D>
void carry_over(Diagram<D>& g, const float* pos, std::size_t n) {
  const std::ptrdiff_t S = std::ptrdiff_t(g.sites());
#pragma omp parallel for schedule(dynamic, 64)
  for (std::ptrdiff_t s = 0; s < S; ++s) {
    for (auto& x : g.pts[s]) {
      require(x.id < n, "lccvd", "frame size changed");
      x = slot_near<D>(g.geo, pos, x.id, g.site[s].data());
    }
    ++g.version[s];
    g.stable[s].clear();
  }
  refresh_sites(g);
}

template void initialize<2>(Diagram<2>&, const float*, std::size_t, std::uint64_t);
template void initialize<3>(Diagram<3>&, const float*, std::size_t, std::uint64_t);
template void initialize_balzer<2>(Diagram<2>&, const float*, std::size_t, std::uint64_t);
template void initialize_balzer<3>(Diagram<3>&, const float*, std::size_t, std::uint64_t);
template void carry_over<2>(Diagram<2>&, const float*, std::size_t);
template void carry_over<3>(Diagram<3>&, const float*, std::size_t);

}  // namespace hpv::lccvd
