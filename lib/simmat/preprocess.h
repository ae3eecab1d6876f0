// Task 1 (Sec. 3.1): per-signal triangular smoothing and normalization by the homological
// persistence of the local extrema, so that signals become comparable whatever their offset and
// amplitude.
#pragma once
#include <vector>

namespace hpv::simmat {

// Triangular (Bartlett) smoothing of odd width w (1 = none): weights 1, 2, .., (w+1)/2, .., 2, 1,
// renormalized at the ends so the signal is not pulled towards zero there.
std::vector<double> triangular_smooth(const float* s, int T, int width);

// Persistence normalization of a smoothed signal: extrema whose persistence is below
// `fraction` of the signal's range are cancelled (pairwise, smallest first: the 1-D persistence
// pairing); the signal is then mapped to [0, 1] between the lower envelope through the kept
// minima and the upper envelope through the kept maxima (linear between them, constant beyond).
// Returns false (out filled with 0) for a flat signal: its range is below 1e-9 of its magnitude.
bool normalize_persistence(const std::vector<double>& s, double fraction, float* out);

// The kept extrema (indices into s, alternating min/max) — exposed for tests and plots.
std::vector<int> persistent_extrema(const std::vector<double>& s, double fraction);

}  // namespace hpv::simmat
