// Brick distribution (brick_distribution.h) of the distributed renderer: an MPI-free,
// deterministic algorithm every rank runs on the same input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "core/error.h"
#include "distributed/brick_distribution.h"
#include "distributed/deterministic_random.h"

namespace hpv {
namespace {

std::vector<Vec3d> grid_centers(int nx, int ny, int nz) {
  std::vector<Vec3d> c;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) c.push_back({i + 0.5, j + 0.5, k + 0.5});
  return c;
}

// Brick centres of a grid of about n bricks (n rounded to a box with sides differing by <= 1).
std::vector<Vec3d> centers_for(int n) {
  int nx = 1, ny = 1, nz = 1;
  while (nx * ny * nz < n) {
    if (nx <= ny && nx <= nz)
      ++nx;
    else if (ny <= nz)
      ++ny;
    else
      ++nz;
  }
  std::vector<Vec3d> c = grid_centers(nx, ny, nz);
  c.resize(n);
  return c;
}

double summed_quality(const std::vector<Vec3d>& centers, const BrickDistribution& d) {
  double q = 0;
  for (const auto& bricks : d.bricks_of_rank) q += distribution_quality(centers, bricks);
  return q;
}

int uniform_int(std::mt19937_64& rng, int lo, int hi) {  // in [lo, hi]
  return lo + int(uniform_below(rng, std::uint64_t(hi - lo + 1)));
}

// The invariants of any distribution: the two views agree, are sorted without duplicates, every
// brick is held, no rank is over capacity.
void expect_consistent(const BrickDistribution& d, int bricks, const std::vector<int>& capacity) {
  ASSERT_EQ(d.bricks_of_rank.size(), capacity.size());
  ASSERT_EQ(d.ranks_of_brick.size(), std::size_t(bricks));
  std::vector<std::vector<int>> transposed(bricks);
  for (std::size_t r = 0; r < capacity.size(); ++r) {
    const auto& held = d.bricks_of_rank[r];
    EXPECT_LE(int(held.size()), capacity[r]) << "rank " << r;
    EXPECT_TRUE(std::adjacent_find(held.begin(), held.end(), std::greater_equal<int>()) ==
                held.end())
        << "rank " << r << " not strictly ascending";
    for (int b : held) transposed[b].push_back(int(r));
  }
  EXPECT_EQ(transposed, d.ranks_of_brick);
  for (int b = 0; b < bricks; ++b) EXPECT_FALSE(d.ranks_of_brick[b].empty()) << "brick " << b;
}

std::vector<int> copy_counts(const BrickDistribution& d) {
  std::vector<int> n;
  for (const auto& ranks : d.ranks_of_brick) n.push_back(int(ranks.size()));
  return n;
}

// Random capacities for `ranks` ranks that hold `bricks` bricks `redundancy` times (auto: once),
// some above the brick count, some zero.
std::vector<int> random_capacities(std::mt19937_64& rng, int ranks, int bricks, int redundancy) {
  const long need = long(std::max(1, redundancy)) * bricks;
  std::vector<int> cap(ranks);
  long total = 0;
  for (int& c : cap) {
    c = uniform_int(rng, 0, bricks + 2);
    total += std::min(c, bricks);
  }
  while (total < need) {
    const int r = uniform_int(rng, 0, ranks - 1);
    if (cap[r] < bricks) {
      ++cap[r];
      ++total;
    }
  }
  return cap;
}

// ------------------------------------------------------------------------- brick distribution

TEST(Distribution, InvariantsOnRandomCases) {
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    const int ranks = uniform_int(rng, 1, 16), bricks = uniform_int(rng, 8, 200);
    const int redundancy = std::min(ranks, uniform_int(rng, 0, 2));
    DistributionParams p;
    p.capacity = random_capacities(rng, ranks, bricks, redundancy);
    p.redundancy = redundancy;
    p.optimize = trial % 4 == 0;  // the optimization keeps the counts; it is tested below
    p.seed = rng();
    const std::string what = "trial " + std::to_string(trial);
    const BrickDistribution d = distribute_bricks(centers_for(bricks), p);
    expect_consistent(d, bricks, p.capacity);
    if (redundancy == 0) {  // auto fills every capacity (up to holding every brick), evenly
      for (int r = 0; r < ranks; ++r)
        EXPECT_EQ(int(d.bricks_of_rank[r].size()), std::min(p.capacity[r], bricks)) << what;
      const std::vector<int> n = copy_counts(d);
      EXPECT_LE(*std::max_element(n.begin(), n.end()) - *std::min_element(n.begin(), n.end()), 1)
          << what;
    } else {
      for (int n : copy_counts(d)) ASSERT_EQ(n, redundancy) << what;
    }
  }
}

// One rank with room for every brick and five with room for one: the thesis's walk can give a
// brick its K copies on small ranks and leave the big one short of distinct bricks; the
// replication must still come out exact.
TEST(Distribution, ExactReplicationWithUnevenCapacities) {
  const std::vector<Vec3d> centers = grid_centers(5, 1, 1);
  DistributionParams p;
  p.capacity = {5, 1, 1, 1, 1, 1};
  p.redundancy = 2;
  for (std::uint64_t seed = 1; seed <= 50; ++seed) {
    p.seed = seed;
    const BrickDistribution d = distribute_bricks(centers, p);
    expect_consistent(d, 5, p.capacity);
    for (int n : copy_counts(d)) ASSERT_EQ(n, 2) << "seed " << seed;
    EXPECT_EQ(d.bricks_of_rank[0].size(), 5u);
  }
}

TEST(Distribution, AutoReplicationWithinOneForEqualCapacities) {
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 100; ++trial) {
    const int ranks = uniform_int(rng, 2, 16), bricks = uniform_int(rng, 8, 200);
    DistributionParams p;
    p.capacity.assign(ranks, uniform_int(rng, (bricks + ranks - 1) / ranks, bricks));
    p.optimize = false;
    p.seed = rng();
    const std::vector<int> n = copy_counts(distribute_bricks(centers_for(bricks), p));
    EXPECT_LE(*std::max_element(n.begin(), n.end()) - *std::min_element(n.begin(), n.end()), 1)
        << ranks << " ranks, " << bricks << " bricks, capacity " << p.capacity[0];
  }
}

TEST(Distribution, DeterministicPerSeed) {
  const std::vector<Vec3d> centers = grid_centers(4, 4, 4);
  DistributionParams p;
  p.capacity = {20, 20, 20, 20, 20, 20, 20, 20};
  const BrickDistribution a = distribute_bricks(centers, p), b = distribute_bricks(centers, p);
  EXPECT_EQ(a.bricks_of_rank, b.bricks_of_rank);
  EXPECT_EQ(a.swaps, b.swaps);
  p.seed = 2;
  EXPECT_NE(distribute_bricks(centers, p).bricks_of_rank, a.bricks_of_rank);
}

TEST(Distribution, OptimizationSpreadsOrClustersBricks) {
  const std::vector<Vec3d> centers = grid_centers(4, 4, 4);
  DistributionParams p;
  p.capacity = {20, 20, 20, 20, 20, 20, 20, 20};
  p.optimize = false;
  const BrickDistribution initial = distribute_bricks(centers, p);
  p.optimize = true;
  const BrickDistribution spread = distribute_bricks(centers, p);
  p.clustered = true;
  const BrickDistribution clustered = distribute_bricks(centers, p);
  EXPECT_EQ(initial.swaps, 0);
  EXPECT_GT(spread.swaps, 0);
  EXPECT_GT(clustered.swaps, 0);
  const double q0 = summed_quality(centers, initial);
  EXPECT_GT(summed_quality(centers, spread), q0);
  EXPECT_LT(summed_quality(centers, clustered), q0);
  // Swaps exchange bricks that only one of the two ranks holds: copy counts and loads stay.
  EXPECT_EQ(copy_counts(spread), copy_counts(initial));
  EXPECT_EQ(copy_counts(clustered), copy_counts(initial));
  for (std::size_t r = 0; r < p.capacity.size(); ++r)
    EXPECT_EQ(spread.bricks_of_rank[r].size(), initial.bricks_of_rank[r].size());
}

TEST(Distribution, OneRankHoldsEverything) {
  DistributionParams p;
  p.capacity = {27};
  const BrickDistribution d = distribute_bricks(grid_centers(3, 3, 3), p);
  EXPECT_EQ(d.bricks_of_rank[0].size(), 27u);
  EXPECT_EQ(d.swaps, 0);
  EXPECT_DOUBLE_EQ(distribution_redundancy(d, 27), 1.0);
}

TEST(Distribution, FullRedundancyWhenEveryRankHoldsAll) {
  DistributionParams p;
  p.capacity = {27, 27, 40, 27};  // a capacity above the brick count counts as the brick count
  const BrickDistribution d = distribute_bricks(grid_centers(3, 3, 3), p);
  for (const auto& ranks : d.ranks_of_brick) EXPECT_EQ(ranks, (std::vector<int>{0, 1, 2, 3}));
  EXPECT_EQ(d.swaps, 0);  // nothing held by one rank only: no swap possible
  EXPECT_DOUBLE_EQ(distribution_redundancy(d, 27), 4.0);
}

TEST(Distribution, QualityAndRedundancyFormulas) {
  const std::vector<Vec3d> c = {{0, 0, 0}, {4, 0, 0}, {0, 9, 0}};
  // sqrt(4) + sqrt(9) + sqrt(sqrt(97))
  EXPECT_DOUBLE_EQ(distribution_quality(c, {0, 1, 2}), 2.0 + 3.0 + std::sqrt(std::sqrt(97.0)));
  EXPECT_DOUBLE_EQ(distribution_quality(c, {1}), 0.0);
  BrickDistribution d;
  d.bricks_of_rank = {{0, 1, 2}, {0}, {1, 2}};
  EXPECT_DOUBLE_EQ(distribution_redundancy(d, 3), 2.0);
  EXPECT_THROW(distribution_quality(c, {3}), InputError);
}

std::string distribution_error(int bricks, std::vector<int> capacity, int redundancy) {
  DistributionParams p;
  p.capacity = std::move(capacity);
  p.redundancy = redundancy;
  try {
    distribute_bricks(centers_for(bricks), p);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Distribution, InvalidParametersThrow) {
  EXPECT_NE(distribution_error(8, {}, 0).find("no ranks"), std::string::npos);
  EXPECT_NE(distribution_error(0, {4}, 0).find("no bricks"), std::string::npos);
  EXPECT_NE(distribution_error(8, {8, -1}, 0).find("rank 1 has negative capacity -1"),
            std::string::npos);
  EXPECT_NE(distribution_error(8, {8}, -1).find("negative redundancy"), std::string::npos);
  EXPECT_NE(distribution_error(10, {4, 5}, 0).find("10 bricks but the ranks hold only 9"),
            std::string::npos);
  EXPECT_NE(distribution_error(8, {8, 8}, 3).find("redundancy 3 exceeds the 2 ranks"),
            std::string::npos);
  EXPECT_NE(distribution_error(8, {8, 8, 7}, 3).find("needs 24 brick copies"), std::string::npos);
  // Raw capacity 19 >= 2 x 8, but the first rank can hold each of the 8 bricks only once: 8 + 7.
  EXPECT_NE(distribution_error(8, {12, 7}, 2).find("only 15"), std::string::npos);
  EXPECT_EQ(distribution_error(8, {12, 8}, 2), "");
}

}  // namespace
}  // namespace hpv
