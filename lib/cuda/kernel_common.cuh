// Shared by the kernels' .cu files: the TF table copied into shared memory, warp-summed
// counters, and the event timing of launches (one implementation for the raycast and the VDI
// kernels).
#pragma once
#include <cuda_runtime.h>

#include <cstdint>

#include "core/raycast.h"
#include "core/transfer_function.h"
#include "cuda/cuda_check.cuh"

namespace hpv::gpu {

// Copies the TF table (cudaMalloc'ed, so 16-byte aligned) into shared memory with 16-byte loads
// and returns a view of the copy. The caller synchronizes the block before using it.
__device__ inline TFLutView lut_to_shared(const TFLutView& tf, float4* s_lut) {
  const int tid = threadIdx.y * blockDim.x + threadIdx.x, nthreads = blockDim.x * blockDim.y;
  const float4* src = reinterpret_cast<const float4*>(tf.lut);
  for (int i = tid; i < tf.n; i += nthreads) s_lut[i] = __ldg(src + i);
  TFLutView out = tf;
  out.lut = reinterpret_cast<const Vec4f*>(s_lut);
  return out;
}

// The pixel of this thread in a 2D launch over the image.
__device__ inline int2 thread_pixel() {
  return make_int2(int(blockIdx.x * blockDim.x + threadIdx.x), int(blockIdx.y * blockDim.y + threadIdx.y));
}

// p with the shading flag a compile-time constant (kShade == p.shading): the compiler then drops
// the gradient code and its registers from the unshaded variant of a kernel.
template <bool kShade>
__device__ inline RayParams with_shading(RayParams p) {
  p.shading = kShade;
  return p;
}

// Sums two counters over the warp and adds them to counters[0..1] with one atomic per warp.
__device__ inline void add_counters(unsigned long long a, unsigned long long b, unsigned long long* counters) {
  for (int off = 16; off > 0; off >>= 1) {
    a += __shfl_down_sync(0xffffffffu, a, off);
    b += __shfl_down_sync(0xffffffffu, b, off);
  }
  if (((threadIdx.y * blockDim.x + threadIdx.x) & 31) == 0) {
    if (a) atomicAdd(&counters[0], a);
    if (b) atomicAdd(&counters[1], b);
  }
}

// Runs launch() (one or more kernel launches on the default stream) between two events and
// returns the seconds between them. Errors raised by a launch or while the kernels ran are
// reported here (cudaEventSynchronize returns them).
template <class Launch>
double seconds_between_events(const Launch& launch) {
  CudaEvent start, stop;
  HPV_CUDA_CHECK(cudaEventRecord(start.e));
  launch();
  HPV_CUDA_CHECK(cudaGetLastError());
  HPV_CUDA_CHECK(cudaEventRecord(stop.e));
  HPV_CUDA_CHECK(cudaEventSynchronize(stop.e));
  float ms = 0;
  HPV_CUDA_CHECK(cudaEventElapsedTime(&ms, start.e, stop.e));
  return double(ms) * 1e-3;
}

// The four 64-bit counters the kernels sum into (kCounterBytes in raycast_kernel.h).
inline void read_counters(const void* counters, std::uint64_t c[4]) {
  HPV_CUDA_CHECK(cudaMemcpy(c, counters, 4 * sizeof(std::uint64_t), cudaMemcpyDeviceToHost));
}

}  // namespace hpv::gpu
