// VDI kernels: one thread per pixel, each calling the per-ray code of the OpenMP drivers
// (generate_supersegments, march_vdi_ray). Launch shape and the shared-memory TF table follow
// raycast_kernel.cu (16x8 blocks: a warp covers 16x2 neighbouring pixels whose rays read
// neighbouring voxels).
#include "cuda/vdi_kernel.h"
#include "cuda/cuda_check.cuh"

#include <cuda_runtime.h>

#include <cstring>
#include <string>

#include "core/error.h"
#include "cuda/raycast_kernel.h"

namespace hpv::gpu {

namespace {

constexpr int kBlockX = 16, kBlockY = 8;

using Event = CudaEvent;

// Count pass: only the list length.
struct CountSink {
  std::uint32_t n = 0;
  HPV_HD void emit(const Supersegment&) { ++n; }
};

// Fill pass: the list at its offset.
struct FillSink {
  Supersegment* out;
  std::uint32_t n = 0;
  HPV_HD void emit(const Supersegment& s) { out[n++] = s; }
};

// Copies the TF table (cudaMalloc'ed, 16-byte aligned) into shared memory.
__device__ TFLutView lut_to_shared(const TFLutView& tf, float4* s_lut) {
  const int tid = threadIdx.y * blockDim.x + threadIdx.x, nthreads = blockDim.x * blockDim.y;
  const float4* src = reinterpret_cast<const float4*>(tf.lut);
  for (int i = tid; i < tf.n; i += nthreads) s_lut[i] = __ldg(src + i);
  TFLutView out = tf;
  out.lut = reinterpret_cast<const Vec4f*>(s_lut);
  return out;
}

// Sums two counters over the warp and adds them with one atomic per warp.
__device__ void add_counters(unsigned long long a, unsigned long long b, unsigned long long* counters) {
  for (int off = 16; off > 0; off >>= 1) {
    a += __shfl_down_sync(0xffffffffu, a, off);
    b += __shfl_down_sync(0xffffffffu, b, off);
  }
  if (((threadIdx.y * blockDim.x + threadIdx.x) & 31) == 0) {
    if (a) atomicAdd(&counters[0], a);
    if (b) atomicAdd(&counters[1], b);
  }
}

// kShade == p.shading as a compile-time constant (see raycast_kernel.cu).
template <class Vol, bool kFill, bool kShade>
__global__ void __launch_bounds__(kBlockX * kBlockY)
    vdi_gen_kernel(const Vol view, const TFLutView tf_in, const RayGen<float> rg, const RayParams p_in,
                   const SupersegmentParams sp, const MacrocellView mc, const bool use_mc,
                   std::uint32_t* __restrict__ counts, const std::uint64_t* __restrict__ offsets,
                   Supersegment* __restrict__ segs, unsigned long long* __restrict__ counters) {
  extern __shared__ float4 s_lut[];
  const TFLutView tf = lut_to_shared(tf_in, s_lut);
  __syncthreads();
  const int x = blockIdx.x * blockDim.x + threadIdx.x;
  const int y = blockIdx.y * blockDim.y + threadIdx.y;
  RayParams p = p_in;
  p.shading = kShade;
  RayStats rs;
  if (x < rg.width && y < rg.height) {
    const std::size_t idx = std::size_t(y) * std::size_t(rg.width) + std::size_t(x);
    Vec3f o, d;
    rg.ray(x, y, &o, &d);
    const MacrocellView* m = use_mc ? &mc : nullptr;
    if constexpr (kFill) {
      FillSink sink{segs + offsets[idx]};
      generate_supersegments<float>(view, tf, m, o, d, p, sp, sink, &rs);
    } else {
      CountSink sink;
      generate_supersegments<float>(view, tf, m, o, d, p, sp, sink, &rs);
      counts[idx] = sink.n;
    }
  }
  add_counters(rs.samples, rs.shaded, counters);
}

__global__ void __launch_bounds__(kBlockX * kBlockY)
    vdi_render_kernel(const VdiView<float> vdi, const RayGen<float> rg, const RayParams p, float4* __restrict__ out,
                      unsigned long long* __restrict__ counters) {
  const int x = blockIdx.x * blockDim.x + threadIdx.x;
  const int y = blockIdx.y * blockDim.y + threadIdx.y;
  VdiRayStats st;
  if (x < rg.width && y < rg.height) {
    Vec3f o, d;
    rg.ray(x, y, &o, &d);
    const Vec4f c = march_vdi_ray<float>(vdi, o, d, p, &st);
    out[std::size_t(y) * std::size_t(rg.width) + std::size_t(x)] = make_float4(c.x, c.y, c.z, c.w);
  }
  add_counters(st.cells, st.composited, counters);
}

dim3 grid_for(int width, int height) {
  return dim3(unsigned((width + kBlockX - 1) / kBlockX), unsigned((height + kBlockY - 1) / kBlockY));
}

// Runs launch() between two events; returns the kernel seconds and the two counters.
template <class Launch>
double timed(const Launch& launch, void* counters, std::uint64_t* c0, std::uint64_t* c1) {
  HPV_CUDA_CHECK(cudaMemset(counters, 0, kCounterBytes));
  Event start, stop;
  HPV_CUDA_CHECK(cudaEventRecord(start.e));
  launch();
  HPV_CUDA_CHECK(cudaGetLastError());
  HPV_CUDA_CHECK(cudaEventRecord(stop.e));
  HPV_CUDA_CHECK(cudaEventSynchronize(stop.e));  // reports errors raised while the kernel ran
  float ms = 0;
  HPV_CUDA_CHECK(cudaEventElapsedTime(&ms, start.e, stop.e));
  std::uint64_t c[4] = {0, 0, 0, 0};
  static_assert(sizeof c == kCounterBytes, "counter layout");
  HPV_CUDA_CHECK(cudaMemcpy(c, counters, sizeof c, cudaMemcpyDeviceToHost));
  *c0 = c[0];
  *c1 = c[1];
  return double(ms) * 1e-3;
}

template <class T, bool kFill, bool kShade>
VdiGenResult launch_gen(const VolumeView<T, float>& view, const TFLutView& tf, const RayGen<float>& rg,
                        const RayParams& p, const SupersegmentParams& sp, const MacrocellView* mc,
                        std::uint32_t* counts, const std::uint64_t* offsets, Supersegment* segs, void* counters) {
  auto kernel = vdi_gen_kernel<VolumeView<T, float>, kFill, kShade>;
  const std::size_t smem = std::size_t(tf.n) * sizeof(float4);
  int dev = 0, max_optin = 0;
  HPV_CUDA_CHECK(cudaGetDevice(&dev));
  HPV_CUDA_CHECK(cudaDeviceGetAttribute(&max_optin, cudaDevAttrMaxSharedMemoryPerBlockOptin, dev));
  if (smem > std::size_t(max_optin))
    throw Error("CUDA: the " + std::to_string(smem) + "-byte TF table does not fit in shared memory (" +
                std::to_string(max_optin) + " bytes per block)");
  // Also loads the module (lazy loading), so that the events time the kernel alone.
  HPV_CUDA_CHECK(cudaFuncSetAttribute(kernel, cudaFuncAttributeMaxDynamicSharedMemorySize, int(smem)));
  const MacrocellView mcv = mc ? *mc : MacrocellView();
  const bool use_mc = mc != nullptr;
  VdiGenResult r;
  r.seconds = timed(
      [&] {
        kernel<<<grid_for(rg.width, rg.height), dim3(kBlockX, kBlockY), smem>>>(
            view, tf, rg, p, sp, mcv, use_mc, counts, offsets, segs, static_cast<unsigned long long*>(counters));
      },
      counters, &r.samples, &r.shaded);
  return r;
}

template <class T, bool kFill>
VdiGenResult gen(const VolumeView<T, float>& view, const TFLutView& tf, const RayGen<float>& rg, const RayParams& p,
                 const SupersegmentParams& sp, const MacrocellView* mc, std::uint32_t* counts,
                 const std::uint64_t* offsets, Supersegment* segs, void* counters) {
  return p.shading ? launch_gen<T, kFill, true>(view, tf, rg, p, sp, mc, counts, offsets, segs, counters)
                   : launch_gen<T, kFill, false>(view, tf, rg, p, sp, mc, counts, offsets, segs, counters);
}

}  // namespace

template <class T>
VdiGenResult vdi_count(const VolumeView<T, float>& view, const TFLutView& tf, const RayGen<float>& rg,
                       const RayParams& p, const SupersegmentParams& sp, const MacrocellView* mc,
                       std::uint32_t* counts, void* counters) {
  return gen<T, false>(view, tf, rg, p, sp, mc, counts, nullptr, nullptr, counters);
}

template <class T>
VdiGenResult vdi_fill(const VolumeView<T, float>& view, const TFLutView& tf, const RayGen<float>& rg,
                      const RayParams& p, const SupersegmentParams& sp, const MacrocellView* mc,
                      const std::uint64_t* offsets, Supersegment* segs, void* counters) {
  return gen<T, true>(view, tf, rg, p, sp, mc, nullptr, offsets, segs, counters);
}

VdiRenderResult vdi_render(const VdiView<float>& vdi, const RayGen<float>& rg, const RayParams& p, float* out_rgba,
                           void* counters) {
  VdiRenderResult r;
  // Loads the module first (lazy loading), so that the events time the kernel alone, as the
  // generation and raycast launches do (the first H100 run timed 1.15 ms for a 0-degree render,
  // as long as a raycast of the volume, with module loading inside the timed interval).
  cudaFuncAttributes attr;
  HPV_CUDA_CHECK(cudaFuncGetAttributes(&attr, vdi_render_kernel));
  r.seconds = timed(
      [&] {
        vdi_render_kernel<<<grid_for(rg.width, rg.height), dim3(kBlockX, kBlockY)>>>(
            vdi, rg, p, reinterpret_cast<float4*>(out_rgba), static_cast<unsigned long long*>(counters));
      },
      counters, &r.cells, &r.composited);
  return r;
}

#define HPV_VDI_INSTANTIATE(T)                                                                                 \
  template VdiGenResult vdi_count<T>(const VolumeView<T, float>&, const TFLutView&, const RayGen<float>&,      \
                                     const RayParams&, const SupersegmentParams&, const MacrocellView*,        \
                                     std::uint32_t*, void*);                                                   \
  template VdiGenResult vdi_fill<T>(const VolumeView<T, float>&, const TFLutView&, const RayGen<float>&,       \
                                    const RayParams&, const SupersegmentParams&, const MacrocellView*,         \
                                    const std::uint64_t*, Supersegment*, void*);
HPV_VDI_INSTANTIATE(std::uint8_t)
HPV_VDI_INSTANTIATE(std::uint16_t)
HPV_VDI_INSTANTIATE(float)
#undef HPV_VDI_INSTANTIATE

}  // namespace hpv::gpu
