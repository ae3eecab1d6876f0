// The distributed renderer (thesis Sec. 7.2) over MPI: every rank runs render_distributed with
// the same options. The volume is cut into bricks that the ranks hold redundantly; per frame
// every rank predicts the jobs' costs from the previous frame's timings, splits and schedules
// them identically (no schedule is sent), renders its jobs, and the fragments are composited
// sort-last by direct send; rank 0 writes the frame.
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/transfer_function.h"
#include "io/volume_io.h"
#include "render/render_setup.h"

namespace hpv {

struct DistributedOptions {
  std::string input;              // volume path or synthetic:...
  ReaderOptions reader;
  TransferFunction tf;
  RenderOptions render;           // step, ert, shading, device, threads, ...
  // The frames' cameras for the volume's grid (every rank calls it with the same grid).
  std::function<std::vector<Camera>(const Grid&)> cameras;
  int bricks = 0;                 // 0: auto
  int redundancy = 0;             // 0: auto (fill the memory budgets); K: each brick on K ranks
  bool split = true;              // --no-split clears it
  double split_share = 0.5;       // --split-share: split jobs above this share of a rank's fair share
  bool clustered = false;         // --clustered: bricks of a rank concentrated (Table 7.2's BC)
  std::uint64_t brick_memory = 0; // bytes per rank for bricks; 0: auto
  std::vector<double> speed;      // --simulate-speed: per rank, a rank at s takes 1/s as long
  std::uint64_t seed = 1;
  std::string output;             // frame image path, %d / %0Nd for the frame number
  std::string stats_path;         // rank 0 writes per-frame statistics here (JSON)
  nlohmann::json parameters;      // the tool's parameters, recorded in the stats
  std::function<std::uint64_t()> peak_rss;  // this process's peak RSS
  bool quiet = false;
};

// Initializes MPI if needed (and finalizes it when done), runs the frames and returns 0, or
// throws: InputError/Error for a failure of this rank's own, CollectiveError (collective.h)
// when any rank failed a step (rank 0's message names the failing ranks).
int render_distributed(const DistributedOptions& o);

// Rank count default for --bricks: the smallest k^3 that gives every rank at least 4 bricks
// (enough for splitting and redundancy to work with, few enough to keep compositing cheap).
int default_brick_count(int ranks);

// Frame path for frame `index`: the first %d or %0Nd of pattern replaced by the number; a pattern
// without one is used as is for a single frame, and refused for several (InputError).
std::string frame_path(const std::string& pattern, int index, int frames);

}  // namespace hpv
