// Replaces vdi_gpu_cuda.cpp in builds without CUDA: a GPU request is a clear error.
#include "core/error.h"
#include "vdi/vdi.h"

namespace hpv {

Vdi generate_vdi_gpu(const AnyVolume&, const TransferFunction&, const Camera&, const RenderOptions&, const VdiOptions&,
                     VdiStats*) {
  throw InputError("--device cuda: this build has no CUDA support (configure with -DHPV_CUDA=ON)");
}

Image render_vdi_gpu(const Vdi&, const Camera&, const RenderOptions&, VdiRenderStats*) {
  throw InputError("--device cuda: this build has no CUDA support (configure with -DHPV_CUDA=ON)");
}

Image render_vdi_splat_gpu(const Vdi&, const Camera&, const RenderOptions&, VdiRenderStats*) {
  throw InputError("--device cuda: this build has no CUDA support (configure with -DHPV_CUDA=ON)");
}

}  // namespace hpv
