// Tasks 2-4 (Sec. 3.1) for one pair of normalized signals: the similarity matrix, evaluated block
// by block (blocks whose lower bound exceeds the threshold are skipped, and no whole matrix is
// ever stored), similarity lines by Marching Squares with transition nodes, polyline tracing,
// and the RQA filters.
//
// Matrix: rows i index the states of signal a, columns j those of signal b. A state is the delay
// vector (v(t), v(t+tau), .., v(t+(m-1)tau)) of the normalized signal; there are n = T-(m-1)tau.
//   distance  d(i,j) = max_k |a(i+k tau) - b(j+k tau)|   (maximum norm, as usual in RQA)
//   signed    g(i,j) = a(i) - b(j): its zero set runs along the valley floors of d (where the
//             states agree), so similarity lines are contours of g, kept where d < epsilon.
// A self-similarity matrix uses only i - j > theiler (the lower triangle without the trivial
// line of identity).
#pragma once
#include <array>
#include <cstdint>
#include <vector>

namespace hpv::simmat {

struct LineParams {
  double epsilon = 0.1;          // --epsilon: similarity threshold on d
  int min_length = 20;           // --min-length: duration in time steps, max(di, dj)
  double slope_min = 0.8;        // --slope A,B: di/dj of the line's end points
  double slope_max = 1.25;
  int embed_m = 1, embed_tau = 1;  // --embed m,tau
  int theiler = 3;               // self matrices: cells with i - j <= theiler are left out
  bool transition_nodes = true;  // false: plain Marching Squares (for comparison)
  int block = 32;                // cells per block edge for lower-bound skipping
};

struct Polyline {
  std::vector<std::array<float, 2>> pts;  // (i, j)
  float imin = 0, imax = 0, jmin = 0, jmax = 0;
  double duration() const { return std::max(imax - imin, jmax - jmin); }
  double slope() const;  // (i_last - i_first) / (j_last - j_first); +-inf when vertical
};

struct PairStats {
  std::uint64_t cells_total = 0;     // cells of the (triangular) matrix
  std::uint64_t cells_computed = 0;  // cells in blocks that were not skipped
  std::uint64_t lines_traced = 0;    // before filtering
};

// Number of states of a signal of T samples under the embedding; < 2 means no matrix.
int state_count(int T, const LineParams& p);

// Traced similarity lines of the pair (a, b) of normalized signals of length T; self = true for
// a's self-similarity (b ignored). With filter = true the RQA filters apply: each line is cut
// into the runs whose local slope lies in [slope_min, slope_max], and the runs that pass
// passes_filters() are returned.
std::vector<Polyline> similarity_lines(const float* a, const float* b, int T, bool self, const LineParams& p,
                                       bool filter = true, PairStats* stats = nullptr);

// True if the line passes the minimum length and slope range.
bool passes_filters(const Polyline& line, const LineParams& p);

// Adds 1 to count[t] for every line whose i-range or j-range covers time step t (once per line
// and step), saturating at 65535.
void add_coverage(const std::vector<Polyline>& lines, std::vector<std::uint16_t>& count);

// Self-check of the scan's word-parallel transition rule against the scalar rule it implements
// (nodes of the pair (a, b) where they disagree; 0 expected). For tests.
int transition_rule_mismatches(const float* a, const float* b, int T, const LineParams& p);

// d(i, j) as above (for plots and tests).
double state_distance(const float* a, const float* b, int i, int j, const LineParams& p);

}  // namespace hpv::simmat
