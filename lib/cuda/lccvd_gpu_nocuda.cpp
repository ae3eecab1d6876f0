// Replaces lccvd_gpu_cuda.cpp in builds without CUDA: a GPU request is a clear error, and
// --device auto takes the CPU.
#include "core/error.h"
#include "lccvd/diagram.h"

namespace hpv::lccvd {

bool cuda_usable(int, const Capacity&, int, std::string* why) {
  if (why) *why = "this build has no CUDA support (configure with -DHPV_CUDA=ON)";
  return false;
}

template <int D>
void exchange_gpu(Diagram<D>&, const Params&, StepStats*) {
  throw InputError("--device cuda: this build has no CUDA support (configure with -DHPV_CUDA=ON)");
}

template void exchange_gpu<2>(Diagram<2>&, const Params&, StepStats*);
template void exchange_gpu<3>(Diagram<3>&, const Params&, StepStats*);

}  // namespace hpv::lccvd
