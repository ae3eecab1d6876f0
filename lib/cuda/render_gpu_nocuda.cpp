// Replaces render_gpu_cuda.cpp in builds without CUDA: a GPU request is a clear error.
#include "core/error.h"
#include "render/render.h"

namespace hpv {

bool gpu_available(std::string* why) {
  if (why) *why = "this build has no CUDA support (configure with -DHPV_CUDA=ON and nvcc installed)";
  return false;
}

Image render_gpu(const AnyVolume&, const TransferFunction&, const Camera&, const RenderOptions&, RenderStats*) {
  throw InputError("--device cuda: this build has no CUDA support (configure with -DHPV_CUDA=ON)");
}

}  // namespace hpv

namespace hpv {
Image render_leap_gpu(const LeapVolume&, const TransferFunction&, const Camera&, const RenderOptions&, RenderStats*) {
  throw InputError("--device cuda: this build has no CUDA support (configure with -DHPV_CUDA=ON)");
}
}  // namespace hpv
