// Compiled with --fmad=false (lib/CMakeLists.txt): the ownership of a sample is decided on the
// midpoint's coordinates, and the GPU must decide it as the CPU does, so that CPU and GPU ranks
// can share a run without a segment falling between two bricks.
#include "cuda/brick_kernel.h"
#include "cuda/kernel_common.cuh"
#include "cuda/raycast_kernel.h"
#include "distributed/brick_raycast.h"

namespace hpv::gpu {

namespace {

template <class T, class R, class TF>
__global__ void brick_kernel(BrickView<T, R> view, TF tf, RayGen<R> rg, RayParams p, BrickOwnership<R> own,
                             Vec3<R> bmin, Vec3<R> bmax, PixelRect rect, float* out_rgba, std::int32_t* out_first,
                             unsigned long long* counters) {
  const int2 px = thread_pixel();
  const int x = rect.x0 + px.x, y = rect.y0 + px.y;
  RayStats rs;
  if (x < rect.x1 && y < rect.y1) {
    Vec3<R> o, d;
    rg.ray(x, y, &o, &d);
    const BrickFragment<R> f = integrate_ray_brick<R>(view, tf, o, d, p, own, bmin, bmax, &rs);
    const std::size_t i = std::size_t(px.y) * std::size_t(rect.x1 - rect.x0) + px.x;
    reinterpret_cast<float4*>(out_rgba)[i] = make_float4(float(f.rgba.x), float(f.rgba.y), float(f.rgba.z), float(f.rgba.w));
    out_first[i] = std::int32_t(f.first);
  }
  add_counters(rs.samples, rs.shaded, counters);
}

}  // namespace

std::string select_device(int index) {
  int count = 0;
  if (cudaGetDeviceCount(&count) != cudaSuccess || count == 0) {
    cudaGetLastError();
    throw Error("--device cuda: no CUDA device on this host");
  }
  HPV_CUDA_CHECK(cudaSetDevice(index % count));
  return device_name();
}

template <class T, class R, class TF>
BrickJobResult render_brick_job(const BrickView<T, R>& view, const TF& tf, const RayGen<R>& rg, const RayParams& p,
                                const BrickOwnership<R>& own, Vec3<R> bmin, Vec3<R> bmax, PixelRect rect,
                                float* out_rgba, std::int32_t* out_first, void* counters) {
  BrickJobResult r;
  if (rect.empty()) return r;
  HPV_CUDA_CHECK(cudaMemset(counters, 0, kCounterBytes));
  const dim3 block(16, 8);
  const dim3 grid((rect.width() + 15) / 16, (rect.height() + 7) / 8);
  auto* c = static_cast<unsigned long long*>(counters);
  r.seconds = seconds_between_events([&] {
    brick_kernel<T, R, TF><<<grid, block>>>(view, tf, rg, p, own, bmin, bmax, rect, out_rgba, out_first, c);
  });
  std::uint64_t host[4];
  read_counters(counters, host);
  r.samples = host[0];
  r.shaded = host[1];
  return r;
}

#define HPV_BRICK_INSTANTIATE(T)                                                                                  \
  template BrickJobResult render_brick_job<T, float, TFLutView>(                                                  \
      const BrickView<T, float>&, const TFLutView&, const RayGen<float>&, const RayParams&,                      \
      const BrickOwnership<float>&, Vec3<float>, Vec3<float>, PixelRect, float*, std::int32_t*, void*);          \
  template BrickJobResult render_brick_job<T, double, TFExactView>(                                               \
      const BrickView<T, double>&, const TFExactView&, const RayGen<double>&, const RayParams&,                  \
      const BrickOwnership<double>&, Vec3<double>, Vec3<double>, PixelRect, float*, std::int32_t*, void*);
HPV_BRICK_INSTANTIATE(std::uint8_t)
HPV_BRICK_INSTANTIATE(std::uint16_t)
HPV_BRICK_INSTANTIATE(float)

}  // namespace hpv::gpu
