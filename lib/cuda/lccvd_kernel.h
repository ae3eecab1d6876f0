// The CUDA side of the lccvd exchange (B), behind the plain C++ SlotStore interface
// (lib/lccvd/slot_store.h), so that the host driver lccvd_gpu_cuda.cpp is ordinary C++.
//
// The kernels run the phases of the host SlotStore's per-site and per-item code
// (lib/lccvd/slot_arrays.h) with the loops over a site's points across a warp:
// refresh_slot_site one warp per site, and run_task with one site group per block and one task
// item per warp (32 warps, 1024 threads), a __syncthreads() between the steps of the group (the
// thesis's lockstep; no site is in two items of a step). Lane 0 of an item's warp runs the
// serial part of the exchange (candidate heaps, swaps, moves). Reductions use the butterfly of
// lane_tree_sum, so the kernels give the host twin's bits. Candidate scratch: 2 * c_max per item,
// in global memory.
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
