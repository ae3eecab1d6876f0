// The CUDA side of the distributed renderer's jobs, behind a plain C++ interface: one thread per
// pixel of a job's rectangle runs integrate_ray_brick<R> (lib/distributed/brick_raycast.h), the
// function the CPU twin render_brick_cpu runs, with the brick in device memory.
#pragma once
#include <cstdint>
#include <string>

#include "core/camera.h"
#include "core/raycast.h"
#include "core/transfer_function.h"
#include "distributed/brick_grid.h"
#include "distributed/brick_volume.h"
#include "distributed/pixel_rect.h"

namespace hpv::gpu {

// Makes GPU (index mod the host's GPU count) current for this process and returns its name;
// throws Error if the host has none.
std::string select_device(int index);

struct BrickJobResult {
  std::uint64_t samples = 0, shaded = 0;
  double seconds = 0;  // the kernel, between two cudaEvents
};

// Renders rect into out_rgba (4 floats a pixel) and out_first (one int32 a pixel), rows of rect,
// all device pointers, as are view.data and the TF's table or points; counters: kCounterBytes of
// device memory (raycast_kernel.h). Synchronous.
template <class T, class R, class TF>
BrickJobResult render_brick_job(const BrickView<T, R>& view, const TF& tf, const RayGen<R>& rg, const RayParams& p,
                                const BrickOwnership<R>& own, Vec3<R> bmin, Vec3<R> bmax, PixelRect rect,
                                float* out_rgba, std::int32_t* out_first, void* counters);

}  // namespace hpv::gpu
