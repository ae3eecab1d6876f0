// The CUDA raycast kernel: one thread per pixel, each calling the same per-ray integrator as the
// OpenMP driver (integrate_ray, integrate_ray_macrocell or integrate_ray_leap from lib/core), so
// that CPU and GPU compute the same function. The only differences left are those of the
// compilers: nvcc contracts a*b+c into FMA by default and the device's expm1f/log1pf/powf differ
// from glibc's by an ulp or so.
//
// Layout choices (measured on an H100, see bench/gpu_run.sh):
//  - 2D blocks (default 16x8): a warp covers 16x2 neighbouring pixels, whose rays walk through
//    neighbouring voxels together, so the trilinear gathers hit the same L1 lines.
//  - The fast path's 4097-entry float4 TF table (64 KB) is copied into dynamic shared memory by
//    each block (cudaFuncSetAttribute raises the 48 KB default); lookups are then shared-memory
//    gathers instead of L1 traffic that competes with the volume.
//  - Samples are summed with a warp shuffle reduction, a shared-memory atomic per warp and one
//    global 64-bit atomicAdd per block.
#include "cuda/raycast_kernel.h"
#include "cuda/cuda_check.cuh"
#include "cuda/kernel_common.cuh"

#include <cuda_runtime.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "core/error.h"

namespace hpv::gpu {

static std::string mib(std::size_t bytes) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.1f MiB", double(bytes) / (1024.0 * 1024.0));
  return buf;
}

// ------------------------------------------------------------------------------------ kernel

// The per-ray integrators of lib/core, each bound to its views: ray(tf, o, d, p, &rs, &ls).
template <class R, class View>
struct PlainRay {
  static constexpr bool kLeap = false;
  View view;
  template <class TF>
  __device__ Vec4<R> operator()(const TF& tf, Vec3<R> o, Vec3<R> d, const RayParams& p, RayStats* rs,
                                LeapRayStats<R>*) const {
    return integrate_ray<R>(view, tf, o, d, p, rs);
  }
};

template <class R, class View>
struct MacrocellRay {
  static constexpr bool kLeap = false;
  View view;
  MacrocellView mc;
  template <class TF>
  __device__ Vec4<R> operator()(const TF& tf, Vec3<R> o, Vec3<R> d, const RayParams& p, RayStats* rs,
                                LeapRayStats<R>*) const {
    return integrate_ray_macrocell<R>(view, tf, mc, o, d, p, rs);
  }
};

template <class R>
struct LeapRay {
  static constexpr bool kLeap = true;
  LeapView<R> view;
  template <class TF>
  __device__ Vec4<R> operator()(const TF& tf, Vec3<R> o, Vec3<R> d, const RayParams& p, RayStats* rs,
                                LeapRayStats<R>* ls) const {
    return integrate_ray_leap<R>(view, tf, o, d, p, rs, ls);
  }
};

// kShade == p.shading: a copy of p with the flag as a compile-time constant lets the compiler
// drop the gradient code (and its registers) from the unshaded variant; the integrator is the
// same function either way.
template <class R, class Ray, class TF, bool kSharedLut, bool kShade>
__global__ void __launch_bounds__(kMaxThreadsPerBlock)
    raycast_kernel(const Ray ray, const TF tf_in, const RayGen<R> rg, const RayParams p_in,
                   float4* __restrict__ out, unsigned long long* __restrict__ counters) {
  extern __shared__ float4 s_lut[];  // used by the shared-LUT variant only
  __shared__ unsigned long long s_count[3];
  __shared__ double s_leap_length;
  const int tid = threadIdx.y * blockDim.x + threadIdx.x;
  if (tid < 3) s_count[tid] = 0;
  if (tid == 0) s_leap_length = 0;

  TF tf = tf_in;
  if constexpr (kSharedLut) {
    tf = lut_to_shared(tf_in, s_lut);
  }
  __syncthreads();

  const int2 px = thread_pixel();
  const int x = px.x, y = px.y;
  const RayParams p = with_shading<kShade>(p_in);
  RayStats rs;
  LeapRayStats<R> ls;
  if (x < rg.width && y < rg.height) {
    Vec3<R> o, d;
    rg.ray(x, y, &o, &d);
    const Vec4<R> c = ray(tf, o, d, p, &rs, &ls);
    out[std::size_t(y) * std::size_t(rg.width) + std::size_t(x)] =
        make_float4(float(c.x), float(c.y), float(c.z), float(c.w));
  }

  // Warp sums, one shared atomic per warp, one global atomic per block.
  unsigned long long ns = rs.samples, nsh = rs.shaded, nl = ls.leaps;
  double len = ls.leap_length;
  for (int off = 16; off > 0; off >>= 1) {
    ns += __shfl_down_sync(0xffffffffu, ns, off);
    nsh += __shfl_down_sync(0xffffffffu, nsh, off);
    if constexpr (Ray::kLeap) {
      nl += __shfl_down_sync(0xffffffffu, nl, off);
      len += __shfl_down_sync(0xffffffffu, len, off);
    }
  }
  if ((tid & 31) == 0) {
    atomicAdd(&s_count[0], ns);
    atomicAdd(&s_count[1], nsh);
    if constexpr (Ray::kLeap) {
      atomicAdd(&s_count[2], nl);
      atomicAdd(&s_leap_length, len);
    }
  }
  __syncthreads();
  if (tid == 0) {
    if (s_count[0]) atomicAdd(&counters[0], s_count[0]);
    if (s_count[1]) atomicAdd(&counters[1], s_count[1]);
    if constexpr (Ray::kLeap) {
      if (s_count[2]) atomicAdd(&counters[2], s_count[2]);
      if (s_leap_length != 0) atomicAdd(reinterpret_cast<double*>(&counters[3]), s_leap_length);
    }
  }
}

// ------------------------------------------------------------------------------------ host side

void check_launch(const LaunchConfig& cfg) {
  if (cfg.block_x < 1 || cfg.block_y < 1 || cfg.block_x * cfg.block_y > kMaxThreadsPerBlock ||
      (cfg.block_x * cfg.block_y) % 32 != 0)
    throw InputError("CUDA launch: block " + std::to_string(cfg.block_x) + "x" + std::to_string(cfg.block_y) +
                     " must have a multiple of 32 threads, at most " + std::to_string(kMaxThreadsPerBlock));
}

LaunchConfig launch_config_from_env() {
  LaunchConfig c;
  const char* env = std::getenv("HPV_CUDA_LAUNCH");
  if (!env || !*env) return c;
  const std::string s(env);
  int bx = 0, by = 0;
  char sep = 0;
  char lut[16] = {0};
  int n = std::sscanf(s.c_str(), "%dx%d%c%15s", &bx, &by, &sep, lut);
  bool ok = (n == 2) || (n == 4 && sep == ',' && (std::string(lut) == "shared" || std::string(lut) == "global"));
  if (!ok || bx < 1 || by < 1)
    throw InputError("HPV_CUDA_LAUNCH: expected BXxBY[,shared|global], e.g. 16x8,shared (got '" + s + "')");
  c.block_x = bx;
  c.block_y = by;
  if (n == 4) c.lut_in_shared = std::string(lut) == "shared";
  return c;
}

namespace {

int current_device() {
  int dev = 0;
  HPV_CUDA_CHECK(cudaGetDevice(&dev));
  return dev;
}

template <class R, class Ray, class TF, bool kShared, bool kShade>
KernelResult launch_variant(const Ray& ray, const TF& tf, const RayGen<R>& rg, const RayParams& p, float* out,
                            void* counters, const LaunchConfig& cfg) {
  static_assert(sizeof(unsigned long long) == sizeof(std::uint64_t), "64-bit counters");
  check_launch(cfg);
  auto kernel = raycast_kernel<R, Ray, TF, kShared, kShade>;
  std::size_t smem = 0;
  if constexpr (kShared) smem = std::size_t(tf.n) * sizeof(float4);
  // Also loads the module (lazy loading), so that the events below time the kernel alone.
  HPV_CUDA_CHECK(cudaFuncSetAttribute(kernel, cudaFuncAttributeMaxDynamicSharedMemorySize, int(smem)));
  HPV_CUDA_CHECK(cudaMemset(counters, 0, kCounterBytes));
  const dim3 block(unsigned(cfg.block_x), unsigned(cfg.block_y));
  const dim3 grid(unsigned((rg.width + cfg.block_x - 1) / cfg.block_x),
                  unsigned((rg.height + cfg.block_y - 1) / cfg.block_y));
  const double seconds = seconds_between_events([&] {
    kernel<<<grid, block, smem>>>(ray, tf, rg, p, reinterpret_cast<float4*>(out),
                                  static_cast<unsigned long long*>(counters));
  });
  std::uint64_t c[4] = {0, 0, 0, 0};
  static_assert(sizeof c == kCounterBytes, "counter layout");
  read_counters(counters, c);
  KernelResult r;
  r.samples = c[0];
  r.shaded = c[1];
  r.leaps = c[2];
  std::memcpy(&r.leap_length, &c[3], sizeof(double));
  r.seconds = seconds;
  return r;
}

template <class R, class Ray, class TF, bool kShared>
KernelResult launch(const Ray& ray, const TF& tf, const RayGen<R>& rg, const RayParams& p, float* out,
                    void* counters, const LaunchConfig& cfg) {
  return p.shading ? launch_variant<R, Ray, TF, kShared, true>(ray, tf, rg, p, out, counters, cfg)
                   : launch_variant<R, Ray, TF, kShared, false>(ray, tf, rg, p, out, counters, cfg);
}

// The fast path's table goes to shared memory when asked and when it fits.
bool lut_fits_shared(const LaunchConfig& cfg, const TFLutView& tf) {
  if (!cfg.lut_in_shared) return false;
  int max_optin = 0;
  HPV_CUDA_CHECK(cudaDeviceGetAttribute(&max_optin, cudaDevAttrMaxSharedMemoryPerBlockOptin, current_device()));
  // Leave room for the kernel's own static shared memory.
  return std::size_t(tf.n) * sizeof(float4) + 1024 <= std::size_t(max_optin);
}

template <class Ray>
KernelResult launch_fast(const Ray& ray, const TFLutView& tf, const RayGen<float>& rg, const RayParams& p,
                         float* out, void* counters, const LaunchConfig& cfg) {
  return lut_fits_shared(cfg, tf) ? launch<float, Ray, TFLutView, true>(ray, tf, rg, p, out, counters, cfg)
                                  : launch<float, Ray, TFLutView, false>(ray, tf, rg, p, out, counters, cfg);
}

}  // namespace

std::string device_name() {
  cudaDeviceProp prop;
  HPV_CUDA_CHECK(cudaGetDeviceProperties(&prop, current_device()));
  return prop.name;
}

bool probe_device(std::string* info) {
  std::string msg;
  bool ok = false;
  try {
    int n = 0;
    cudaError_t e = cudaGetDeviceCount(&n);
    if (e != cudaSuccess) {
      cudaGetLastError();
      msg = std::string("no usable CUDA device: cudaGetDeviceCount failed: ") + cudaGetErrorString(e) + " (" +
            cudaGetErrorName(e) + ")";
    } else if (n == 0) {
      msg = "no CUDA device found";
    } else {
      const int dev = current_device();
      cudaDeviceProp prop;
      HPV_CUDA_CHECK(cudaGetDeviceProperties(&prop, dev));
      // Does this build carry code for the device? (e.g. sm_90 code on an older GPU: no)
      cudaFuncAttributes attr;
      e = cudaFuncGetAttributes(&attr, raycast_kernel<float, PlainRay<float, VolumeView<std::uint8_t, float>>, TFLutView, true, false>);
      char buf[256];
      if (e != cudaSuccess) {
        cudaGetLastError();
        std::snprintf(buf, sizeof buf, "CUDA device %s (compute capability %d.%d) cannot run this build's kernels: %s",
                      prop.name, prop.major, prop.minor, cudaGetErrorString(e));
        msg = buf;
      } else {
        std::snprintf(buf, sizeof buf, "%s (compute capability %d.%d, %d SMs, %.1f GiB)", prop.name, prop.major,
                      prop.minor, prop.multiProcessorCount, double(prop.totalGlobalMem) / (1024.0 * 1024 * 1024));
        msg = buf;
        ok = true;
      }
    }
  } catch (const std::exception& ex) {
    msg = std::string("no usable CUDA device: ") + ex.what();
    ok = false;
  }
  if (info) *info = msg;
  return ok;
}

// ------------------------------------------------------------------------------------ DeviceBuffer

DeviceBuffer::DeviceBuffer(std::size_t bytes, const std::string& what) {
  if (bytes == 0) return;
  void* p = nullptr;
  cudaError_t e = cudaMalloc(&p, bytes);
  if (e == cudaErrorMemoryAllocation) {
    cudaGetLastError();
    std::size_t free_b = 0, total_b = 0;
    if (cudaMemGetInfo(&free_b, &total_b) != cudaSuccess) cudaGetLastError();
    std::string name;
    try {
      name = device_name();
    } catch (const std::exception&) {
      name = "the GPU";
    }
    throw Error("out of device memory: cannot allocate " + mib(bytes) + " for " + what + " (" + mib(free_b) +
                " free of " + mib(total_b) + " on " + name + ")");
  }
  check_cuda(e, ("cudaMalloc(" + std::to_string(bytes) + " bytes for " + what + ")").c_str(), __FILE__, __LINE__);
  ptr_ = p;
  bytes_ = bytes;
}

DeviceBuffer::~DeviceBuffer() {
  if (ptr_) cudaFree(ptr_);  // errors here are not reportable (destructor); a sticky one shows elsewhere
}

DeviceBuffer::DeviceBuffer(DeviceBuffer&& o) noexcept : ptr_(o.ptr_), bytes_(o.bytes_) {
  o.ptr_ = nullptr;
  o.bytes_ = 0;
}

DeviceBuffer& DeviceBuffer::operator=(DeviceBuffer&& o) noexcept {
  if (this != &o) {
    if (ptr_) cudaFree(ptr_);
    ptr_ = o.ptr_;
    bytes_ = o.bytes_;
    o.ptr_ = nullptr;
    o.bytes_ = 0;
  }
  return *this;
}

void DeviceBuffer::upload(const void* host, std::size_t bytes) {
  if (bytes > bytes_) throw Error("DeviceBuffer::upload: " + std::to_string(bytes) + " bytes into a buffer of " + std::to_string(bytes_));
  if (bytes) HPV_CUDA_CHECK(cudaMemcpy(ptr_, host, bytes, cudaMemcpyHostToDevice));
}

void DeviceBuffer::download(void* host, std::size_t bytes) const {
  if (bytes > bytes_) throw Error("DeviceBuffer::download: " + std::to_string(bytes) + " bytes from a buffer of " + std::to_string(bytes_));
  if (bytes) HPV_CUDA_CHECK(cudaMemcpy(host, ptr_, bytes, cudaMemcpyDeviceToHost));
}

void DeviceBuffer::zero() {
  if (bytes_) HPV_CUDA_CHECK(cudaMemset(ptr_, 0, bytes_));
}

// ------------------------------------------------------------------------------------ entry points

template <class T>
KernelResult raycast_fast(const VolumeView<T, float>& view, const TFLutView& tf, const RayGen<float>& rg,
                          const RayParams& p, float* out_rgba, void* counters, const LaunchConfig& cfg,
                          const MacrocellView* mc) {
  using View = VolumeView<T, float>;
  if (mc) return launch_fast(MacrocellRay<float, View>{view, *mc}, tf, rg, p, out_rgba, counters, cfg);
  return launch_fast(PlainRay<float, View>{view}, tf, rg, p, out_rgba, counters, cfg);
}

template <class T>
KernelResult raycast_reference(const VolumeView<T, double>& view, const TFExactView& tf, const RayGen<double>& rg,
                               const RayParams& p, float* out_rgba, void* counters, const LaunchConfig& cfg,
                               const MacrocellView* mc) {
  using View = VolumeView<T, double>;
  if (mc)
    return launch<double, MacrocellRay<double, View>, TFExactView, false>(MacrocellRay<double, View>{view, *mc}, tf,
                                                                          rg, p, out_rgba, counters, cfg);
  return launch<double, PlainRay<double, View>, TFExactView, false>(PlainRay<double, View>{view}, tf, rg, p,
                                                                    out_rgba, counters, cfg);
}

KernelResult raycast_leap_fast(const LeapView<float>& view, const TFLutView& tf, const RayGen<float>& rg,
                               const RayParams& p, float* out_rgba, void* counters, const LaunchConfig& cfg) {
  return launch_fast(LeapRay<float>{view}, tf, rg, p, out_rgba, counters, cfg);
}

KernelResult raycast_leap_reference(const LeapView<double>& view, const TFExactView& tf, const RayGen<double>& rg,
                                    const RayParams& p, float* out_rgba, void* counters, const LaunchConfig& cfg) {
  return launch<double, LeapRay<double>, TFExactView, false>(LeapRay<double>{view}, tf, rg, p, out_rgba, counters,
                                                              cfg);
}

#define HPV_INSTANTIATE(T)                                                                                   \
  template KernelResult raycast_fast<T>(const VolumeView<T, float>&, const TFLutView&, const RayGen<float>&, \
                                        const RayParams&, float*, void*, const LaunchConfig&,                \
                                        const MacrocellView*);                                               \
  template KernelResult raycast_reference<T>(const VolumeView<T, double>&, const TFExactView&,               \
                                             const RayGen<double>&, const RayParams&, float*, void*,         \
                                             const LaunchConfig&, const MacrocellView*);
HPV_INSTANTIATE(std::uint8_t)
HPV_INSTANTIATE(std::uint16_t)
HPV_INSTANTIATE(float)
#undef HPV_INSTANTIATE

}  // namespace hpv::gpu
