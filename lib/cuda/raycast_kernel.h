// The CUDA side of the volume raycaster, behind a plain C++ interface (no CUDA types, only
// lib/core headers), so that the host driver render_gpu_cuda.cpp is ordinary C++.
//
// The kernel runs exactly the per-ray code of the OpenMP driver: one thread per pixel calls
// integrate_ray<R> (or integrate_ray_macrocell<R>, integrate_ray_leap<R>) from lib/core with
// VolumeView<T,R> (LeapView<R>), TFLutView | TFExactView and RayGen<R>::ray(...), with explicit
// trilinear reconstruction from global memory (never the texture units, whose 8-bit
// interpolation weights would break agreement with the CPU).
//
// Every CUDA call is checked; a failure throws hpv::Error naming file:line, the call and
// cudaGetErrorString. Only plain cudaMalloc is used (no managed memory).
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/camera.h"
#include "core/macrocell.h"
#include "core/raycast.h"
#include "core/raycast_leap.h"
#include "core/sampler.h"
#include "core/transfer_function.h"

namespace hpv::gpu {

// Device query. True when a device is present and the raycast kernel has code for it;
// `info` then holds the device name, otherwise the reason (e.g. cudaGetDeviceCount's error).
// Never throws.
bool probe_device(std::string* info);

// The name of the current device (cudaGetDeviceProperties), e.g. "NVIDIA H100 80GB HBM3".
std::string device_name();

// Device memory owned by one object (RAII, move-only). Allocation failure throws hpv::Error
// "out of device memory: cannot allocate N MiB for <what> (F MiB free of T MiB on <GPU>)".
class DeviceBuffer {
 public:
  DeviceBuffer() = default;
  DeviceBuffer(std::size_t bytes, const std::string& what);
  ~DeviceBuffer();
  DeviceBuffer(DeviceBuffer&& o) noexcept;
  DeviceBuffer& operator=(DeviceBuffer&& o) noexcept;
  DeviceBuffer(const DeviceBuffer&) = delete;
  DeviceBuffer& operator=(const DeviceBuffer&) = delete;

  void* get() const { return ptr_; }
  template <class T> T* as() const { return static_cast<T*>(ptr_); }
  std::size_t size() const { return bytes_; }
  void upload(const void* host, std::size_t bytes);          // host -> device, synchronous
  void download(void* host, std::size_t bytes) const;        // device -> host, synchronous
  void zero();                                               // memset 0, synchronous

 private:
  void* ptr_ = nullptr;
  std::size_t bytes_ = 0;
};

// Launch shape. The defaults are the measured best on an H100 (see bench/gpu_run.sh);
// HPV_CUDA_LAUNCH=BXxBY[,shared|global] overrides them (a benchmarking knob).
struct LaunchConfig {
  int block_x = 16, block_y = 8;
  bool lut_in_shared = true;  // fast path: copy the 64 KB TF table into shared memory per block
};

// The largest block the raycast and VDI generating kernels are compiled for (__launch_bounds__).
constexpr int kMaxThreadsPerBlock = 256;

// The defaults, or HPV_CUDA_LAUNCH=BXxBY[,shared|global] (InputError if malformed). The raycast
// kernels and the VDI generating kernel take their block shape from it, so that both are timed at
// the same shape; the generating kernel always keeps its table in shared memory (in place it was
// slower on the H100, bench/RESULTS.md).
LaunchConfig launch_config_from_env();

// InputError unless cfg's block has a positive multiple of 32 threads, at most kMaxThreadsPerBlock.
void check_launch(const LaunchConfig& cfg);

struct KernelResult {
  std::uint64_t samples = 0, shaded = 0;  // summed on the device (block reduction + atomics)
  std::uint64_t leaps = 0;                // leap integrator only
  double leap_length = 0;
  double seconds = 0;                     // kernel time between two cudaEvents
};

// Device memory the kernels sum their counters into (zeroed by each launch).
constexpr std::size_t kCounterBytes = 4 * sizeof(std::uint64_t);

// Each entry point renders width x height RGBA float pixels (row 0 on top) into `out_rgba`
// (device memory, 16 bytes a pixel). The views' pointers (volume data, TF table or points,
// macrocell flags) are device pointers; `counters` is kCounterBytes of device memory.
// Synchronous. `mc` non-null: skip transparent macrocells (integrate_ray_macrocell).
// Fast path: R = float with the TF table.
template <class T>
KernelResult raycast_fast(const VolumeView<T, float>& view, const TFLutView& tf, const RayGen<float>& rg,
                          const RayParams& p, float* out_rgba, void* counters, const LaunchConfig& cfg,
                          const MacrocellView* mc = nullptr);
// Reference path (--reference): R = double with the exact TF control points.
template <class T>
KernelResult raycast_reference(const VolumeView<T, double>& view, const TFExactView& tf,
                               const RayGen<double>& rg, const RayParams& p, float* out_rgba, void* counters,
                               const LaunchConfig& cfg, const MacrocellView* mc = nullptr);
// The integrated leap volume (integrate_ray_leap).
KernelResult raycast_leap_fast(const LeapView<float>& view, const TFLutView& tf, const RayGen<float>& rg,
                               const RayParams& p, float* out_rgba, void* counters, const LaunchConfig& cfg);
KernelResult raycast_leap_reference(const LeapView<double>& view, const TFExactView& tf, const RayGen<double>& rg,
                                    const RayParams& p, float* out_rgba, void* counters, const LaunchConfig& cfg);

}  // namespace hpv::gpu
