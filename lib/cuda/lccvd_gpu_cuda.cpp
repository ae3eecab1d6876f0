// The CUDA lccvd exchange (CUDA builds only; lccvd_gpu_nocuda.cpp replaces it otherwise): the
// slot-array exchange (lib/lccvd/exchange_slots.h) with its SlotStore on the GPU
// (lccvd_kernel.cu).
#include <string>

#include "core/error.h"
#include "cuda/lccvd_kernel.h"
#include "lccvd/exchange_slots.h"
#include "render/render.h"

namespace hpv::lccvd {

namespace {

// Device bytes of the slot arrays and of the scratch for the most groups site_groups can make
// (median-split leaves hold at least group_size / 2 sites).
std::uint64_t device_bytes_needed(std::size_t sites, std::uint32_t cmax, int dim, int group_size) {
  const std::size_t groups = 2 * sites / std::size_t(group_size) + 1;
  return slot_array_bytes(sites, cmax, dim) + scratch_bytes(groups, cmax);
}

}  // namespace

bool cuda_usable(int dim, const Capacity& cap, int group_size, std::string* why) {
  std::string info;
  if (!gpu_available(&info)) {
    if (why) *why = info;
    return false;
  }
  try {
    std::uint64_t free_b = 0, total_b = 0;
    gpu::device_memory(&free_b, &total_b);
    const std::uint64_t need = device_bytes_needed(cap.sites, cap.cmax, dim, group_size);
    if (need > free_b - free_b / 10) {
      if (why)
        *why = "the " + std::to_string(cap.sites) + " x " + std::to_string(cap.cmax) + " point slots need " +
               std::to_string(need >> 20) + " MiB, " + std::to_string(free_b >> 20) + " MiB free on " + info;
      return false;
    }
  } catch (const std::exception& e) {
    if (why) *why = e.what();
    return false;
  }
  if (why) *why = info;
  return true;
}

template <int D>
void exchange_gpu(Diagram<D>& g, const Params& p, StepStats* st) {
  std::string why;
  if (!gpu_available(&why)) throw Error("--device cuda: " + why);
  auto store = gpu::make_lccvd_store<D>(std::uint32_t(g.sites()), g.cmax, g.cmin, g.cmax, g.geo);
  exchange_slots(g, p, st, *store);
}

template void exchange_gpu<2>(Diagram<2>&, const Params&, StepStats*);
template void exchange_gpu<3>(Diagram<3>&, const Params&, StepStats*);

}  // namespace hpv::lccvd
