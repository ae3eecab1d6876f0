// The CUDA driver (CUDA builds only; render_gpu_nocuda.cpp replaces it otherwise): the GPU twin
// of render_cpu.cpp. It validates like the CPU driver, builds the same views, ray parameters and
// macrocell grid (render_setup.h, render/macrocell.h, render/leap_setup.h), uploads them, and runs
// the kernel of raycast_kernel.cu, which calls the same integrate_ray<R> (macrocell, leap) per pixel.
//
// RenderStats: device = the GPU's name; seconds_setup = TF table, views, allocations and the
// uploads (host clock, the copies are synchronous); seconds_render = the kernel alone, between
// two cudaEvents; samples/shaded are counted on the device. The image download afterwards is
// in neither.
#include <chrono>
#include <mutex>
#include <string>
#include <type_traits>
#include <vector>

#include "core/error.h"
#include "cuda/raycast_kernel.h"
#include "leap/leap_volume.h"
#include "render/leap_setup.h"
#include "render/macrocell.h"
#include "render/render.h"
#include "core/timing.h"

namespace hpv {

namespace {

using Clock = std::chrono::steady_clock;

// The TF on the device: the exact control points (reference) or the 4097-entry table (fast),
// mirroring render_cpu.cpp's with_tf. body(R zero, tf view, host lut) runs with the device view.
template <class Body>
void with_device_tf(const TransferFunction& tf, bool reference, const Body& body) {
  if (reference) {
    gpu::DeviceBuffer d_tf(tf.points.size() * sizeof(TFPoint), "the transfer function");
    d_tf.upload(tf.points.data(), tf.points.size() * sizeof(TFPoint));
    body(double(0), TFExactView{d_tf.as<TFPoint>(), int(tf.points.size())}, std::vector<Vec4f>());
  } else {
    std::vector<Vec4f> lut = tf.make_lut(kTFLutSize);
    gpu::DeviceBuffer d_lut(lut.size() * sizeof(Vec4f), "the transfer-function table");
    d_lut.upload(lut.data(), lut.size() * sizeof(Vec4f));
    body(float(0), TFLutView{d_lut.as<Vec4f>(), int(lut.size())}, lut);
  }
}

std::string dims_text(const Grid& g) {
  return std::to_string(g.dims[0]) + "x" + std::to_string(g.dims[1]) + "x" + std::to_string(g.dims[2]);
}

// Device memory for the image and the counters, allocated before any upload so that an
// out-of-memory error comes before copying.
struct Outputs {
  gpu::DeviceBuffer img, counters;
  Outputs(const Camera& cam)
      : img(std::size_t(cam.width) * std::size_t(cam.height) * 4 * sizeof(float),
            "the image (" + std::to_string(cam.width) + "x" + std::to_string(cam.height) + " RGBA float)"),
        counters(gpu::kCounterBytes, "the sample counters") {}
  void finish(const gpu::KernelResult& r, Image* out, RenderStats* stats) {
    stats->seconds_render = r.seconds;
    stats->samples = r.samples;
    stats->shaded = r.shaded;
    stats->leaps = r.leaps;
    stats->leap_length = r.leap_length;
    img.download(out->rgba.data(), out->rgba.size() * sizeof(float));
  }
};

template <class T>
void render_typed(const Volume<T>& v, const TransferFunction& tf, const Camera& cam, const RenderOptions& o,
                  Image* img, RenderStats* stats) {
  auto t0 = Clock::now();
  require(v.data.size() == v.grid.voxel_count(), "volume",
          "data holds " + std::to_string(v.data.size()) + " voxels, the grid " + std::to_string(v.grid.voxel_count()));
  const gpu::LaunchConfig cfg = gpu::launch_config_from_env();
  const RayParams p = make_ray_params(v.grid, o);
  gpu::DeviceBuffer d_vol(v.data.size() * sizeof(T),
                          "the volume (" + dims_text(v.grid) + " " + dtype_name(DTypeOf<T>::value) + ")");
  Outputs out(cam);
  d_vol.upload(v.data.data(), v.data.size() * sizeof(T));
  with_device_tf(tf, o.reference, [&](auto zero, const auto& tfv, const std::vector<Vec4f>& lut) {
    using R = decltype(zero);
    auto view = make_view<T, R>(v, tf);
    view.data = d_vol.as<T>();
    auto rg = make_raygen<R>(cam);
    gpu::DeviceBuffer d_mc;
    MacrocellView mc;
    if (o.skip == Skip::Macrocell) {
      // Built and classified on the host exactly as the CPU driver does, then uploaded.
      MacrocellGrid grid = build_macrocells(v, o.brick);
      classify_macrocells(grid, tf, lut, double(view.tf_scale), double(view.tf_offset));
      stats->transparent_bricks = transparent_fraction(grid);
      mc = macrocell_view(grid);
      d_mc = gpu::DeviceBuffer(grid.opaque.size(), "the macrocell flags");
      d_mc.upload(grid.opaque.data(), grid.opaque.size());
      mc.opaque = d_mc.as<std::uint8_t>();
    }
    const bool use_mc = o.skip == Skip::Macrocell && macrocells_can_skip(stats->transparent_bricks);
    if (o.skip == Skip::Macrocell && !use_mc) stats->skip = kMacrocellPlainNote;
    const MacrocellView* mcp = use_mc ? &mc : nullptr;
    stats->seconds_setup = seconds_since(t0);
    gpu::KernelResult r;
    if constexpr (std::is_same_v<R, double>)
      r = gpu::raycast_reference<T>(view, tfv, rg, p, out.img.as<float>(), out.counters.get(), cfg, mcp);
    else
      r = gpu::raycast_fast<T>(view, tfv, rg, p, out.img.as<float>(), out.counters.get(), cfg, mcp);
    out.finish(r, img, stats);
  });
}

// Shared checks and stats set-up of both GPU entry points (as begin_cpu_render does for the CPU).
RenderOptions begin_gpu_render(const TransferFunction& tf, const Camera& cam, const RenderOptions& opts,
                               RenderStats* s) {
  validate_render_options(opts);
  cam.validate("camera");
  tf.validate("transfer function");
  std::string why;
  if (!gpu_available(&why)) throw Error("--device cuda: " + why);
  const RenderOptions o = effective_options(opts);
  s->threads = 0;
  s->device = gpu::device_name();
  s->rays = std::uint64_t(cam.width) * cam.height;
  s->skip = skip_name(o.skip);
  return o;
}

}  // namespace

bool gpu_available(std::string* why) {
  // The answer cannot change within a process; ask the runtime once.
  static std::once_flag once;
  static bool ok = false;
  static std::string info;
  std::call_once(once, [] { ok = gpu::probe_device(&info); });
  if (why) *why = info;
  return ok;
}

Image render_gpu(const AnyVolume& vol, const TransferFunction& tf, const Camera& cam, const RenderOptions& opts,
                 RenderStats* stats) {
  RenderStats local;
  RenderStats* s = stats ? stats : &local;
  const RenderOptions o = begin_gpu_render(tf, cam, opts, s);
  if (o.skip == Skip::Leap)
    throw InputError("--skip leap needs a leap volume: run leapgen on the volume and render its output");
  Image img(cam.width, cam.height);
  std::visit([&](const auto& v) { render_typed(v, tf, cam, o, &img, s); }, vol);
  return img;
}

Image render_leap_gpu(const LeapVolume& lv, const TransferFunction& tf, const Camera& cam, const RenderOptions& opts,
                      RenderStats* stats) {
  RenderStats local;
  RenderStats* s = stats ? stats : &local;
  const RenderOptions o = begin_gpu_render(tf, cam, opts, s);
  s->skip = "leap";
  auto t0 = Clock::now();
  require(lv.data.size() == lv.grid.voxel_count(), "leap volume",
          "data holds " + std::to_string(lv.data.size()) + " voxels, the grid " + std::to_string(lv.grid.voxel_count()));
  const gpu::LaunchConfig cfg = gpu::launch_config_from_env();
  const RayParams p = make_ray_params(lv.grid, o);
  gpu::DeviceBuffer d_vol(lv.data.size() * sizeof(std::uint16_t), "the leap volume (" + dims_text(lv.grid) + " u16)");
  Outputs out(cam);
  d_vol.upload(lv.data.data(), lv.data.size() * sizeof(std::uint16_t));
  Image img(cam.width, cam.height);
  with_device_tf(tf, o.reference, [&](auto zero, const auto& tfv, const std::vector<Vec4f>&) {
    using R = decltype(zero);
    LeapView<R> view = make_leap_view<R>(lv, tf);
    view.data = d_vol.as<std::uint16_t>();
    auto rg = make_raygen<R>(cam);
    s->seconds_setup = seconds_since(t0);
    gpu::KernelResult r;
    if constexpr (std::is_same_v<R, double>)
      r = gpu::raycast_leap_reference(view, tfv, rg, p, out.img.as<float>(), out.counters.get(), cfg);
    else
      r = gpu::raycast_leap_fast(view, tfv, rg, p, out.img.as<float>(), out.counters.get(), cfg);
    out.finish(r, &img, s);
  });
  return img;
}

}  // namespace hpv
