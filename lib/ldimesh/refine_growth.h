// Growth toward boundaries and silhouettes (thesis Sec. 5.2.2 (iii), Fig. 5.9): across every open
// edge of a preview cell a new top-level cell is added, whose far corners are the LDI samples that
// best match the edge's ends, or invalid stand-ins at the predicted depth where none matches.
// Refinement splits such cells (they hold invalid samples) so that their valid parts reach toward
// the true boundary; faces that keep an invalid vertex are dropped at the end.
#pragma once
#include <cstddef>

#include "ldimesh/refine_samples.h"

namespace hpv::ldi::refine {

// Appends the grown cells to cm.leaves (marked grown); returns how many. A cell is not grown
// where one of its directed edges is already used (it would overlap a cell or flip the
// orientation) or, with all corners valid, where it fails the preview's trimming test (the
// preview dropped it there on purpose).
std::size_t grow_boundaries(CellMesh& cm, const SampleContext& ctx);

}  // namespace hpv::ldi::refine
