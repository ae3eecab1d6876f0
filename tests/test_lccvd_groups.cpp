// The partition of the exchange (site_groups, lib/lccvd/groups.h): every site in exactly one
// group, groups listing their sites in increasing order, and the same partition whatever the
// thread count and whether or not the previous call's tree (SiteGroupsMemo) is passed, over
// iterations of slowly moving sites (all displacement directions, below and above the size
// from which it runs on threads).
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <vector>

#include "lccvd/groups.h"

namespace hpv::lccvd {
namespace {

// S sites (all at the origin) in the unit box [0, 1]^D, periodic on every axis or none.
template <int D>
Diagram<D> unit_box_sites(std::size_t S, bool periodic) {
  Diagram<D> g;
  g.geo.dim = D;
  for (int a = 0; a < D; ++a) {
    g.geo.len[a] = 1;
    g.geo.periodic[a] = periodic;
  }
  g.geo.any_periodic = periodic;
  g.resize(S);
  return g;
}

Diagram<2> random_sites(std::size_t S, bool periodic, std::uint64_t seed) {
  Diagram<2> g = unit_box_sites<2>(S, periodic);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  for (auto& p : g.site) p = {u(rng), u(rng)};
  // Every tenth site on top of another: ties in the median selections, which only the order of
  // the site indices breaks.
  for (std::size_t s = 10; s < S; s += 10) g.site[s] = g.site[s / 3];
  return g;
}

// Moves every site by up to 1e-3 (wrapped back into the box on a torus), the coincident ones
// together.
void jitter(Diagram<2>& g, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1e-3, 1e-3);
  for (std::size_t s = 0; s < g.sites(); ++s) {
    if (s >= 10 && s % 10 == 0) continue;
    for (int a = 0; a < 2; ++a) {
      const double x = g.site[s][a] + u(rng);
      g.site[s][a] = g.geo.periodic[a] ? g.geo.wrap(a, x) : x;
    }
  }
  for (std::size_t s = 10; s < g.sites(); s += 10) g.site[s] = g.site[s / 3];
}

void expect_partition(const std::vector<std::vector<std::uint32_t>>& groups, std::size_t S) {
  std::vector<int> seen(S, 0);
  for (const auto& grp : groups) {
    ASSERT_FALSE(grp.empty());
    for (std::size_t k = 0; k < grp.size(); ++k) {
      ASSERT_LT(grp[k], S);
      ++seen[grp[k]];
      if (k > 0) {
        EXPECT_LT(grp[k - 1], grp[k]);
      }
    }
  }
  for (std::size_t s = 0; s < S; ++s) EXPECT_EQ(seen[s], 1) << "site " << s;
}

TEST(LccvdGroups, PartitionIndependentOfScratchAndThreads) {
  const int threads = omp_get_max_threads();
  for (const std::size_t S : {std::size_t(300), std::size_t(5000)}) {
    for (const bool periodic : {false, true}) {
      Diagram<2> g = random_sites(S, periodic, 7 + S);
      std::mt19937_64 rng(11);
      SiteGroupsMemo<2> memo;  // what the exchange keeps between iterations
      for (int it = 0; it < 2 * displacement_cycle(2); ++it) {
        const auto kept = site_groups(g, 64, it, &memo);
        expect_partition(kept, S);
        omp_set_num_threads(1);
        const auto fresh = site_groups(g, 64, it);
        omp_set_num_threads(threads);
        EXPECT_EQ(kept, fresh) << S << " sites, periodic " << periodic << ", iteration " << it;
        jitter(g, rng);
      }
    }
  }
}

// site_groups' definition (groups.h) written out plainly, one site at a time: the median-split
// tree by sorting (the longest side of a node's box, ties by site index, the lower half of
// floor(n / 2) sites), each site displaced by half its own leaf's extent along the iteration's
// direction and dropped down the tree, one group per non-empty leaf in preorder.
struct ReferenceTree {
  struct Node {
    int axis = -1;
    double split = 0;
    int child[2] = {-1, -1};
    std::array<double, 2> lo{}, hi{};
  };
  std::vector<Node> nodes;
  std::vector<int> leaf_of;

  int build(std::vector<std::pair<std::array<double, 2>, std::uint32_t>> items, int group_size) {
    const int id = int(nodes.size());
    nodes.emplace_back();
    Node nd;
    nd.lo = {1e300, 1e300};
    nd.hi = {-1e300, -1e300};
    for (const auto& [x, s] : items)
      for (int a = 0; a < 2; ++a) {
        nd.lo[a] = std::min(nd.lo[a], x[a]);
        nd.hi[a] = std::max(nd.hi[a], x[a]);
      }
    if (items.size() <= std::size_t(group_size)) {
      for (const auto& it : items) leaf_of[it.second] = id;
      nodes[std::size_t(id)] = nd;
      return id;
    }
    nd.axis = nd.hi[1] - nd.lo[1] > nd.hi[0] - nd.lo[0] ? 1 : 0;
    const int a = nd.axis;
    std::sort(items.begin(), items.end(), [a](const auto& x, const auto& y) {
      return x.first[a] < y.first[a] || (x.first[a] == y.first[a] && x.second < y.second);
    });
    const std::size_t mid = items.size() / 2;
    nd.split = items[mid].first[a];
    nd.child[0] = build({items.begin(), items.begin() + std::ptrdiff_t(mid)}, group_size);
    nd.child[1] = build({items.begin() + std::ptrdiff_t(mid), items.end()}, group_size);
    nodes[std::size_t(id)] = nd;
    return id;
  }
};

std::vector<std::vector<std::uint32_t>> reference_groups(const Diagram<2>& g, int group_size, int it) {
  const std::size_t S = g.sites();
  ReferenceTree t;
  t.leaf_of.assign(S, -1);
  std::vector<std::pair<std::array<double, 2>, std::uint32_t>> items;
  for (std::uint32_t s = 0; s < S; ++s) items.push_back({{g.geo.wrap(0, g.site[s][0]), g.geo.wrap(1, g.site[s][1])}, s});
  t.build(items, group_size);
  const double r = 1 / std::sqrt(2.0);
  const std::array<double, 2> dirs[5] = {{0, 0}, {1, 0}, {0, 1}, {r, r}, {r, -r}};
  const auto dir = dirs[it % displacement_cycle(2)];
  std::vector<std::vector<std::uint32_t>> by_node(t.nodes.size());
  for (std::uint32_t s = 0; s < S; ++s) {
    const auto& own = t.nodes[std::size_t(t.leaf_of[s])];
    std::array<double, 2> p;
    for (int a = 0; a < 2; ++a)
      p[a] = dir[a] == 0 ? g.geo.wrap(a, g.site[s][a]) : g.geo.wrap(a, g.site[s][a] + 0.5 * (own.hi[a] - own.lo[a]) * dir[a]);
    int n = 0;
    while (t.nodes[std::size_t(n)].axis >= 0) {
      const auto& nd = t.nodes[std::size_t(n)];
      n = p[std::size_t(nd.axis)] < nd.split ? nd.child[0] : nd.child[1];
    }
    by_node[std::size_t(n)].push_back(s);
  }
  std::vector<std::vector<std::uint32_t>> groups;
  for (auto& v : by_node)
    if (!v.empty()) groups.push_back(v);
  return groups;
}

// The partition against the plain reference, over every displacement direction, with the memo
// and without, below and above the size from which it runs on threads (and descends sites in
// blocks: sizes that are not multiples of the block).
TEST(LccvdGroups, PartitionEqualsThePlainDefinition) {
  for (const std::size_t S : {std::size_t(5), std::size_t(301), std::size_t(5003)})
    for (const bool periodic : {false, true})
      for (const int group_size : {2, 64}) {
        Diagram<2> g = random_sites(S, periodic, 19 + S);
        std::mt19937_64 rng(23);
        SiteGroupsMemo<2> memo;
        for (int it = 0; it < 2 * displacement_cycle(2); ++it) {
          const auto want = reference_groups(g, group_size, it);
          ASSERT_EQ(site_groups(g, group_size, it, &memo), want)
              << S << " sites, periodic " << periodic << ", group size " << group_size << ", iteration " << it;
          ASSERT_EQ(site_groups(g, group_size, it), want);
          jitter(g, rng);
        }
      }
}

// The swap network's definition, pass by pass: pass p takes, in order, each pair the earlier
// passes left whose sites no pair it took already names.
std::vector<std::vector<SitePair>> reference_swap_network(std::vector<SitePair> todo) {
  std::vector<std::vector<SitePair>> passes;
  while (!todo.empty()) {
    std::vector<SitePair> pass, later;
    std::vector<std::uint32_t> in_pass;
    for (const auto& p : todo) {
      const bool taken = std::find(in_pass.begin(), in_pass.end(), p.first) != in_pass.end() ||
                         std::find(in_pass.begin(), in_pass.end(), p.second) != in_pass.end();
      if (taken) {
        later.push_back(p);
        continue;
      }
      pass.push_back(p);
      in_pass.push_back(p.first);
      in_pass.push_back(p.second);
    }
    passes.push_back(pass);
    todo.swap(later);
  }
  return passes;
}

// Random sets of distinct pairs in random order, sparse and complete (a complete graph of 90
// sites needs more than 64 passes: several words of pass bits), against the definition; and
// sort_pairs against std::sort.
TEST(LccvdGroups, SwapNetworkAndPairSortMatchTheirDefinitions) {
  std::mt19937_64 rng(29);
  for (const std::uint32_t n : {2u, 5u, 40u, 90u, 128u})
    for (const double density : {0.05, 0.3, 1.0}) {
      std::vector<SitePair> pairs;
      for (std::uint32_t a = 0; a < n; ++a)
        for (std::uint32_t b = a + 1; b < n; ++b)
          if (std::uniform_real_distribution<double>(0, 1)(rng) < density) pairs.push_back({a, b});
      std::shuffle(pairs.begin(), pairs.end(), rng);
      const auto passes = swap_network(pairs);
      EXPECT_EQ(passes, reference_swap_network(pairs)) << n << " sites, density " << density;
      std::size_t total = 0;
      for (const auto& pass : passes) total += pass.size();
      EXPECT_EQ(total, pairs.size());
      auto want = pairs;
      std::sort(want.begin(), want.end());
      sort_pairs(&pairs, n);
      EXPECT_EQ(pairs, want);
    }
  EXPECT_TRUE(swap_network({}).empty());
  // Repeated pairs (not what candidate_pairs makes, but the network must still be its
  // definition): each copy raises the sites' degrees, the bits per site grow with them.
  std::vector<SitePair> twice;
  for (std::uint32_t a = 0; a < 40; ++a)
    for (std::uint32_t b = a + 1; b < 40; ++b) twice.insert(twice.end(), 3, SitePair{a, b});
  std::shuffle(twice.begin(), twice.end(), rng);
  EXPECT_EQ(swap_network(twice), reference_swap_network(twice));
}

// The memo revises only the nodes that hold a moved site: every way a node can change must give
// what a build from scratch gives. Each step moves a random share of the sites (one, a few, a
// tenth, all) by a random scale (1e-9 to jumps across the box), some onto other sites (ties)
// and some to the box's faces (the boxes' extremes), in 2-D and 3-D, with and without periodic
// axes, at several group sizes.
template <int D>
void expect_memo_matches_fresh(std::size_t S, bool periodic, int group_size, std::uint64_t seed) {
  Diagram<D> g = unit_box_sites<D>(S, periodic);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  for (auto& p : g.site)
    for (int a = 0; a < D; ++a) p[a] = u(rng);
  SiteGroupsMemo<D> memo;
  const double shares[] = {0, 1.0 / double(S), 0.01, 0.1, 1};
  const double scales[] = {1e-9, 1e-6, 1e-3, 0.05, 1};
  for (int it = 0; it < 60; ++it) {
    const auto kept = site_groups(g, group_size, it, &memo);
    expect_partition(kept, S);
    const auto fresh = site_groups(g, group_size, it);
    ASSERT_EQ(kept, fresh) << D << "-D, " << S << " sites, periodic " << periodic << ", group size " << group_size
                           << ", step " << it;
    const double share = shares[rng() % 5], scale = scales[rng() % 5];
    for (std::size_t s = 0; s < S; ++s) {
      if (u(rng) >= share && !(share > 0 && s == rng() % S)) continue;
      const int kind = int(rng() % 8);
      for (int a = 0; a < D; ++a) {
        double x = g.site[s][a];
        if (kind == 0) x = g.site[rng() % S][a];  // onto another site (its coordinates)
        else if (kind == 1) x = (rng() % 2) ? 0.0 : 1.0 - 1e-12;  // a face of the box
        else x += scale * (2 * u(rng) - 1);
        g.site[s][a] = periodic ? g.geo.wrap(a, x) : x;
      }
    }
  }
}

// A box that shrinks, known by hand: two leaves of two sites on the x axis (split at x = 1),
// displaced by half their leaf's extent along +x (iteration 1). With site 0 at x = -2 the left
// leaf spans 2.1, which pushes site 1 past the split; once site 0 moves to x = 0 (staying left
// of the split, not the split site) the leaf spans 0.1 and site 1 stays. A memo that only ever
// widened boxes would keep the first partition.
TEST(LccvdGroups, MemoFollowsABoxThatShrinks) {
  Diagram<2> g;
  g.geo.dim = 2;
  g.geo.len[0] = g.geo.len[1] = 10;
  g.resize(4);
  g.site = {{-2, 0}, {0.1, 0}, {1, 0}, {1.1, 0}};
  SiteGroupsMemo<2> memo;
  using Groups = std::vector<std::vector<std::uint32_t>>;
  EXPECT_EQ(site_groups(g, 2, 1, &memo), (Groups{{0}, {1, 2, 3}}));  // site 1 displaced into the right leaf
  g.site[0] = {0, 0};
  EXPECT_EQ(site_groups(g, 2, 1, &memo), (Groups{{0, 1}, {2, 3}}));
  EXPECT_EQ(site_groups(g, 2, 1), (Groups{{0, 1}, {2, 3}}));
}

TEST(LccvdGroups, MemoRevisionEqualsBuildingFromScratch) {
  for (const bool periodic : {false, true})
    for (const int group_size : {2, 7, 64}) {
      expect_memo_matches_fresh<2>(1500, periodic, group_size, 3 + group_size);
      expect_memo_matches_fresh<3>(1200, periodic, group_size, 5 + group_size);
    }
  expect_memo_matches_fresh<2>(5000, true, 128, 17);  // above the size the partition uses threads from
}

}  // namespace
}  // namespace hpv::lccvd
