// VDI generation on the GPU in one raycast: each thread marches its pixel's ray with
// generate_supersegments<float> (lib/core/supersegments.h, the OpenMP driver's per-ray code)
// and writes its supersegments into a budget of B slots of its own; a scan of the per-pixel
// counts gives the offsets, a copy kernel packs the slots into row-major list order, and only the
// rays whose lists outgrew the budget are marched a second time, writing straight to their offsets.
//
// Why not two passes (count, then fill): each pass is a full raycast with the supersegment
// bookkeeping, so generation cost more than four raycasts on the H100 (5.7 ms against 1.3 ms,
// Marschner-Lobb 512^3 at 512^2). A budget of B slots (24 B each) per pixel costs memory instead
// (B = 64 at 512^2: 400 MB); the re-marched rays are the few with long lists, and the result is
// the same as that of the two passes, bit for bit, whatever B. The budget must cover nearly all
// lists: the re-march is a launch of a few long rays, whose latency is that of a whole ray (H100,
// Marschner-Lobb 512^3, gamma 0.15: 1519 of 262144 rays over a budget of 32 took generation from
// 1.7 to 3.8 ms).
//
// Compiled with FMA contraction (unlike vdi_kernel.cu, whose cell choice needs the CPU's exact
// arithmetic): the Gamma decisions may then differ from the CPU's in the last ulp, which the
// GPU tests bound (counts equal in >= 99 % of the pixels, images within RMSE 1e-4).
#include <cub/device/device_scan.cuh>
#include <cuda_runtime.h>

#include <algorithm>
#include <string>

#include "core/error.h"
#include "cuda/kernel_common.cuh"
#include "cuda/raycast_kernel.h"
#include "cuda/vdi_kernel.h"

namespace hpv::gpu {

namespace {

// The budget pass takes the raycast's block shape (launch_config_from_env: 16x8 unless
// HPV_CUDA_LAUNCH says otherwise), so that the two are compared at the same shape. 16x8 is the
// fastest for both on the H100: 32x8 and 16x16 (twice the warps per SM under the 64 KiB table)
// were 5-60 % slower for each. The refill pass is a 1D launch over the overflowing rays.
constexpr unsigned kRefillThreads = 128;

// Budget pass: the first `budget` supersegments of the pixel go to its slots (slot-major, so
// that the threads of a warp write neighbouring addresses); the count is the full list length.
struct BudgetSink {
  Supersegment* slots;
  std::size_t stride;  // pixels: slot k of pixel idx is slots[k * stride + idx]
  std::uint32_t budget;
  std::uint32_t n = 0;
  HPV_HD void emit(const Supersegment& s) {
    if (n < budget) slots[std::size_t(n) * stride] = s;
    ++n;
  }
};

// Refill pass: the whole list at its final offset.
struct FillSink {
  Supersegment* out;
  std::uint32_t n = 0;
  HPV_HD void emit(const Supersegment& s) { out[n++] = s; }
};

dim3 grid_for(int width, int height, const LaunchConfig& cfg) {
  return dim3(unsigned((width + cfg.block_x - 1) / cfg.block_x), unsigned((height + cfg.block_y - 1) / cfg.block_y));
}

// kShade == p.shading as a compile-time constant (see raycast_kernel.cu).
template <class Vol, bool kShade>
__global__ void __launch_bounds__(kMaxThreadsPerBlock)
    vdi_budget_kernel(const Vol view, const TFLutView tf_in, const RayGen<float> rg, const RayParams p_in,
                      const SupersegmentParams sp, const MacrocellView mc, const bool use_mc, const std::uint32_t budget,
                      std::uint32_t* __restrict__ counts, Supersegment* __restrict__ slots,
                      std::uint32_t* __restrict__ overflow, unsigned long long* __restrict__ counters) {
  extern __shared__ float4 s_lut[];
  const TFLutView tf = lut_to_shared(tf_in, s_lut);
  __syncthreads();
  const int2 px = thread_pixel();
  const int x = px.x, y = px.y;
  const RayParams p = with_shading<kShade>(p_in);
  RayStats rs;
  if (x < rg.width && y < rg.height) {
    const std::size_t pixels = std::size_t(rg.width) * std::size_t(rg.height);
    const std::size_t idx = std::size_t(y) * std::size_t(rg.width) + std::size_t(x);
    Vec3f o, d;
    rg.ray(x, y, &o, &d);
    BudgetSink sink{slots + idx, pixels, budget};
    generate_supersegments<float>(view, tf, use_mc ? &mc : nullptr, o, d, p, sp, sink, &rs);
    counts[idx] = sink.n;
    // overflow[0] counts the pixels listed after it (order does not matter: each is refilled at
    // its own offset).
    if (sink.n > budget) overflow[1 + atomicAdd(&overflow[0], 1u)] = std::uint32_t(idx);
  }
  add_counters(rs.samples, rs.shaded, counters);
}

template <class Vol, bool kShade>
__global__ void __launch_bounds__(kMaxThreadsPerBlock)
    vdi_refill_kernel(const Vol view, const TFLutView tf_in, const RayGen<float> rg, const RayParams p_in,
                      const SupersegmentParams sp, const MacrocellView mc, const bool use_mc,
                      const std::uint32_t* __restrict__ overflow, const std::uint64_t* __restrict__ offsets,
                      Supersegment* __restrict__ segs, unsigned long long* __restrict__ counters) {
  extern __shared__ float4 s_lut[];
  const TFLutView tf = lut_to_shared(tf_in, s_lut);
  __syncthreads();
  const std::uint32_t k = blockIdx.x * (blockDim.x * blockDim.y) + threadIdx.y * blockDim.x + threadIdx.x;
  const RayParams p = with_shading<kShade>(p_in);
  RayStats rs;
  if (k < overflow[0]) {
    const std::uint32_t idx = overflow[1 + k];
    const int x = int(idx % std::uint32_t(rg.width)), y = int(idx / std::uint32_t(rg.width));
    Vec3f o, d;
    rg.ray(x, y, &o, &d);
    FillSink sink{segs + offsets[idx]};
    generate_supersegments<float>(view, tf, use_mc ? &mc : nullptr, o, d, p, sp, sink, &rs);
  }
  add_counters(rs.samples, rs.shaded, counters);
}

__global__ void widen_counts(const std::uint32_t* __restrict__ counts, std::uint64_t* __restrict__ wide,
                             std::size_t n) {
  const std::size_t i = std::size_t(blockIdx.x) * blockDim.x + threadIdx.x;
  if (i < n) wide[i] = counts[i];
}

// summary = {the lists' total, the number of overflowing rays}: one read-back for the host.
__global__ void summarize(const std::uint32_t* __restrict__ counts, const std::uint64_t* __restrict__ offsets,
                          const std::uint32_t* __restrict__ overflow, std::size_t pixels,
                          std::uint64_t* __restrict__ summary) {
  summary[0] = offsets[pixels - 1] + counts[pixels - 1];
  summary[1] = overflow[0];
}

// Packs the slots of every pixel whose list fits its budget to the list's offset. A warp copies
// the lists of its 32 pixels one after another, each as consecutive floats, so that its stores
// are contiguous: one thread per pixel writing its own 24-byte supersegments scattered the
// stores of a warp over 32 lists (ncu: 0.050 ms for 451 761 supersegments, 10.8 MB, on the H100).
// Measured on the H100 (Marschner-Lobb 512^3 at 512^2): generation 1.64-1.70 -> 1.53-1.56 ms at
// gamma 0.15 (1 037 751 supersegments), unchanged at gamma 1, against a 1.22 ms raycast.
// The loops are warp-uniform (the counts come from lane j by shuffle).
constexpr int kSegmentFloats = int(sizeof(Supersegment) / sizeof(float));
static_assert(sizeof(Supersegment) == 6 * sizeof(float), "Supersegment is six floats");

__global__ void pack_slots(const std::uint32_t* __restrict__ counts, const std::uint64_t* __restrict__ offsets,
                           const Supersegment* __restrict__ slots, std::uint32_t budget, std::size_t pixels,
                           Supersegment* __restrict__ segs) {
  const std::size_t first = (std::size_t(blockIdx.x) * blockDim.x + threadIdx.x) / 32 * 32;
  const unsigned lane = threadIdx.x & 31u;
  if (first >= pixels) return;  // whole warps (blockDim.x is a multiple of 32)
  const std::size_t mine = first + lane;
  std::uint32_t n = mine < pixels ? counts[mine] : 0;
  if (n > budget) n = 0;  // refilled by vdi_refill_kernel
  const std::uint64_t off = mine < pixels ? offsets[mine] : 0;
  const float* src = reinterpret_cast<const float*>(slots);
  float* dst = reinterpret_cast<float*>(segs);
  for (unsigned j = 0; j < 32; ++j) {
    const std::uint32_t nj = __shfl_sync(0xffffffffu, n, j);
    const std::uint64_t oj = __shfl_sync(0xffffffffu, off, j);
    const std::size_t idx = first + j;
    for (std::uint32_t f = lane; f < nj * kSegmentFloats; f += 32) {
      const std::uint32_t k = f / kSegmentFloats, c = f - k * kSegmentFloats;
      dst[oj * kSegmentFloats + f] = src[(std::size_t(k) * pixels + idx) * kSegmentFloats + c];
    }
  }
}

template <class K>
void allow_lut_in_shared(K kernel, std::size_t smem) {
  int dev = 0, max_optin = 0;
  HPV_CUDA_CHECK(cudaGetDevice(&dev));
  HPV_CUDA_CHECK(cudaDeviceGetAttribute(&max_optin, cudaDevAttrMaxSharedMemoryPerBlockOptin, dev));
  if (smem > std::size_t(max_optin))
    throw Error("CUDA: the " + std::to_string(smem) + "-byte TF table does not fit in shared memory (" +
                std::to_string(max_optin) + " bytes per block)");
  // Also loads the module (lazy loading), so that the timed launches run the kernel alone.
  HPV_CUDA_CHECK(cudaFuncSetAttribute(kernel, cudaFuncAttributeMaxDynamicSharedMemorySize, int(smem)));
}

template <class T, bool kShade>
VdiGenResult generate_variant(const VolumeView<T, float>& view, const TFLutView& tf, const RayGen<float>& rg,
                              const RayParams& p, const SupersegmentParams& sp, const MacrocellView* mc,
                              const VdiGenBuffers& b, const SegmentStorage& storage, const LaunchConfig& cfg) {
  check_launch(cfg);
  auto budget_k = vdi_budget_kernel<VolumeView<T, float>, kShade>;
  auto refill_k = vdi_refill_kernel<VolumeView<T, float>, kShade>;
  const std::size_t smem = std::size_t(tf.n) * sizeof(float4);
  allow_lut_in_shared(budget_k, smem);
  allow_lut_in_shared(refill_k, smem);
  cudaFuncAttributes attr;
  HPV_CUDA_CHECK(cudaFuncGetAttributes(&attr, widen_counts));
  HPV_CUDA_CHECK(cudaFuncGetAttributes(&attr, pack_slots));
  HPV_CUDA_CHECK(cudaFuncGetAttributes(&attr, summarize));
  const MacrocellView mcv = mc ? *mc : MacrocellView();
  const bool use_mc = mc != nullptr;
  const std::size_t pixels = std::size_t(rg.width) * std::size_t(rg.height);
  auto* counters = static_cast<unsigned long long*>(b.counters);
  HPV_CUDA_CHECK(cudaMemset(b.counters, 0, kCounterBytes));
  HPV_CUDA_CHECK(cudaMemset(b.overflow, 0, sizeof(std::uint32_t)));
  std::size_t scan_bytes = b.scan_temp_bytes;

  VdiGenResult r;
  std::uint32_t n_overflow = 0;
  Supersegment* segs = nullptr;
  CudaEvent started, marched;
  r.seconds = seconds_between_events([&] {
    HPV_CUDA_CHECK(cudaEventRecord(started.e));
    budget_k<<<grid_for(rg.width, rg.height, cfg), dim3(unsigned(cfg.block_x), unsigned(cfg.block_y)), smem>>>(
        view, tf, rg, p, sp, mcv, use_mc, b.budget, b.counts, b.slots, b.overflow, counters);
    HPV_CUDA_CHECK(cudaGetLastError());
    HPV_CUDA_CHECK(cudaEventRecord(marched.e));
    const unsigned lin = 256, lblocks = unsigned((pixels + lin - 1) / lin);
    widen_counts<<<lblocks, lin>>>(b.counts, b.wide, pixels);
    HPV_CUDA_CHECK(cudaGetLastError());
    HPV_CUDA_CHECK(cub::DeviceScan::ExclusiveSum(b.scan_temp, scan_bytes, b.wide, b.offsets, pixels));
    // The list total sizes the output: one read-back of it and of the overflow count, then the
    // storage (preallocated by the caller when the budget's worth fits), then the packing.
    summarize<<<1, 1>>>(b.counts, b.offsets, b.overflow, pixels, b.summary);
    HPV_CUDA_CHECK(cudaGetLastError());
    std::uint64_t summary[2] = {0, 0};
    HPV_CUDA_CHECK(cudaMemcpy(summary, b.summary, sizeof summary, cudaMemcpyDeviceToHost));
    r.total = summary[0];
    n_overflow = std::uint32_t(summary[1]);
    segs = storage(std::size_t(r.total));
    pack_slots<<<lblocks, lin>>>(b.counts, b.offsets, b.slots, b.budget, pixels, segs);
    HPV_CUDA_CHECK(cudaGetLastError());
    if (n_overflow > 0) {
      refill_k<<<unsigned((n_overflow + kRefillThreads - 1) / kRefillThreads), kRefillThreads, smem>>>(
          view, tf, rg, p, sp, mcv, use_mc, b.overflow, b.offsets, segs, counters);
    }
  });
  float march_ms = 0;
  HPV_CUDA_CHECK(cudaEventElapsedTime(&march_ms, started.e, marched.e));
  r.seconds_march = double(march_ms) * 1e-3;
  std::uint64_t c[4] = {0, 0, 0, 0};
  read_counters(b.counters, c);
  r.samples = c[0];
  r.shaded = c[1];
  r.overflow_rays = n_overflow;
  return r;
}

}  // namespace

std::uint32_t vdi_budget(std::size_t pixels, const SupersegmentParams& sp, int requested) {
  std::size_t free_b = 0, total_b = 0;
  HPV_CUDA_CHECK(cudaMemGetInfo(&free_b, &total_b));
  const std::size_t bytes = std::min<std::size_t>(std::size_t(2) << 30, free_b / 4);
  const std::size_t fit = std::max<std::size_t>(1, bytes / (std::max<std::size_t>(pixels, 1) * sizeof(Supersegment)));
  std::size_t want = requested > 0 ? std::size_t(requested) : 64;
  if (sp.max_count > 0) want = std::min(want, std::size_t(sp.max_count));
  return std::uint32_t(std::min(want, fit));
}

std::size_t vdi_scan_temp_bytes(std::size_t pixels) {
  std::size_t bytes = 0;
  HPV_CUDA_CHECK(cub::DeviceScan::ExclusiveSum(nullptr, bytes, static_cast<const std::uint64_t*>(nullptr),
                                               static_cast<std::uint64_t*>(nullptr), pixels));
  return bytes;
}

template <class T>
VdiGenResult vdi_generate(const VolumeView<T, float>& view, const TFLutView& tf, const RayGen<float>& rg,
                          const RayParams& p, const SupersegmentParams& sp, const MacrocellView* mc,
                          const VdiGenBuffers& b, const SegmentStorage& storage, const LaunchConfig& cfg) {
  if (std::size_t(rg.width) * std::size_t(rg.height) == 0) return VdiGenResult();
  return p.shading ? generate_variant<T, true>(view, tf, rg, p, sp, mc, b, storage, cfg)
                   : generate_variant<T, false>(view, tf, rg, p, sp, mc, b, storage, cfg);
}

#define HPV_VDI_GEN_INSTANTIATE(T)                                                                          \
  template VdiGenResult vdi_generate<T>(const VolumeView<T, float>&, const TFLutView&, const RayGen<float>&, \
                                        const RayParams&, const SupersegmentParams&, const MacrocellView*,  \
                                        const VdiGenBuffers&, const SegmentStorage&, const LaunchConfig&);
HPV_VDI_GEN_INSTANTIATE(std::uint8_t)
HPV_VDI_GEN_INSTANTIATE(std::uint16_t)
HPV_VDI_GEN_INSTANTIATE(float)
#undef HPV_VDI_GEN_INSTANTIATE

}  // namespace hpv::gpu
