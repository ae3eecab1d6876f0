// The CUDA side of VDI generation and rendering, behind a plain C++ interface (no CUDA types,
// only lib/core and lib/vdi per-ray headers), so that the host driver vdi_gpu_cuda.cpp is
// ordinary C++.
//
// Generation runs generate_supersegments<float> (lib/core/supersegments.h) per pixel, the
// function the OpenMP driver calls, in two passes: the count pass stores each pixel's list
// length, the host scans the counts into offsets, and the fill pass recomputes the rays and
// writes each list at its offset. Both passes run the same deterministic code, so the fill pass
// writes exactly the counted number of supersegments. Rendering runs march_vdi_ray<float>
// (lib/vdi/vdi_march.h) per pixel of the new camera, or splats the frustums (vdi_splat).
//
// The TF table is copied into shared memory per block as in raycast_kernel.cu. Every CUDA call
// is checked; failures throw hpv::Error naming file:line and the call. Buffers are
// gpu::DeviceBuffer (raycast_kernel.h).
#pragma once
#include <cstddef>
#include <cstdint>

#include "core/camera.h"
#include "core/macrocell.h"
#include "core/raycast.h"
#include "core/sampler.h"
#include "core/supersegments.h"
#include "core/transfer_function.h"
#include "vdi/vdi_march.h"

namespace hpv::gpu {

struct VdiGenResult {
  std::uint64_t samples = 0, shaded = 0;  // of this pass
  double seconds = 0;                     // kernel time between two cudaEvents
};

struct VdiRenderResult {
  std::uint64_t cells = 0, composited = 0;
  double seconds = 0;
};

// Pointers in the views (volume, TF table, macrocell flags) and the outputs are device memory;
// `counters` is kCounterBytes (raycast_kernel.h) of device memory. Synchronous.
// mc non-null: skip samples in transparent macrocells (mc->opaque on the device).
template <class T>
VdiGenResult vdi_count(const VolumeView<T, float>& view, const TFLutView& tf, const RayGen<float>& rg,
                       const RayParams& p, const SupersegmentParams& sp, const MacrocellView* mc,
                       std::uint32_t* counts, void* counters);

template <class T>
VdiGenResult vdi_fill(const VolumeView<T, float>& view, const TFLutView& tf, const RayGen<float>& rg,
                      const RayParams& p, const SupersegmentParams& sp, const MacrocellView* mc,
                      const std::uint64_t* offsets, Supersegment* segs, void* counters);

// Renders rg.width x rg.height RGBA float pixels (row 0 on top) into out_rgba.
VdiRenderResult vdi_render(const VdiView<float>& vdi, const RayGen<float>& rg, const RayParams& p, float* out_rgba,
                           void* counters);

struct VdiSplatResult {
  std::uint64_t bin_entries = 0, clip_tests = 0, fragments = 0, composited = 0;
  double seconds = 0;  // binning, both tile passes and the scans between them (two cudaEvents)
};

// The frustum splat (vdi_splat_kernel.cu): same output as vdi_render. vdi's pointers are device
// memory holding `pixels` lists and `nsegs` supersegments; the geometry runs in SplatReal
// (double, see vdi_splat.h) from the generating camera `gen` and the new one `rg`; min_z as
// frustum_footprint's.
VdiSplatResult vdi_splat(const VdiView<float>& vdi, std::size_t pixels, std::size_t nsegs, const RayGen<double>& gen,
                         const RayGen<double>& rg, const RayParams& p, double min_z, float* out_rgba);

}  // namespace hpv::gpu
