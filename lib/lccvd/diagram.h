// The state the phases work on (internal to lib/lccvd): per site its points ("slots", each a
// copy of the coordinates and the point's index, contiguous per site so that scanning a site's
// points is a linear pass), the coordinate sum, the position (the mean), a bound on the
// distance to its farthest point (bounding-sphere pruning) and a version that changes whenever
// its point set changes (stability pruning).
// On periodic axes a site's slots hold the image of each point nearest to the site, so all
// arithmetic inside a site is plain Euclidean; points are re-imaged when they change site.
#pragma once
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "lccvd/geometry.h"
#include "lccvd/lccvd.h"
#include "lccvd/slot.h"

namespace hpv::lccvd {

// A pair (site, other) found stable: no exchange at the versions recorded.
struct StableRecord {
  std::uint32_t other, version_self, version_other;
};

// The record of (site, other) in the site's list, or null.
inline StableRecord* find_record(std::vector<StableRecord>& v, std::uint32_t other) {
  for (auto& r : v)
    if (r.other == other) return &r;
  return nullptr;
}

// Forgets the records of a site whose points changed since (they would never match again).
inline void forget_stale_records(std::vector<StableRecord>* v, std::uint32_t version_self) {
  std::size_t w = 0;
  for (const StableRecord& r : *v)
    if (r.version_self == version_self) (*v)[w++] = r;
  v->resize(w);
}

template <int D>
struct Diagram {
  using Pos = std::array<double, D>;
  Geometry geo;
  std::uint32_t cmin = 1, cmax = 1;
  std::vector<std::vector<Slot<D>>> pts;
  std::vector<Pos> site, sum;
  std::vector<double> radius;
  std::vector<std::uint32_t> version;
  std::vector<std::vector<StableRecord>> stable;  // kept by the lower site index of a pair
  // refresh_changed_sites: the version and energy of each site at its last exact refresh.
  std::vector<std::uint32_t> refreshed;
  std::vector<double> energy;

  std::size_t sites() const { return site.size(); }
  void resize(std::size_t S) {
    pts.assign(S, {});
    site.assign(S, Pos{});
    sum.assign(S, Pos{});
    radius.assign(S, 0.0);
    version.assign(S, 0);
    stable.assign(S, {});
    refreshed.assign(S, 0);
    energy.assign(S, 0.0);
  }
  void set_position_from_sum(std::uint32_t i) {
    const double n = double(pts[i].size());
    for (int a = 0; a < D; ++a) site[i][a] = n > 0 ? sum[i][a] / n : site[i][a];
  }
};

// Exact sums, positions, radii and energies of every site (in parallel, deterministic);
// re-centres sites that left a periodic box. Returns the total energy sum |x - s|^2, summed in
// site order.
template <int D>
double refresh_sites(Diagram<D>& g);

// The same inside (B)'s iterations, where only exchange_pair changes points (and bumps the
// versions): sites whose version equals that of their last refresh are skipped, since a
// refresh of them would recompute the very same values.
template <int D>
double refresh_changed_sites(Diagram<D>& g);

// (A) Initialization of frame `pos` (N points): random sites, c_min nearest unassigned points
// each, the rest to the nearest site below c_max.
template <int D>
void initialize(Diagram<D>& g, const float* pos, std::size_t n, std::uint64_t seed);

// (A) as Balzer et al. 2009: random sites; the points in a random order, each to the nearest
// site (at its initial position) that holds fewer than its share (N/S, split into integers
// within [c_min, c_max]).
template <int D>
void initialize_balzer(Diagram<D>& g, const float* pos, std::size_t n, std::uint64_t seed);

// Frames after the first: the previous assignment with the new coordinates.
template <int D>
void carry_over(Diagram<D>& g, const float* pos, std::size_t n);

// (B) Point exchange until convergence; fills iterations/exchanges/pruning and the energy history.
template <int D>
void exchange(Diagram<D>& g, const Params& p, StepStats* st);

// (B) on the GPU (lib/cuda/lccvd_gpu_cuda.cpp; builds without CUDA throw InputError): the same
// iteration, groups and swap network, with the pairs run by the slot-array exchange
// (slot_arrays.h) one per thread of a warp. Fills `device_bytes` with the peak device memory.
template <int D>
void exchange_gpu(Diagram<D>& g, const Params& p, StepStats* st);

// (C) One round of temporary c_min relaxation; returns the number of bad sites treated.
template <int D>
std::uint32_t relax_round(Diagram<D>& g, double z);

// One pair of sites: point-for-point swaps and point-for-free-slot moves that respect
// [c_min, c_max] and strictly lower the energy; returns the number of points that changed site.
template <int D>
std::uint32_t exchange_pair(Diagram<D>& g, std::uint32_t i, std::uint32_t j);

// Moves the point in slot k of site `from` to site `to` (re-imaged for `to`), updating sums,
// positions and versions; O(1) (the last slot fills the gap).
template <int D>
void move_point(Diagram<D>& g, std::uint32_t from, std::size_t k, std::uint32_t to);

}  // namespace hpv::lccvd
