// A rank's bricks on its GPU (uploaded once; each job then costs one kernel and the fragment's
// download): the CUDA twin of render_brick_cpu.
#pragma once
#include <map>
#include <memory>
#include <string>

#include "distributed/brick_render.h"

namespace hpv {

class GpuBrickRenderer {
 public:
  // Selects CUDA device `device` (ranks of a host take their GPUs in turn), uploads the bricks
  // and the TF. Throws Error (no GPU, out of device memory) or InputError (build without CUDA).
  GpuBrickRenderer(const std::map<int, AnyBrick>& bricks, const VolumeMapping& m, const TransferFunction& tf,
                   const RenderOptions& o, int device);
  ~GpuBrickRenderer();
  GpuBrickRenderer(const GpuBrickRenderer&) = delete;
  GpuBrickRenderer& operator=(const GpuBrickRenderer&) = delete;

  Fragment render(int brick, const BrickGrid& bg, const Camera& cam, const PixelRect& rect, JobStats* stats = nullptr);
  const std::string& device_name() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hpv
