// Step 2 of leapgen: homogeneous regions.
//
// A voxel's key is its quantized value q for range R = 0 (regions are exactly constant at 15-bit
// precision), else floor(q / (R * 32767)): the value range is cut into bins of width R (a fraction
// of max - min), so every region's value range is below R. The definition is deterministic and
// independent of any visiting order; the price is that noise straddling a bin edge splits a
// region that a flood fill seeded inside it would have kept whole.
//
// Regions are the 6-connected components of voxels of equal key. Each voxel's label is the
// smallest linear voxel index (x fastest) of its component, so labels do not depend on the thread
// count or schedule.
//
// Parallel union-find: the volume is cut into z-slabs, one per OpenMP thread; each thread unions
// voxels with their -x, -y and -z neighbours inside its slab; then the slab interfaces are merged;
// then every voxel is pointed at its root. A union always links the larger root to the smaller,
// so every parent index is below its child's and the root of a component is its minimum index.
#pragma once
#include <cstdint>
#include <vector>

#include "leap/lines.h"

namespace hpv::leap {

// The key of each quantized value 0..32767 for range R.
std::vector<std::uint32_t> region_keys(double range);

// Labels (x fastest). Volumes of 2^32 voxels or more are refused (hpv::Error).
Buffer<std::uint32_t> segment_regions(const std::vector<std::uint16_t>& q, const Dims& d, double range,
                                           int threads);

// Number of regions: voxels that are their own label.
std::uint64_t count_regions(const Buffer<std::uint32_t>& labels, int threads);

}  // namespace hpv::leap
