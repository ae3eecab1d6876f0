// The CUDA side of VDI generation and rendering, behind a plain C++ interface (no CUDA types,
// only lib/core and lib/vdi per-ray headers and raycast_kernel.h's launch shape), so that the
// host driver vdi_gpu_cuda.cpp is ordinary C++.
//
// Generation (vdi_gen_kernel.cu) runs generate_supersegments<float> (lib/core/supersegments.h)
// per pixel, the function the OpenMP driver calls, once: each ray writes its supersegments into
// a per-pixel budget of slots, a device scan of the counts gives the offsets, the slots are
// packed into list order, and only the rays whose lists outgrew the budget run again, writing
// at their offsets (the same deterministic code, so the same supersegments). Rendering
// (vdi_kernel.cu) runs march_vdi_ray<MarchReal> (lib/vdi/vdi_march.h) per pixel of the new camera, or
// splats the frustums (vdi_splat_kernel.cu).
//
// The TF table is copied into shared memory per block as in raycast_kernel.cu. Every CUDA call
// is checked; failures throw hpv::Error naming file:line and the call. Buffers are
// gpu::DeviceBuffer (raycast_kernel.h).
#pragma once
#include <cstddef>
#include <cstdint>
#include <functional>

#include "core/camera.h"
#include "core/macrocell.h"
#include "core/raycast.h"
#include "core/sampler.h"
#include "core/supersegments.h"
#include "core/transfer_function.h"
#include "cuda/raycast_kernel.h"
#include "vdi/vdi_march.h"

namespace hpv::gpu {

struct VdiGenResult {
  std::uint64_t samples = 0, shaded = 0;  // all rays, the re-marched ones included
  std::uint64_t total = 0;                // supersegments
  std::uint64_t overflow_rays = 0;        // rays whose lists outgrew the budget (marched twice)
  double seconds = 0;                     // from the first launch to the last kernel's end (events)
  double seconds_march = 0;               // of which the budget pass (the raycast with supersegments)
};

// Device buffers of one generation, allocated by the caller: counts, wide and offsets hold one
// entry per pixel, slots budget x pixels supersegments, overflow 1 + pixels entries, summary 2, scan_temp
// vdi_scan_temp_bytes(pixels) bytes, counters kCounterBytes.
struct VdiGenBuffers {
  std::uint32_t budget = 1;
  std::uint32_t* counts = nullptr;
  std::uint64_t* wide = nullptr;
  std::uint64_t* offsets = nullptr;
  Supersegment* slots = nullptr;
  std::uint32_t* overflow = nullptr;
  std::uint64_t* summary = nullptr;  // 2 entries
  void* scan_temp = nullptr;
  std::size_t scan_temp_bytes = 0;
  void* counters = nullptr;
};

// Device memory for the given number of supersegments (the lists' total, known only after the
// scan), owned by the caller: preallocated storage if it is large enough, else a new allocation.
using SegmentStorage = std::function<Supersegment*(std::size_t count)>;

struct VdiRenderResult {
  std::uint64_t steps = 0, cells = 0, composited = 0;
  double seconds = 0;
};

// Pointers in the views (volume, TF table, macrocell flags) and the outputs are device memory;
// `counters` is kCounterBytes (raycast_kernel.h) of device memory. Synchronous.
// mc non-null: skip samples in transparent macrocells (mc->opaque on the device).
// Supersegment slots per pixel for the one-pass generation: `requested` (0: 64), at most the
// --max-supersegments cap (no list can outgrow it), within 2 GiB and a quarter of the free
// device memory. Longer lists are re-marched.
std::uint32_t vdi_budget(std::size_t pixels, const SupersegmentParams& sp, int requested);
std::size_t vdi_scan_temp_bytes(std::size_t pixels);

template <class T>
VdiGenResult vdi_generate(const VolumeView<T, float>& view, const TFLutView& tf, const RayGen<float>& rg,
                          const RayParams& p, const SupersegmentParams& sp, const MacrocellView* mc,
                          const VdiGenBuffers& buffers, const SegmentStorage& storage, const LaunchConfig& cfg);

// Renders rg.width x rg.height RGBA float pixels (row 0 on top) into out_rgba.
VdiRenderResult vdi_render(const VdiView<MarchReal>& vdi, const RayGen<MarchReal>& rg, const RayParams& p, float* out_rgba,
                           void* counters);

struct VdiSplatResult {
  std::uint64_t bin_entries = 0, clip_tests = 0, fragments = 0, composited = 0;
  double seconds = 0;  // binning, both tile passes and the scans between them (two cudaEvents)
};

// The frustum splat (vdi_splat_kernel.cu): same output as vdi_render. vdi's pointers are device
// memory holding `pixels` lists and `nsegs` supersegments; the geometry runs in SplatReal
// (double, see vdi_splat.h) from the generating camera `gen` and the new one `rg`; min_z as
// frustum_footprint's.
VdiSplatResult vdi_splat(const VdiView<MarchReal>& vdi, std::size_t pixels, std::size_t nsegs, const RayGen<double>& gen,
                         const RayGen<double>& rg, const RayParams& p, double min_z, float* out_rgba);

}  // namespace hpv::gpu
