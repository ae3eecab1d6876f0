// (A) Site initialization (thesis Sec. 3.2.2 A): sites at S distinct random points; in site
// order each takes its c_min nearest unassigned points (k-d tree with removal); the points left
// go, in index order, to the nearest site (at its initial position) that is below c_max, full
// sites leaving the tree. Frames after the first carry the assignment over instead. The first
// phase runs its queries in parallel with the sequential loop's result (take_nearest_points).
#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numeric>
#include <optional>
#include <random>
#include <unordered_map>

#include "core/error.h"
#include "lccvd/diagram.h"
#include "lccvd/kdtree.h"
#include "lccvd/trace.h"

namespace hpv::lccvd {

namespace {

// Point k at coordinates x, imaged nearest to `near` on periodic axes.
template <int D>
Slot<D> slot_at(const Geometry& geo, const float* x, std::uint32_t k, const double* near) {
  Slot<D> s;
  s.id = k;
  for (int a = 0; a < D; ++a) s.x[a] = float(near[a] + geo.delta(a, near[a], double(x[a])));
  return s;
}

// Point k of `pos`, imaged nearest to `near` on periodic axes.
template <int D>
Slot<D> slot_near(const Geometry& geo, const float* pos, std::uint32_t k, const double* near) {
  return slot_at<D>(geo, pos + std::size_t(k) * D, k, near);
}

}  // namespace

// The first S steps of a Fisher-Yates shuffle of 0..n-1 (step k swaps position k with a
// uniform one of [k, n)). Only the positions the steps touch are stored, a position never
// touched holding its own index, and position k is never read after step k: the same draws
// give the same points in O(S) instead of an array of n (0.3 s for 36.9M points on the 2-core
// VM, on one thread).
std::vector<std::uint32_t> random_points(std::size_t n, std::size_t S, std::uint64_t seed) {
  // More sites than points would draw from an empty range; indices are 32-bit.
  require(S <= n && n <= std::size_t(UINT32_MAX), "lccvd", "random_points: need S <= n < 2^32 points");
  std::unordered_map<std::size_t, std::uint32_t> moved;
  moved.reserve(2 * S);
  const auto at = [&](std::size_t i) {
    const auto it = moved.find(i);
    return it == moved.end() ? std::uint32_t(i) : it->second;
  };
  std::vector<std::uint32_t> idx(S);
  std::mt19937_64 rng(seed);
  for (std::size_t k = 0; k < S; ++k) {
    std::uniform_int_distribution<std::size_t> pick(k, n - 1);
    const std::size_t j = pick(rng);
    const std::uint32_t here = at(k);
    idx[k] = at(j);
    moved[j] = here;
  }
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

// Whether some point of `mine` (tree positions) may lie in the ball (centre c, squared radius
// r2) of another site, computed as the tree's queries compute distances (with a margin far
// above their rounding). False means that none of `mine` is among that site's points.
template <int D>
bool shares_ball(const KdTree<D>& points, const std::vector<std::uint32_t>& mine, const double* c, double r2) {
  const double reach = r2 * (1 + 1e-9) + 1e-300;
  for (std::uint32_t p : mine)
    if (points.distance2(p, c) <= reach) return true;
  return false;
}

// (A)'s first phase: in site order, each site takes its c_min nearest unassigned points.
// A query's result stays the sequential loop's answer as long as none of its points is taken
// (removals only shrink the set it was the nearest of), so results are kept across rounds:
// - a round's window of sites first brings each result up to date in parallel: a site whose
//   result is missing, or shares a point with the ball of a site taken since its query
//   (`checked`), queries the tree as it stands;
// - then the longest prefix of the window whose results share no point with the balls of the
//   earlier sites of the prefix is taken, in order, and its point sets (disjoint) leave the
//   tree in parallel; the first site of a sharing pair starts the next round.
// Every taken result is the one the sequential loop gets: the same assignment for any thread
// count (test LccvdKdTree.ParallelInitializationRoundsMatchOneThread).
template <int D>
void take_nearest_points(Diagram<D>& g, KdTree<D>& points) {
  const std::size_t S = g.sites();
  // Below kParallelQueryPoints a query costs less than waking the other threads for it (and
  // their spinning afterwards slows the serial part on a loaded machine): rounds of one.
  constexpr std::uint32_t kParallelQueryPoints = 256;
  const std::size_t threads =
      g.cmin >= kParallelQueryPoints ? std::size_t(std::max(1, omp_get_max_threads())) : std::size_t(1);
  std::vector<std::vector<std::uint32_t>> near(S);  // tree positions; filled in a window only
  std::vector<double> r2(S, 0);                      // squared radius of a site's ball
  std::vector<std::size_t> checked(S, 0);            // result valid against sites [0, checked)
  std::vector<std::uint8_t> queried(S, 0);
  auto may_share = [&](std::size_t u, std::size_t t) {
    return balls_may_touch<D>(g.site[u], std::sqrt(r2[u]), g.site[t], std::sqrt(r2[t])) &&
           shares_ball(points, near[u], g.site[t].data(), r2[t]);
  };
  std::size_t next = 0, batch = threads;
  // HPV_LCCVD_TRACE only: rounds, queries run, and the seconds of the query, prefix and removal
  // steps (whether the rounds or the queries themselves bound this phase on many cores).
  std::FILE* const trace = trace_file();
  std::size_t rounds = 0, queries = 0;
  double query_s = 0, prefix_s = 0, remove_s = 0;
  auto lap_start = std::chrono::steady_clock::now();
  auto lap = [&](double* acc) {
    if (!trace) return;
    const auto now = std::chrono::steady_clock::now();
    *acc += std::chrono::duration<double>(now - lap_start).count();
    lap_start = now;
  };
  while (next < S) {
    const std::size_t B = std::min(batch, S - next);
    ++rounds;
#pragma omp parallel for schedule(dynamic, 1) if (threads > 1) reduction(+ : queries)
    for (std::ptrdiff_t b = 0; b < std::ptrdiff_t(B); ++b) {
      const std::size_t u = next + std::size_t(b);
      bool valid = queried[u] != 0;
      for (std::size_t t = checked[u]; t < next && valid; ++t) valid = !may_share(u, t);
      if (!valid) {
        points.nearest_positions(g.site[u].data(), g.cmin, &near[u], &r2[u]);
        queried[u] = 1;
        ++queries;
      }
      checked[u] = next;
    }
    lap(&query_s);
    std::size_t take = 1;  // the first site of a round is up to date
    for (; take < B; ++take) {
      bool shares = false;
      for (std::size_t t = next; t < next + take && !shares; ++t) shares = may_share(next + take, t);
      if (shares) break;
    }
    lap(&prefix_s);
    // The prefix's point sets are disjoint: each site takes its own in parallel.
#pragma omp parallel for schedule(dynamic, 1) if (threads > 1 && take > 1)
    for (std::ptrdiff_t t = 0; t < std::ptrdiff_t(take); ++t) {
      const std::size_t s = next + std::size_t(t);
      for (std::uint32_t p : near[s])
        g.pts[s].push_back(slot_at<D>(g.geo, points.x_at(p), points.id_at(p), g.site[s].data()));
      points.remove_positions(near[s]);
      std::vector<std::uint32_t>().swap(near[s]);
    }
    lap(&remove_s);
    next += take;
    // Windows grow while whole windows are taken and shrink to twice what was taken; the size
    // only affects the time, never the result (results beyond a cut are kept).
    if (threads > 1)
      batch = take == B ? std::min<std::size_t>(2 * B, 64 * threads) : std::max(threads, 2 * take + 1);
  }
  if (trace) {
    std::fprintf(trace,
                 "{\"phase\": \"init_nearest_rounds\", \"rounds\": %zu, \"queries\": %zu, \"sites\": %zu, "
                 "\"threads\": %zu, \"query_s\": %.6f, \"prefix_s\": %.6f, \"remove_s\": %.6f}\n",
                 rounds, queries, S, threads, query_s, prefix_s, remove_s);
    std::fflush(trace);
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
  take_nearest_points(g, points);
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
