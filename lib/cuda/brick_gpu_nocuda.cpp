// Replaces brick_gpu_cuda.cpp in builds without CUDA: --device cuda is a clear error.
#include "core/error.h"
#include "distributed/brick_gpu.h"

namespace hpv {

struct GpuBrickRenderer::Impl {
  std::string name;
};

GpuBrickRenderer::GpuBrickRenderer(const std::map<int, AnyBrick>&, const VolumeMapping&, const TransferFunction&,
                                   const RenderOptions&, int) {
  throw InputError("--device cuda: this build has no CUDA support (configure with -DHPV_CUDA=ON)");
}
GpuBrickRenderer::~GpuBrickRenderer() = default;
Fragment GpuBrickRenderer::render(int, const BrickGrid&, const Camera&, const PixelRect&, JobStats*) { return {}; }
const std::string& GpuBrickRenderer::device_name() const { return impl_->name; }

}  // namespace hpv
