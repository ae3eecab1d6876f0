// Loose capacity-constrained Voronoi diagrams (LCCVD, thesis Sec. 3.2; README "lccvd"): S sites
// represent N points, each site the mean of the points assigned to it, the number of points per
// site within [c_min, c_max] = max(m(1 -/+ L), 1), m = N/S. L = 0 is the strict CCVD of Balzer
// et al. (2009); mode kmeans drops the constraints (c_min = 1, c_max = N).
// Phases per frame: (A) initialization (init.cpp), (B) point exchange (exchange.cpp, groups.cpp),
// (C) optional temporary c_min relaxation (relax.cpp). Frames after the first start from the
// previous frame's assignment.
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "lccvd/particles.h"

namespace hpv::lccvd {

enum class Mode { kLccvd, kKmeans };
// (A) variants: kThesis, the thesis's (each site in turn takes its c_min nearest unassigned
// points); kBalzer, Balzer et al. 2009's (the points in random order, each to the nearest site
// that still has room for its share m of the points).
enum class Init { kThesis, kBalzer };
// Where (B) runs: kCpu, OpenMP groups (exchange.cpp); kCuda, groups across the multiprocessors
// of the GPU, one pair per warp (exchange_slots.cpp, lib/cuda/lccvd_kernel.cu);
// kHostSlots, the GPU path's algorithm and slot arrays on the host, one task item after another
// (tests of the GPU path on machines without one). (A) and (C) run on the CPU, as in the thesis.
enum class Device { kCpu, kCuda, kHostSlots };

struct Params {
  std::uint32_t points_per_site = 1024;  // M
  double looseness = 0.0;                // L
  Mode mode = Mode::kLccvd;
  Init init = Init::kThesis;
  Device device = Device::kCpu;
  bool relax = false;       // (C), z = relax_z, at most relax_rounds per frame
  double relax_z = 0.85;
  int relax_rounds = 5;
  std::uint64_t seed = 1;
  int threads = 0;          // 0: all
  int group_size = 128;     // sites per group (thesis: 128)
  int max_iterations = 100000;
  double time_limit = 0;    // seconds per frame for the exchange; 0: none
  double tolerance = 0;     // stop when a full displacement cycle lowers the energy by less (relative)
  bool progress = false;
};

// Site count and capacity interval for N points: S = max(1, floor(N/M)); c_min = max(floor(m(1-L)), 1),
// c_max = max(ceil(m(1+L)), 1) with m = N/S (so L = 0 and N = S*M give c_min = c_max = M, and
// N < M gives one site holding every point).
struct Capacity {
  std::uint32_t sites = 0, cmin = 0, cmax = 0;
};
Capacity capacity_for(std::size_t n, const Params& p);

// The initial sites of (A): S distinct point indices of [0, n), uniformly at random (partial
// Fisher-Yates, std::mt19937_64 seeded with `seed`).
std::vector<std::uint32_t> random_points(std::size_t n, std::size_t S, std::uint64_t seed);

// Throws InputError naming the option for values out of range.
void validate_params(const Params& p);
nlohmann::json params_json(const Params& p);

// Convergence statistics of one frame.
struct StepStats {
  std::uint32_t iterations = 0;
  std::uint64_t exchanged = 0;       // points that changed site in (B), all phases
  std::uint64_t pairs_checked = 0;   // site pairs whose points were scanned
  std::uint64_t pairs_pruned = 0;    // pairs skipped by the bounding-sphere criterion
  std::uint64_t pairs_stable = 0;    // pairs skipped by the stability criterion
  std::uint32_t relax_rounds = 0, bad_sites = 0;
  std::string stop_reason;           // "converged", "tolerance", "iterations", "time"
  double energy_initial = 0, energy = 0;
  std::vector<double> energy_history;  // after initialization and after every iteration
  double seconds_init = 0, seconds_exchange = 0, seconds_relax = 0;
  std::uint64_t device_bytes = 0;    // kCuda: peak device memory of (B)
  // kCuda, kHostSlots: the part of seconds_exchange spent in the store (kernels and transfers);
  // the rest is the host's groups, pruning, swap network and bookkeeping.
  double seconds_store = 0;
  // kCuda, kHostSlots: the part of seconds_exchange spent planning the iterations on the host
  // (groups, pruning, swap network, packing the task items).
  double seconds_plan = 0;
  // kCuda: the part of seconds_store inside the exchange kernels (GPU events).
  double seconds_kernel = 0;
  // kCuda, kHostSlots: the steps of the slowest group, summed over the iterations (the kernel's
  // lockstep length: its time is about this many steps of one pair exchange each).
  std::uint64_t lockstep_steps = 0;
  // kCuda, kHostSlots: groups not planned again because their last plan was clean and nothing
  // in them changed since (plan_cache.h), summed over the iterations.
  std::uint64_t plans_reused = 0;
  nlohmann::json to_json() const;
};

struct StepResult {
  std::vector<double> sites;              // S * dim, wrapped into periodic boxes
  std::vector<std::uint32_t> capacity;    // points per site
  std::vector<std::uint32_t> assignment;  // site of every point
  StepStats stats;
};

// Whether (B) can run on the GPU for `dim`-D points with capacities `cap` and groups of
// `group_size`: a CUDA build, a usable device, and the c_max slots per site with the candidate
// scratch fit in 90% of its free memory. `why`: the device name, or why not. Never throws.
bool cuda_usable(int dim, const Capacity& cap, int group_size, std::string* why);

// Reduces the frames of one particle set in order; keeps the assignment between frames.
class Solver {
 public:
  Solver(const Particles& particles, const Params& params);
  ~Solver();
  Capacity capacity() const;
  StepResult step(std::size_t frame);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace hpv::lccvd
