// The CUDA side of the lccvd exchange (B), behind the plain C++ SlotStore interface
// (lib/lccvd/slot_store.h), so that the host driver lccvd_gpu_cuda.cpp is ordinary C++.
//
// The kernels run exactly the per-site and per-item code of the host SlotStore
// (lib/lccvd/slot_arrays.h): refresh_slot_site one thread per site, and run_task with one site
// group per warp (four per block of 128 threads, the thesis's block size), one task item per
// lane, a __syncwarp() between the steps of the group (the thesis's lockstep; no site is in two
// items of a step). Candidate scratch: 2 * c_max per lane, in global memory.
//
// Every CUDA call is checked; failures throw hpv::Error naming file:line and the call. Buffers
// are gpu::DeviceBuffer (raycast_kernel.h): plain cudaMalloc, no managed memory.
#pragma once
#include <cstdint>
#include <memory>

#include "lccvd/slot_store.h"

namespace hpv::gpu {

// Allocates the slot arrays of `sites` sites with c_max = cap slots each on the current device.
template <int D>
std::unique_ptr<lccvd::SlotStore<D>> make_lccvd_store(std::uint32_t sites, std::uint32_t cap, std::uint32_t cmin,
                                                      std::uint32_t cmax, const lccvd::Geometry& geo);

// Free and total memory of the current device (cudaMemGetInfo).
void device_memory(std::uint64_t* free_bytes, std::uint64_t* total_bytes);

}  // namespace hpv::gpu
