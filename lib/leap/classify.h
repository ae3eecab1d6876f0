// Step 5 of leapgen: leap and guard voxels, and the integrated output.
//
// Candidates: voxels whose Chebyshev distance (in voxels) to the nearest voxel of another label is
// > G, i.e. whose (2G+1)^3 neighbourhood, clipped to the box, lies in their region. Equivalently:
// no feature voxel within Chebyshev distance G - 1. (If the block held another label, the
// Chebyshev-monotone path from the centre to it would step from the region to another label at
// distance <= G - 1, and that step's first voxel is a feature; conversely a feature f within G - 1
// is another label itself or has one as a 26-neighbour, within G.) So candidates are the
// complement of a Chebyshev dilation of the features by G - 1: separable, linear time.
//
// Leap voxels: candidates with S * leap_unit >= reference_length (S >= 8: shorter leaps are not
// worth it). Guard voxels: non-leap voxels within Chebyshev distance G of a leap voxel; they are in
// that leap voxel's region (its whole G-block is) and get the region's mean quantized value,
// rounded (for R = 0 the exact value). All other voxels keep their quantized density. Since G >= 1,
// every 2x2x2 trilinear stencil that contains a leap voxel lies within Chebyshev distance 1 of it
// and therefore holds only leap and guard voxels of that one region.
#pragma once
#include <cstdint>
#include <vector>

#include "leap/lines.h"

namespace hpv::leap {

// Sets mask::kCandidate where no kFeature voxel is within Chebyshev distance guard - 1 (and, with
// box_faces, the voxel is more than `guard` voxels from every face of the box: the outside counts as
// another region); returns the count. Uses kTmpA as scratch.
std::uint64_t mark_candidates(Buffer<std::uint8_t>& m, const Dims& d, int guard, int threads, bool box_faces = false);

struct ClassifyResult {
  std::uint64_t leap_voxels = 0, guard_voxels = 0, regions_with_leaps = 0;
  std::uint64_t sum_steps = 0;  // over leap voxels (an integer sum: the same for any thread count)
  std::uint32_t max_steps = 0;
};

// Marks kLeap (candidates with steps[v] >= 8) and kGuard, then overwrites q with the integrated
// voxels: kLeapBit | S for leap voxels, the region's rounded mean q for guard voxels.
ClassifyResult classify_and_assemble(Buffer<std::uint8_t>& m, const Buffer<std::uint32_t>& steps,
                                     const Buffer<std::uint32_t>& labels, const Dims& d, int guard,
                                     std::vector<std::uint16_t>& q, int threads);

}  // namespace hpv::leap
