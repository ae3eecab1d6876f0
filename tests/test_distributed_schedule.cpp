// Brick distribution (brick_distribution.h) and per-frame job scheduling (job_schedule.h) of the
// distributed renderer: the MPI-free, deterministic algorithms every rank runs on the same input.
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
#include "distributed/job_schedule.h"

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

double uniform01(std::mt19937_64& rng) { return double(rng() >> 11) * 0x1.0p-53; }

// Heavy-tailed (Pareto, shape 1.2): most jobs cheap, a few dominate a frame, as a brick that the
// camera is inside of does.
double heavy_tailed(std::mt19937_64& rng) { return std::pow(1.0 - uniform01(rng), -1.0 / 1.2); }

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

// ---------------------------------------------------------------------------- job scheduling

struct ScheduleCase {
  BrickDistribution d;
  std::vector<Job> jobs;
  std::vector<double> speed;
};

// Visible bricks (at least one) with random footprints and heavy-tailed work per pixel, split
// as the renderer splits them.
std::vector<Job> random_jobs(std::mt19937_64& rng, int bricks, int ranks) {
  std::vector<Job> jobs;
  for (int b = 0; b < bricks; ++b) {
    if (uniform01(rng) < 0.3 && !(b == bricks - 1 && jobs.empty())) continue;
    const int x0 = uniform_int(rng, 0, 900), y0 = uniform_int(rng, 0, 900);
    const PixelRect r{x0, y0, x0 + uniform_int(rng, 1, 300), y0 + uniform_int(rng, 1, 300)};
    jobs.push_back({b, r, double(r.area()) * 1e-7 * heavy_tailed(rng)});
  }
  return split_jobs(jobs, split_threshold(jobs, ranks));
}

enum class Capacities { Random, Equal, Full };

// 1..max_ranks ranks (at least `redundancy`) and 8..200 bricks; Random and Equal capacities
// hold every brick `redundancy` times (0: auto, at least once), Full ones hold all bricks on
// every rank.
ScheduleCase random_case(std::mt19937_64& rng, int redundancy, Capacities kind, bool random_speed,
                         int max_ranks = 16) {
  const int ranks = uniform_int(rng, std::max(1, redundancy), max_ranks),
            bricks = uniform_int(rng, 8, 200);
  const int least = (std::max(1, redundancy) * bricks + ranks - 1) / ranks;
  DistributionParams p;
  p.redundancy = kind == Capacities::Full ? 0 : redundancy;
  if (kind == Capacities::Random) p.capacity = random_capacities(rng, ranks, bricks, redundancy);
  if (kind == Capacities::Equal)
    p.capacity.assign(ranks, uniform_int(rng, least, std::min(bricks, 2 * least)));
  if (kind == Capacities::Full) p.capacity.assign(ranks, bricks);
  // The works are random per brick, not correlated in space, so the spatial optimization would
  // not change what the scheduler faces; leaving it out keeps thousands of cases fast.
  p.optimize = false;
  p.seed = rng();
  ScheduleCase c;
  c.d = distribute_bricks(centers_for(bricks), p);
  c.jobs = random_jobs(rng, bricks, ranks);
  for (int r = 0; r < ranks; ++r)
    c.speed.push_back(random_speed ? 0.25 + 0.75 * uniform01(rng) : 1.0);
  return c;
}

double max_load(const Schedule& s) {
  return *std::max_element(s.predicted_seconds.begin(), s.predicted_seconds.end());
}

TEST(Schedule, EveryJobOnceOnAHolder) {
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 300; ++trial) {
    const ScheduleCase c = random_case(rng, trial % 3, Capacities::Random, trial % 2 == 0);
    const Schedule s = schedule_jobs(c.jobs, c.d, c.speed);
    ASSERT_EQ(s.rank_of_job.size(), c.jobs.size());
    std::vector<double> load(c.speed.size(), 0.0);
    for (std::size_t j = 0; j < c.jobs.size(); ++j) {
      const std::vector<int>& holders = c.d.ranks_of_brick[c.jobs[j].brick];
      ASSERT_TRUE(std::binary_search(holders.begin(), holders.end(), s.rank_of_job[j]))
          << "trial " << trial;
      load[s.rank_of_job[j]] += c.jobs[j].work / c.speed[s.rank_of_job[j]];
    }
    for (std::size_t r = 0; r < load.size(); ++r)
      EXPECT_NEAR(s.predicted_seconds[r], load[r], 1e-12 * (1 + load[r]));
    EXPECT_GE(max_load(s), makespan_lower_bound(c.jobs, c.d, c.speed) * (1 - 1e-12));
  }
}

// The largest ratio of the scheduler's makespan to the lower bound over random cases,
// redundancy 2 and 3 alternating (Full: every rank holds everything), equal speeds.
double worst_ratio(std::uint64_t seed, Capacities kind, int cases) {
  std::mt19937_64 rng(seed);
  double worst = 0;
  for (int trial = 0; trial < cases; ++trial) {
    const ScheduleCase c = random_case(rng, 2 + trial % 2, kind, false);
    worst = std::max(worst, max_load(schedule_jobs(c.jobs, c.d, c.speed)) /
                                makespan_lower_bound(c.jobs, c.d, c.speed));
  }
  return worst;
}

// Tolerances from measurement: 2000 cases of these seeds give worst ratios 1.3241 (full),
// 1.6723 (equal capacities) and 1.7759 (random capacities); the test runs the first 1000 of each
// to stay fast. Two more runs of 2000 cases per kind (other seeds, one with random speeds
// 0.25..1) gave at most 1.31 / 1.78 / 1.75, medians 1.00 / 1.04-1.05 / 1.05 and 99th
// percentiles up to 1.19 / 1.54 / 1.50. Full redundancy after splitting is LPT on identical
// ranks, within 4/3 of the optimum. With redundancy 2-3 the bound is the exact optimum of the
// divisible relaxation (Hall's condition over all rank sets), so the excess is the indivisible
// pieces on small confined rank sets plus the greedy choice (moving and swapping jobs off the
// fullest rank afterwards brought the worst case to about 1.5).
TEST(Schedule, MakespanNearLowerBound) {
  EXPECT_LE(worst_ratio(5, Capacities::Full, 1000), 1.34);
  EXPECT_LE(worst_ratio(6, Capacities::Equal, 1000), 1.8);
  EXPECT_LE(worst_ratio(7, Capacities::Random, 1000), 1.8);
}

TEST(Schedule, RedundancyOneIsForced) {
  std::mt19937_64 rng(9);
  for (int trial = 0; trial < 50; ++trial) {
    const ScheduleCase c = random_case(rng, 1, Capacities::Random, true);
    std::vector<double> forced(c.speed.size(), 0.0);
    for (const Job& j : c.jobs) {
      const int r = c.d.ranks_of_brick[j.brick][0];
      forced[r] += j.work / c.speed[r];
    }
    const Schedule s = schedule_jobs(c.jobs, c.d, c.speed);
    for (std::size_t j = 0; j < c.jobs.size(); ++j)
      ASSERT_EQ(s.rank_of_job[j], c.d.ranks_of_brick[c.jobs[j].brick][0]);
    // The schedule adds in decreasing work order, `forced` in job order: equal to roundoff.
    for (std::size_t r = 0; r < forced.size(); ++r)
      EXPECT_NEAR(s.predicted_seconds[r], forced[r], 1e-12 * forced[r]);
    EXPECT_NEAR(makespan_lower_bound(c.jobs, c.d, c.speed), max_load(s), 1e-12 * max_load(s));
  }
}

// The bound's rank-set part against all 2^R rank sets, on cases small enough to enumerate.
TEST(Schedule, LowerBoundIsTheBestRankSetRatio) {
  std::mt19937_64 rng(17);
  for (int trial = 0; trial < 100; ++trial) {
    const ScheduleCase c = random_case(rng, 1 + trial % 3, Capacities::Random, true, 8);
    const int ranks = int(c.speed.size());
    std::vector<double> work_of_brick(c.d.ranks_of_brick.size(), 0.0);
    double largest_job = 0;
    for (const Job& j : c.jobs) {
      work_of_brick[j.brick] += j.work;
      double fastest = 0;
      for (int r : c.d.ranks_of_brick[j.brick]) fastest = std::max(fastest, c.speed[r]);
      largest_job = std::max(largest_job, j.work / fastest);
    }
    double best = largest_job;
    for (unsigned set = 1; set < (1u << ranks); ++set) {
      double work = 0, speed = 0;
      for (std::size_t b = 0; b < work_of_brick.size(); ++b) {
        unsigned holders = 0;
        for (int r : c.d.ranks_of_brick[b]) holders |= 1u << r;
        if ((holders & ~set) == 0) work += work_of_brick[b];
      }
      for (int r = 0; r < ranks; ++r)
        if (set >> r & 1) speed += c.speed[r];
      best = std::max(best, work / speed);
    }
    EXPECT_NEAR(makespan_lower_bound(c.jobs, c.d, c.speed), best, 1e-12 * best)
        << "trial " << trial;
  }
}

TEST(Schedule, TiesGoToTheLowestRankAndOrderIsByWork) {
  BrickDistribution d;
  d.bricks_of_rank = {{0, 1}, {0, 1}};
  d.ranks_of_brick = {{0, 1}, {0, 1}};
  const std::vector<Job> jobs = {
      {1, {0, 0, 4, 4}, 1.0}, {0, {0, 0, 4, 4}, 3.0}, {0, {4, 0, 8, 4}, 1.0}};
  const Schedule s = schedule_jobs(jobs, d, {1.0, 1.0});
  // 3.0 -> rank 0 (tie); then brick 0's 1.0 before brick 1's -> rank 1; then brick 1's -> rank 1.
  EXPECT_EQ(s.rank_of_job, (std::vector<int>{1, 0, 1}));
  EXPECT_EQ(s.predicted_seconds, (std::vector<double>{3.0, 2.0}));
}

TEST(Schedule, InvalidInputThrows) {
  BrickDistribution d;
  d.bricks_of_rank = {{0}, {}};
  d.ranks_of_brick = {{0}, {}};
  const std::vector<Job> ok = {{0, {0, 0, 4, 4}, 1.0}};
  EXPECT_THROW(schedule_jobs(ok, d, {1.0}), InputError);       // one speed for two ranks
  EXPECT_THROW(schedule_jobs(ok, d, {1.0, 0.0}), InputError);  // zero speed
  EXPECT_THROW(schedule_jobs({{1, {0, 0, 4, 4}, 1.0}}, d, {1.0, 1.0}), InputError);  // unheld
  EXPECT_THROW(schedule_jobs({{2, {0, 0, 4, 4}, 1.0}}, d, {1.0, 1.0}), InputError);  // range
  EXPECT_THROW(makespan_lower_bound({{0, {0, 0, 4, 4}, -1.0}}, d, {1.0, 1.0}), InputError);
}

// -------------------------------------------------------------------------------- splitting

TEST(SplitJobs, ConservesWorkAndTilesTheRect) {
  std::mt19937_64 rng(13);
  for (int trial = 0; trial < 300; ++trial) {
    const int x0 = uniform_int(rng, -50, 50), y0 = uniform_int(rng, -50, 50);
    const Job job{trial,
                  {x0, y0, x0 + uniform_int(rng, 1, 400), y0 + uniform_int(rng, 1, 400)},
                  heavy_tailed(rng)};
    const double threshold = job.work * uniform01(rng) * 0.5;
    const int min_side = uniform_int(rng, 1, 16);
    const std::vector<Job> pieces = split_jobs({job}, threshold, min_side);
    double work = 0;
    std::int64_t area = 0;
    for (std::size_t i = 0; i < pieces.size(); ++i) {
      const Job& p = pieces[i];
      EXPECT_EQ(p.brick, job.brick);
      EXPECT_EQ(intersect(p.rect, job.rect), p.rect) << "piece outside the job";
      EXPECT_GE(p.rect.width(), std::min(min_side, job.rect.width()));
      EXPECT_GE(p.rect.height(), std::min(min_side, job.rect.height()));
      EXPECT_NEAR(p.work, job.work * double(p.rect.area()) / double(job.rect.area()),
                  1e-12 * job.work);
      // Under the threshold, or too small to halve along its longer side.
      const int longer = std::max(p.rect.width(), p.rect.height());
      EXPECT_TRUE(p.work <= threshold || longer / 2 < min_side) << "trial " << trial;
      for (std::size_t k = i + 1; k < pieces.size(); ++k)
        EXPECT_TRUE(intersect(p.rect, pieces[k].rect).empty()) << "overlap";
      work += p.work;
      area += p.rect.area();
    }
    EXPECT_EQ(area, job.rect.area());  // disjoint and inside, so they tile it
    EXPECT_NEAR(work, job.work, 1e-12 * job.work);
  }
}

TEST(SplitJobs, KeepsJobOrderAndCheapJobs) {
  const std::vector<Job> jobs = {{0, {0, 0, 64, 32}, 4.0}, {1, {0, 0, 8, 8}, 0.5}};
  const std::vector<Job> out = split_jobs(jobs, 1.0);
  ASSERT_EQ(out.size(), 5u);  // 64x32 -> two 32x32 (work 2) -> four 16x32 (work 1, not above 1)
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(out[i].brick, 0);
    EXPECT_DOUBLE_EQ(out[i].work, 1.0);
  }
  EXPECT_EQ(out[4].brick, 1);
  EXPECT_EQ(out[4].rect, jobs[1].rect);
  EXPECT_DOUBLE_EQ(split_threshold(jobs, 3), 4.5 / 6.0);
  EXPECT_THROW(split_jobs(jobs, -1.0), InputError);
  EXPECT_THROW(split_jobs(jobs, 1.0, 0), InputError);
  EXPECT_THROW(split_jobs({{0, {0, 0, 0, 8}, 1.0}}, 1.0), InputError);
}

// -------------------------------------------------------------------------------- cost model

// Timings as a simulated renderer would report them: each job takes its true work (the brick's
// true work per pixel times the job's area) divided by the true speed of its rank.
std::vector<JobTiming> simulate(const std::vector<Job>& jobs, const Schedule& s,
                                const std::vector<double>& work_per_pixel,
                                const std::vector<double>& true_speed) {
  std::vector<JobTiming> t;
  for (std::size_t j = 0; j < jobs.size(); ++j) {
    const int r = s.rank_of_job[j];
    t.push_back({jobs[j].brick, jobs[j].rect, r,
                 work_per_pixel[jobs[j].brick] * double(jobs[j].rect.area()) / true_speed[r]});
  }
  return t;
}

std::vector<Job> predicted_jobs(const CostModel& m, const std::vector<BrickFootprint>& footprints) {
  std::vector<Job> jobs;
  for (const BrickFootprint& f : footprints) jobs.push_back({f.brick, f.rect, m.predict(f)});
  return jobs;
}

TEST(CostModel, ConstantCostReproducesItself) {
  CostModel m(3, 1);
  const std::vector<BrickFootprint> f = {
      {0, {0, 0, 10, 10}}, {1, {0, 0, 20, 10}}, {2, {5, 5, 6, 6}}};
  const std::vector<Job> jobs = predicted_jobs(m, f);
  EXPECT_DOUBLE_EQ(jobs[1].work, 200 * 1e-7);  // first frame: area x 1e-7 s
  const std::vector<double> seconds = {0.01, 0.5, 0.002};
  std::vector<JobTiming> t;
  for (int b = 0; b < 3; ++b) t.push_back({b, f[b].rect, 0, seconds[b]});
  for (int frame = 0; frame < 3; ++frame) {
    m.update(predicted_jobs(m, f), t);
    for (int b = 0; b < 3; ++b) EXPECT_DOUBLE_EQ(m.predict(f[b]), seconds[b]);
  }
  EXPECT_EQ(m.speed(), std::vector<double>{1.0});
}

TEST(CostModel, ScalesWithAreaAndFillsInUnmeasuredBricks) {
  CostModel m(3, 1);
  const Job j1{1, {0, 0, 10, 30}, 3e-5};
  // Brick 0 ran in two pieces; its footprint is their union (area 100).
  const std::vector<Job> jobs = {{0, {0, 0, 5, 10}, 5e-6}, {0, {5, 0, 10, 10}, 5e-6}, j1};
  m.update(jobs, {{0, {0, 0, 5, 10}, 0, 0.2}, {0, {5, 0, 10, 10}, 0, 0.2}, {1, j1.rect, 0, 0.2}});
  EXPECT_DOUBLE_EQ(m.predict({0, {0, 0, 10, 10}}), 0.4);
  EXPECT_DOUBLE_EQ(m.predict({0, {0, 0, 20, 10}}), 0.8);   // twice the area
  EXPECT_DOUBLE_EQ(m.predict({0, {0, 0, 100, 10}}), 1.6);  // 10x, clamped to 4x
  EXPECT_DOUBLE_EQ(m.predict({0, {0, 0, 1, 10}}), 0.1);    // 1/10, clamped to 1/4
  EXPECT_DOUBLE_EQ(m.predict({1, {0, 0, 10, 15}}), 0.1);
  // Brick 2 never ran: its area times the measured bricks' work per pixel, 0.6 s / 400 px.
  EXPECT_DOUBLE_EQ(m.predict({2, {0, 0, 10, 10}}), 0.15);
}

TEST(CostModel, SpeedsConvergeAndTheScheduleBalances) {
  const int bricks = 16;
  std::vector<BrickFootprint> footprints;
  std::vector<double> work_per_pixel;
  std::mt19937_64 rng(21);
  for (int b = 0; b < bricks; ++b) {
    footprints.push_back({b, {0, 0, 64 + 8 * b, 64}});
    work_per_pixel.push_back(1e-6 * (0.2 + uniform01(rng)));
  }
  DistributionParams p;
  p.capacity = {bricks, bricks};  // both ranks hold everything: the scheduler is free
  const BrickDistribution d = distribute_bricks(centers_for(bricks), p);
  const std::vector<double> true_speed = {1.0, 0.5};
  CostModel m(bricks, 2);
  std::vector<double> predicted, measured;
  for (int frame = 0; frame < 6; ++frame) {
    const std::vector<Job> whole = predicted_jobs(m, footprints);
    const std::vector<Job> jobs = split_jobs(whole, split_threshold(whole, 2));
    const Schedule s = schedule_jobs(jobs, d, m.speed());
    const std::vector<JobTiming> t = simulate(jobs, s, work_per_pixel, true_speed);
    predicted = s.predicted_seconds;
    measured.assign(2, 0.0);
    for (const JobTiming& x : t) measured[x.rank] += x.seconds;
    m.update(jobs, t);
  }
  // Measured: rank 1's speed 0.74, 0.58, 0.55, 0.53, 0.52, 0.51 after frames 1-6 (the first
  // frame's predictions know nothing); the last frame's loads 1.3 % apart predicted, 1.8 %
  // measured (frame 1: 81 % measured).
  EXPECT_DOUBLE_EQ(m.speed()[0], 1.0);
  EXPECT_NEAR(m.speed()[1], 0.5, 0.05 * 0.5);
  for (const std::vector<double>& load : {predicted, measured})
    EXPECT_LE(std::max(load[0], load[1]), 1.1 * std::min(load[0], load[1]));
}

TEST(CostModel, SameInputsSameSchedules) {
  const std::vector<BrickFootprint> footprints = {
      {0, {0, 0, 40, 40}}, {1, {30, 0, 90, 50}}, {2, {0, 0, 9, 9}}};
  DistributionParams p;
  p.capacity = {2, 2, 2};
  const BrickDistribution d = distribute_bricks(grid_centers(3, 1, 1), p);
  CostModel a(3, 3), b(3, 3);
  for (int frame = 0; frame < 4; ++frame) {
    const std::vector<Job> ja = split_jobs(predicted_jobs(a, footprints), 1e-5);
    const std::vector<Job> jb = split_jobs(predicted_jobs(b, footprints), 1e-5);
    const Schedule sa = schedule_jobs(ja, d, a.speed()), sb = schedule_jobs(jb, d, b.speed());
    ASSERT_EQ(sa.rank_of_job, sb.rank_of_job);
    ASSERT_EQ(sa.predicted_seconds, sb.predicted_seconds);
    const std::vector<JobTiming> t = simulate(ja, sa, {1e-6, 3e-6, 2e-7}, {1.0, 0.7, 0.9});
    a.update(ja, t);
    b.update(jb, t);
    ASSERT_EQ(a.speed(), b.speed());
  }
}

TEST(CostModel, MismatchedTimingsThrow) {
  CostModel m(2, 2);
  const std::vector<Job> jobs = {{0, {0, 0, 8, 8}, 1.0}, {1, {0, 0, 8, 8}, 1.0}};
  const JobTiming t0{0, {0, 0, 8, 8}, 0, 0.1}, t1{1, {0, 0, 8, 8}, 1, 0.1};
  EXPECT_NO_THROW(m.update(jobs, {t1, t0}));                                   // any order
  EXPECT_THROW(m.update(jobs, {t0}), InputError);                              // job 1 untimed
  EXPECT_THROW(m.update(jobs, {t0, t1, t1}), InputError);                      // timed twice
  EXPECT_THROW(m.update(jobs, {t0, {1, {0, 0, 8, 9}, 1, 0.1}}), InputError);   // no such job
  EXPECT_THROW(m.update(jobs, {t0, {1, {0, 0, 8, 8}, 2, 0.1}}), InputError);   // rank range
  EXPECT_THROW(m.update(jobs, {t0, {1, {0, 0, 8, 8}, 1, -1.0}}), InputError);  // negative time
  EXPECT_THROW(m.predict({2, {0, 0, 8, 8}}), InputError);
  EXPECT_THROW(CostModel(0, 1), InputError);
}

}  // namespace
}  // namespace hpv
