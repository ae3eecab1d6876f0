// Partition of sites into groups for the parallel point exchange (thesis Fig. 3.13(a), 3.14) and
// the swap network inside a group (Fig. 3.13(c)).
#pragma once
#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

#include "lccvd/diagram.h"

namespace hpv::lccvd {

// Number of splitting-plane displacements in one cycle: none, the axes, the diagonals
// (2-D: 1 + 2 + 2; 3-D: 1 + 3 + 4). Every cycle lets each site meet the neighbours it is
// separated from by a plane in one of the partitions.
int displacement_cycle(int dim);

// Sites grouped by the leaves of a median-split k-d tree over the site positions (leaves of at
// most group_size sites). In iteration `it` every site is displaced, before it descends the
// tree, by half the extent of its own (undisplaced) leaf along direction it % cycle; the
// displaced position picks its group. Groups list their sites in increasing index order and
// come in leaf order, so the partition is a function of the positions and `it` only.
template <int D>
std::vector<std::vector<std::uint32_t>> site_groups(const Diagram<D>& g, int group_size, int it);

using SitePair = std::pair<std::uint32_t, std::uint32_t>;

// The pairs (a, b), a < b, of a group's sites (local indices into `sites`) that may(i, j)
// admits, in lexicographic order (the order the swap network colours them in); *pruned
// counts the others. may must be false whenever the sites are 2 * max(r_i, r_j) or farther
// apart (the bounding-sphere criterion is: exchange_rule.h): then a sweep along one axis visits
// only the pairs within that reach instead of all n(n-1)/2, with the same result (on a periodic
// axis round the circle, while the reach stays below half the box).
template <int D, class May>
std::vector<SitePair> candidate_pairs(const Diagram<D>& g, const std::vector<std::uint32_t>& sites, May may,
                                      std::uint64_t* pruned) {
  const std::uint32_t n = std::uint32_t(sites.size());
  std::vector<SitePair> pairs;
  double rmax = 0;
  for (std::uint32_t s : sites) rmax = std::max(rmax, g.radius[s]);
  // Reach of site a with any partner, with a margin far above rounding (the criterion's own
  // margin is 1e-12).
  const auto reach = [&](std::uint32_t a) { return 2 * std::max(g.radius[sites[a]], rmax) * (1 + 1e-9); };
  // The sweep axis: a non-periodic one if any; else a periodic one on which the group's reach
  // stays below half the box, so that of the two ways round the circle at most one is in reach
  // and a forward walk visits each pair at most once.
  int axis = -1;
  for (int a = 0; a < D && axis < 0; ++a)
    if (!g.geo.periodic[a]) axis = a;
  const double worst = 2 * rmax * (1 + 1e-9);
  for (int a = 0; a < D && axis < 0; ++a)
    if (worst < 0.5 * g.geo.len[a]) axis = a;
  if (axis < 0 || n < 16) {
    for (std::uint32_t a = 0; a < n; ++a)
      for (std::uint32_t b = a + 1; b < n; ++b)
        if (may(sites[a], sites[b])) pairs.push_back({a, b});
  } else {
    const bool circle = g.geo.periodic[axis];
    const double len = g.geo.len[axis];
    std::vector<double> xs(n);
    for (std::uint32_t a = 0; a < n; ++a) xs[a] = g.geo.wrap(axis, g.site[sites[a]][axis]);
    std::vector<std::uint32_t> by_x(n);
    for (std::uint32_t a = 0; a < n; ++a) by_x[a] = a;
    std::sort(by_x.begin(), by_x.end(),
              [&](std::uint32_t p, std::uint32_t q) { return xs[p] < xs[q] || (xs[p] == xs[q] && p < q); });
    // Forward gap along the axis from a to b: on a periodic axis the way round the circle.
    const auto gap = [&](std::uint32_t a, std::uint32_t b) {
      const double d = xs[b] - xs[a];
      return circle && d < 0 ? d + len : d;
    };
    for (std::uint32_t u = 0; u < n; ++u) {
      const std::uint32_t a = by_x[u];
      const double r = reach(a);
      const std::uint32_t last = circle ? u + n : n;  // positions past n wrap round
      for (std::uint32_t w = u + 1; w < last; ++w) {
        const std::uint32_t b = by_x[w % n];
        if (!(gap(a, b) < r)) break;
        const SitePair pr = a < b ? SitePair{a, b} : SitePair{b, a};
        if (may(sites[pr.first], sites[pr.second])) pairs.push_back(pr);
      }
    }
    std::sort(pairs.begin(), pairs.end());
  }
  *pruned += std::uint64_t(n) * (n - 1) / 2 - pairs.size();
  return pairs;
}

// Orders pairs into passes so that no site is in two pairs of one pass (greedy edge colouring
// in the given order): the pairs of a pass are independent and could run in lockstep (one per
// thread of a warp on the GPU); the CPU runs the passes of a group in order.
std::vector<std::vector<SitePair>> swap_network(const std::vector<SitePair>& pairs);

}  // namespace hpv::lccvd
