// Rendering one job (a brick's fragment over a pixel rectangle) on the CPU, and the whole
// sort-last pipeline in one process (every brick, then compositing): what the distributed
// renderer computes, without MPI, for tests and for P = 1.
#pragma once
#include <cstdint>

#include "core/camera.h"
#include "core/transfer_function.h"
#include "distributed/brick_volume.h"
#include "distributed/fragments.h"
#include "render/render_setup.h"

namespace hpv {

struct JobStats {
  std::uint64_t samples = 0, shaded = 0;
};

// The ghost width the options need: 2 with shading (central differences), else 1.
int ghost_for(const RenderOptions& o);

struct BrickJob {
  const AnyBrick* brick;
  PixelRect rect;
};

// Every job's fragment, rendered in one OpenMP region: the rows of all jobs in one dynamic
// queue, so that no thread waits at the end of each job. seconds (if given): each job's share
// of the wall time, in proportion to the thread time its rows took (they add up to the wall
// time). The bricks must share one voxel type. The CPU twin of the CUDA brick kernel.
std::vector<Fragment> render_bricks_cpu(const std::vector<BrickJob>& jobs, const BrickGrid& bg, const VolumeMapping& m,
                                        const TransferFunction& tf, const Camera& cam, const RenderOptions& o,
                                        std::vector<double>* seconds = nullptr, JobStats* stats = nullptr);

// Brick b's fragment over rect: render_bricks_cpu with one job.
Fragment render_brick_cpu(const AnyBrick& b, const BrickGrid& bg, const VolumeMapping& m, const TransferFunction& tf,
                          const Camera& cam, const RenderOptions& o, const PixelRect& rect, JobStats* stats = nullptr);

// Cuts v into `bricks` bricks, renders each over its footprint and composites them.
Image render_bricks_local(const AnyVolume& v, const TransferFunction& tf, const Camera& cam, const RenderOptions& o,
                          int bricks);

}  // namespace hpv
