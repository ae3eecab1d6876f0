// LDI extension samples of refinement (thesis Sec. 5.2.2 (ii)): all sample requests of one
// refinement step are collected and cast as one batch of short ray segments at sub-pixel
// positions (ldi.h cast_segments, in parallel); each request takes the crossing its neighbours
// predict best (the preview's two-sided normal-based depth prediction).
#pragma once
#include <array>
#include <vector>

#include "ldimesh/refine_cells.h"

namespace hpv::ldi::refine {

struct SampleRequest {
  int axis = 0;
  long U = 0, V = 0;        // lattice position
  std::array<int, 4> from;  // the neighbouring vertices that predict its depth
  int count = 0;            // 2 (edge midpoint) or 4 (cell centre)
  double reach = 0;         // how far a fallback projection may move (world units)
  // The largest accepted two-sided prediction error (world units): max_match_pixels times the
  // requesting cell's edge, as the preview's limit is for one-pixel cells. The ray segment
  // spans the predicted depth +- this much, as no crossing beyond could be accepted.
  double max_cost = 0;
};

struct SampleContext {
  const ScalarSource& src;
  double iso;
  const Lattice& lat;
  const RefineParams& p;
};

// One batch: a vertex per request, in request order (deterministic ids). A request without an
// acceptable crossing is projected onto the surface from its predicted point (distance.h
// snap_to_surface, within `reach`); where that fails too, an invalid vertex is made.
std::vector<int> resolve_samples(CellMesh& cm, const std::vector<SampleRequest>& req, const SampleContext& ctx,
                                 RefineStats* st);

// The depth at lattice position (U, V) that the tangent plane of vertex e predicts.
double predict_depth(const CellMesh& cm, const Lattice& lat, int e, long U, long V);

}  // namespace hpv::ldi::refine
