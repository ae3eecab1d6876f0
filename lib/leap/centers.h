// The thesis's approximation of the leap values (Sec. 4.1.1), kept to reproduce its trade-off
// (leapgen --leap-method centers); the exact EDT (edt.h) is both faster and better.
//
// Feature voxel centres (world coordinates) go into a k-d tree (nanoflann). Only features of
// regions that hold candidates are needed: the nearest feature of a voxel is always one of its own
// region (the path argument of edt.h), so the others cannot be nearer. Then:
//  1. A candidate becomes a centre with probability P, decided by a counter-based hash of
//     (seed, voxel index): deterministic and independent of the visiting order.
//  2. A centre's value S_c is exact: its nearest feature from the k-d tree, the squared distance
//     recomputed from the integer voxel offsets as in edt.h, then floor((d - |spacing|) / unit).
//  3. Every candidate v within Q * S_c * leap_unit of a centre c gets
//     max(existing, floor(S_c - |v - c| / leap_unit)). By the triangle inequality
//     d_f(v) >= d_f(c) - |v - c|, so this never exceeds v's exact value.
//  4. Candidates left without a value get their own exact k-d tree query.
// Parallel over voxels, with the groups' maxima taken by atomic compare-and-swap: max is
// order-independent, so the result does not depend on the thread count. The cost grows with
// P * candidates * (Q * S)^3 voxels visited by the groups.
#pragma once
#include <cstdint>
#include <vector>

#include "core/volume.h"
#include "leap/leap_volume.h"
#include "leap/lines.h"

namespace hpv::leap {

// S for every candidate (mask::kCandidate) of `m`; 0 elsewhere. Fills stats->centers,
// tree_points, group_voxels and exact_queries when given. Uses mask::kRootMark as scratch.
Buffer<std::uint32_t> leap_values_centers(Buffer<std::uint8_t>& m, const Buffer<std::uint32_t>& labels,
                                               const Grid& g, const LeapParams& p, LeapStats* stats);

// Whether voxel `index` is a centre for (seed, probability).
bool is_center(std::uint64_t seed, std::uint64_t index, double probability);

}  // namespace hpv::leap
