// Partition of sites into groups for the parallel point exchange (thesis Fig. 3.13(a), 3.14) and
// the swap network inside a group (Fig. 3.13(c)).
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include "lccvd/diagram.h"

namespace hpv::lccvd {

// Number of splitting-plane displacements in one cycle: none, the axes, the diagonals
// (2-D: 1 + 2 + 2; 3-D: 1 + 3 + 4). Every cycle lets each site meet the neighbours it is
// separated from by a plane in one of the partitions.
int displacement_cycle(int dim);

template <int D>
struct SiteTree;  // groups.cpp

// What site_groups keeps from one call to the next (the exchange keeps one across its
// iterations): the tree of the last call, the positions it was of, and the site order it left.
// With it, a call revises only the nodes holding a site that moved and starts the median
// selections of the nodes it builds again from the order left; the partition does not depend
// on it.
template <int D>
class SiteGroupsMemo {
 public:
  SiteGroupsMemo();
  ~SiteGroupsMemo();
  SiteGroupsMemo(const SiteGroupsMemo&) = delete;
  SiteGroupsMemo& operator=(const SiteGroupsMemo&) = delete;
  SiteTree<D>& tree() { return *tree_; }

 private:
  std::unique_ptr<SiteTree<D>> tree_;
};

// Sites grouped by the leaves of a median-split k-d tree over the site positions (leaves of at
// most group_size sites). In iteration `it` every site is displaced, before it descends the
// tree, by half the extent of its own (undisplaced) leaf along direction it % cycle; the
// displaced position picks its group. Groups list their sites in increasing index order and
// come in leaf order, so the partition is a function of the positions and `it` only.
// memo (optional): see SiteGroupsMemo.
template <int D>
std::vector<std::vector<std::uint32_t>> site_groups(const Diagram<D>& g, int group_size, int it,
                                                    SiteGroupsMemo<D>* memo = nullptr);

using SitePair = std::pair<std::uint32_t, std::uint32_t>;

// Sorts distinct pairs of indices below n lexicographically: counted into runs by the first
// index, each (short) run then sorted by the second; a comparison sort of all of them was a
// visible part of planning a group.
inline void sort_pairs(std::vector<std::pair<std::uint32_t, std::uint32_t>>* pairs, std::uint32_t n) {
  std::vector<std::uint32_t> start(std::size_t(n) + 1, 0);
  for (const auto& p : *pairs) ++start[std::size_t(p.first) + 1];
  for (std::uint32_t a = 0; a < n; ++a) start[a + 1] += start[a];
  std::vector<std::pair<std::uint32_t, std::uint32_t>> out(pairs->size());
  std::vector<std::uint32_t> at(start.begin(), start.end() - 1);
  for (const auto& p : *pairs) out[at[p.first]++] = p;
  for (std::uint32_t a = 0; a < n; ++a) std::sort(out.begin() + start[a], out.begin() + start[a + 1]);
  pairs->swap(out);
}

// The pairs (a, b), a < b, of a group's sites (local indices into `sites`) that may(i, j)
// admits, in lexicographic order (the order the swap network colours them in); *pruned
// counts the others. may must be false whenever the sites are 2 * max(r_i, r_j) or farther
// apart (the bounding-sphere criterion is: exchange_rule.h): then a sweep along one axis visits
// each site's partners within its own reach 2 r instead of all n(n-1)/2 pairs, with the same
// result (on a periodic axis round the circle; a site reaching half the box checks all).
template <int D, class May>
std::vector<SitePair> candidate_pairs(const Diagram<D>& g, const std::vector<std::uint32_t>& sites, May may,
                                      std::uint64_t* pruned) {
  const std::uint32_t n = std::uint32_t(sites.size());
  std::vector<SitePair> pairs;
  if (n < 16) {
    for (std::uint32_t a = 0; a < n; ++a)
      for (std::uint32_t b = a + 1; b < n; ++b)
        if (may(sites[a], sites[b])) pairs.push_back({a, b});
    *pruned += std::uint64_t(n) * (n - 1) / 2 - pairs.size();
    return pairs;
  }
  // Sweep axis: a non-periodic one if any, else the first (periodic: round the circle).
  int axis = 0;
  for (int a = D - 1; a >= 0; --a)
    if (!g.geo.periodic[a]) axis = a;
  const bool circle = g.geo.periodic[axis];
  const double len = g.geo.len[axis];
  // The group's positions and radii side by side, in sweep order (the sweep reads them many
  // times; through `sites` every read was an indirection into the whole diagram).
  std::vector<std::uint32_t> by_x(n);
  {
    std::vector<double> xs(n);
    for (std::uint32_t a = 0; a < n; ++a) xs[a] = g.geo.wrap(axis, g.site[sites[a]][axis]);
    for (std::uint32_t a = 0; a < n; ++a) by_x[a] = a;
    std::sort(by_x.begin(), by_x.end(),
              [&](std::uint32_t p, std::uint32_t q) { return xs[p] < xs[q] || (xs[p] == xs[q] && p < q); });
  }
  struct Entry {
    std::array<double, D> pos;
    double x, radius;  // wrapped sweep coordinate, site radius
    std::uint32_t local;  // index into `sites`
  };
  std::vector<Entry> e(n);
  for (std::uint32_t u = 0; u < n; ++u) {
    const std::uint32_t a = by_x[u], s = sites[a];
    for (int k = 0; k < D; ++k) e[u].pos[k] = g.site[s][k];
    e[u].x = g.geo.wrap(axis, g.site[s][axis]);
    e[u].radius = g.radius[s];
    e[u].local = a;
  }
  // Each pair is looked at from its end with the larger radius (the lower index on ties): that
  // end's reach 2 r covers every partner the criterion can admit.
  const auto owns = [&](const Entry& a, const Entry& b) {
    return a.radius > b.radius || (a.radius == b.radius && a.local < b.local);
  };
  // Squared distance, nearest image: the cheap test before `may` (a division and rounding per
  // axis are the sweep's main cost otherwise).
  const auto dist2 = [&](const Entry& a, const Entry& b) {
    double d2 = 0;
    for (int k = 0; k < D; ++k) {
      double d = b.pos[k] - a.pos[k];
      if (g.geo.periodic[k] && std::abs(d) > 0.5 * g.geo.len[k]) d = g.geo.delta(k, a.pos[k], b.pos[k]);
      d2 += d * d;
    }
    return d2;
  };
  const auto consider = [&](const Entry& a, const Entry& b, double r) {
    if (!owns(a, b)) return;
    if (!(dist2(a, b) < r * r)) return;
    const SitePair pr = a.local < b.local ? SitePair{a.local, b.local} : SitePair{b.local, a.local};
    if (may(sites[pr.first], sites[pr.second])) pairs.push_back(pr);
  };
  // Axis distance from a to b walking up the axis: on a periodic axis round the circle.
  const auto up = [&](const Entry& a, const Entry& b) {
    const double d = b.x - a.x;
    return circle && d < 0 ? d + len : d;
  };
  for (std::uint32_t u = 0; u < n; ++u) {
    const Entry& a = e[u];
    // Reach with a margin far above rounding (the criterion's own margin is 1e-12); the owner's
    // radius is the larger.
    const double r = 2 * a.radius * (1 + 1e-9);
    if (circle && !(r < 0.5 * len)) {  // both ways round could be in reach: every partner
      for (std::uint32_t v = 0; v < n; ++v)
        if (v != u) consider(a, e[v], r);
      continue;
    }
    const std::uint32_t steps = circle ? n - 1 : n - 1 - u;
    std::uint32_t ahead = 0;  // positions the walk up the axis took
    for (std::uint32_t w = 1, v = u + 1; w <= steps; ++w, ++v) {
      if (v == n) v = 0;
      if (!(up(a, e[v]) < r)) break;
      consider(a, e[v], r);
      ahead = w;
    }
    // Down the axis, never into the positions the walk up took: on the circle, ties in the
    // coordinate let both walks reach a site when the group's band is narrower than the reach.
    const std::uint32_t back = circle ? n - 1 - ahead : u;
    for (std::uint32_t w = 1, v = u; w <= back; ++w) {
      v = v == 0 ? n - 1 : v - 1;
      if (!(up(e[v], a) < r)) break;
      consider(a, e[v], r);
    }
  }
  sort_pairs(&pairs, n);
  *pruned += std::uint64_t(n) * (n - 1) / 2 - pairs.size();
  return pairs;
}

// Orders pairs into passes so that no site is in two pairs of one pass (greedy edge colouring
// in the given order): the pairs of a pass are independent and could run in lockstep (one per
// thread of a warp on the GPU); the CPU runs the passes of a group in order.
std::vector<std::vector<SitePair>> swap_network(const std::vector<SitePair>& pairs);

}  // namespace hpv::lccvd
