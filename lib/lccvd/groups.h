// Partition of sites into groups for the parallel point exchange (thesis Fig. 3.13(a), 3.14) and
// the swap network inside a group (Fig. 3.13(c)).
#pragma once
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

// Orders pairs into passes so that no site is in two pairs of one pass (greedy edge colouring
// in the given order): the pairs of a pass are independent and could run in lockstep (one per
// thread of a warp on the GPU); the CPU runs the passes of a group in order.
std::vector<std::vector<SitePair>> swap_network(const std::vector<SitePair>& pairs);

}  // namespace hpv::lccvd
