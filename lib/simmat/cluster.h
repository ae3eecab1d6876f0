// Tasks 5-7 (Sec. 3.1) on a similarity artifact: clusters of space-time voxels, their masters,
// and the links between clusters.
//   Task 5: voxel (s, t) is active when at least min_lines filtered self-similarity lines cover
//           step t; active voxels join (union-find) their active temporal neighbours (s, t+-1)
//           and their active spatial neighbours (s', t) whose cross-similarity matrix has a
//           filtered line covering t. Clusters smaller than min_size voxels are dropped.
//           Labels 1..C are numbered by each cluster's first voxel in (t, s) order.
//   Task 6: the master is the voxel with the largest connection to its six space-time
//           neighbours in the cluster (cross line count to spatial ones, min of the two self
//           counts to temporal ones); ties go to the earlier voxel.
//   Task 7: for every pair of the link_clusters largest clusters (0: all), the cross-similarity
//           matrix of the masters' normalized signals; the link weight is the duration of its
//           longest filtered line. All pairs grow quadratically: 513 clusters of a 151x51x400
//           Karman street gave 131k pairs and 200 s on one core, so the default links the 100
//           largest (4950 pairs) and `--link-clusters 0` asks for every pair.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "simmat/extract.h"

namespace hpv::simmat {

struct ClusterParams {
  int min_lines = 1;   // --min-lines
  int min_size = 20;   // --min-size (voxels)
  int link_clusters = 100;  // --link-clusters: Task 7 among this many largest clusters (0 = all)
};

struct Clusters {
  int T = 0, D = 1, H = 1, W = 1;
  std::vector<std::uint32_t> labels;           // [T][S] (space fastest): 0 = none
  std::vector<std::uint64_t> size;             // [C]
  std::vector<std::array<std::int32_t, 4>> masters;  // [C] (x, y, z, t)
  std::vector<std::array<std::uint32_t, 2>> link_pairs;  // cluster labels (1-based)
  std::vector<float> link_weight;
};

Clusters cluster(const SimData& d, const ExtractParams& ep, const ClusterParams& cp);

// The adjusted Rand index of two labelings of the same voxels (1 = identical partitions).
double adjusted_rand_index(const std::vector<int>& a, const std::vector<int>& b);

}  // namespace hpv::simmat
