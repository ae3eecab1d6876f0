// Task 8 (matrix view, Fig. 3.1b / 3.4): one similarity matrix in grey (black = similar), its
// filtered similarity lines in colour, and the two normalized signals along its axes.
#pragma once
#include "render/image.h"
#include "simmat/lines.h"

namespace hpv::simmat {

// a is drawn along the rows (i upwards from the bottom), b along the columns; self = a with itself.
Image plot_matrix(const float* a, const float* b, int T, bool self, const LineParams& p);

}  // namespace hpv::simmat
