// The VDI rendering kernel: one thread per pixel of the new camera, each calling march_vdi_ray,
// the per-ray code of the OpenMP driver (generation is in vdi_gen_kernel.cu). Launch shape as in
// raycast_kernel.cu (16x8 blocks: a warp covers 16x2 neighbouring pixels).
#include "cuda/vdi_kernel.h"

#include <cuda_runtime.h>

#include "cuda/kernel_common.cuh"
#include "cuda/raycast_kernel.h"

namespace hpv::gpu {

namespace {

constexpr int kBlockX = 16, kBlockY = 8;

__global__ void __launch_bounds__(kBlockX * kBlockY)
    vdi_render_kernel(const VdiView<MarchReal> vdi, const RayGen<MarchReal> rg, const RayParams p, float4* __restrict__ out,
                      unsigned long long* __restrict__ counters) {
  const int2 px = thread_pixel();
  const int x = px.x, y = px.y;
  VdiRayStats st;
  if (x < rg.width && y < rg.height) {
    Vec3<MarchReal> o, d;
    rg.ray(x, y, &o, &d);
    const Vec4<MarchReal> c = march_vdi_ray<MarchReal>(vdi, o, d, p, &st);
    out[std::size_t(y) * std::size_t(rg.width) + std::size_t(x)] = make_float4(float(c.x), float(c.y), float(c.z), float(c.w));
  }
  add_counters(st.cells, st.composited, counters);
  add_counters(st.steps, 0, counters + 2);
}

dim3 grid_for(int width, int height) {
  return dim3(unsigned((width + kBlockX - 1) / kBlockX), unsigned((height + kBlockY - 1) / kBlockY));
}

}  // namespace

VdiRenderResult vdi_render(const VdiView<MarchReal>& vdi, const RayGen<MarchReal>& rg, const RayParams& p, float* out_rgba,
                           void* counters) {
  VdiRenderResult r;
  // Loads the module first (lazy loading), so that the events time the kernel alone, as the
  // generation and raycast launches do (the first H100 run timed 1.15 ms for a 0-degree render,
  // as long as a raycast of the volume, with module loading inside the timed interval).
  cudaFuncAttributes attr;
  HPV_CUDA_CHECK(cudaFuncGetAttributes(&attr, vdi_render_kernel));
  HPV_CUDA_CHECK(cudaMemset(counters, 0, kCounterBytes));
  r.seconds = seconds_between_events([&] {
    vdi_render_kernel<<<grid_for(rg.width, rg.height), dim3(kBlockX, kBlockY)>>>(
        vdi, rg, p, reinterpret_cast<float4*>(out_rgba), static_cast<unsigned long long*>(counters));
  });
  std::uint64_t c[4] = {0, 0, 0, 0};
  read_counters(counters, c);
  r.steps = c[2];
  r.cells = c[0];
  r.composited = c[1];
  return r;
}

}  // namespace hpv::gpu
