// Which MPI rank holds which volume bricks (dissertation Sec. 7.2.1). The volume is cut into
// many equally sized bricks, each stored redundantly on several ranks, so that the per-frame
// scheduler (job_schedule.h) can move a brick's rendering between ranks without data transfer.
// A random initialization spreads the copies evenly; a swap optimization then scatters each
// rank's bricks across the volume, so that every rank holds cheap and expensive bricks for most
// camera positions. Deterministic: every rank computes the same distribution from the same input.
#pragma once
#include <cstdint>
#include <vector>

#include "core/vec.h"

namespace hpv {

struct DistributionParams {
  std::vector<int> capacity;  // per rank: how many bricks its memory budget holds (>= 0)
  // 0 = auto: fill the capacities (as in the thesis); K >= 1: each brick on exactly K ranks
  int redundancy = 0;
  // the "Brick Cluster" variant: optimize with the inverse quality (concentrate bricks)
  bool clustered = false;
  bool optimize = true;  // the swap optimization step
  std::uint64_t seed = 1;
};

struct BrickDistribution {
  std::vector<std::vector<int>> bricks_of_rank;  // sorted ascending
  std::vector<std::vector<int>> ranks_of_brick;  // sorted ascending
  int swaps = 0;                                 // swaps the optimization made
};

// centers: brick centres in brick-index units (i+0.5, j+0.5, k+0.5), one per brick.
// A capacity above the brick count counts as the brick count (a rank holds a brick at most
// once). Auto redundancy fills every capacity; redundancy K puts every brick on exactly K ranks.
// Throws InputError when there are no ranks or no bricks, a capacity or the redundancy is
// negative, K exceeds the rank count, or the capacities cannot hold the bricks (K times).
BrickDistribution distribute_bricks(const std::vector<Vec3d>& centers, const DistributionParams& p);

// Eq. 7.1, the spread of one rank's bricks: the sum over pairs i < j of sqrt(|c_i - c_j|).
double distribution_quality(const std::vector<Vec3d>& centers, const std::vector<int>& bricks);

// Eq. 7.2: the mean number of copies of a brick, sum over ranks of |B_d| / |B|.
double distribution_redundancy(const BrickDistribution& d, int brick_count);

}  // namespace hpv
