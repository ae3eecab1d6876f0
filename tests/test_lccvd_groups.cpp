// The partition of the exchange (site_groups, lib/lccvd/groups.h): every site in exactly one
// group, groups listing their sites in increasing order, and the same partition whatever the
// thread count and whether or not the previous call's site order (its scratch) is passed, over
// iterations of slowly moving sites (all displacement directions, below and above the size
// from which it runs on threads).
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <random>
#include <vector>

#include "lccvd/groups.h"

namespace hpv::lccvd {
namespace {

Diagram<2> random_sites(std::size_t S, bool periodic, std::uint64_t seed) {
  Diagram<2> g;
  g.geo.dim = 2;
  for (int a = 0; a < 2; ++a) {
    g.geo.len[a] = 1;
    g.geo.periodic[a] = periodic;
  }
  g.geo.any_periodic = periodic;
  g.resize(S);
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
      std::vector<std::uint32_t> order;  // the exchange's scratch between iterations
      for (int it = 0; it < 2 * displacement_cycle(2); ++it) {
        const auto kept = site_groups(g, 64, it, &order);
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

}  // namespace
}  // namespace hpv::lccvd
