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

// Brick b's fragment over rect (OpenMP over rows). The CPU twin of the CUDA brick kernel.
Fragment render_brick_cpu(const AnyBrick& b, const BrickGrid& bg, const VolumeMapping& m, const TransferFunction& tf,
                          const Camera& cam, const RenderOptions& o, const PixelRect& rect, JobStats* stats = nullptr);

// Cuts v into `bricks` bricks, renders each over its footprint and composites them.
Image render_bricks_local(const AnyVolume& v, const TransferFunction& tf, const Camera& cam, const RenderOptions& o,
                          int bricks);

}  // namespace hpv
