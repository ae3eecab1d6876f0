// The OpenMP driver: tiles of pixels scheduled dynamically (ray costs vary wildly between
// empty and dense regions). Every pixel is computed independently, so the image is the same
// whatever the thread count.
#include <omp.h>

#include <chrono>

#include "core/error.h"
#include "core/progress.h"
#include "render/render.h"

namespace hpv {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

template <class R, class View, class TF>
void render_tiles(const View& view, const TF& tf, const RayGen<R>& rg, const RayParams& p, int tile,
                  bool progress, Image* img, RenderStats* stats) {
  const int tx = (img->width + tile - 1) / tile, ty = (img->height + tile - 1) / tile;
  std::uint64_t samples = 0, shaded = 0;
  Progress bar("render", std::uint64_t(tx) * ty, progress);
#pragma omp parallel for schedule(dynamic, 1) reduction(+ : samples, shaded)
  for (int t = 0; t < tx * ty; ++t) {
    const int x0 = (t % tx) * tile, y0 = (t / tx) * tile;
    const int x1 = std::min(x0 + tile, img->width), y1 = std::min(y0 + tile, img->height);
    RayStats rs;
    for (int y = y0; y < y1; ++y) {
      for (int x = x0; x < x1; ++x) {
        Vec3<R> o, d;
        rg.ray(x, y, &o, &d);
        Vec4<R> c = integrate_ray<R>(view, tf, o, d, p, &rs);
        float* px = img->pixel(x, y);
        px[0] = float(c.x);
        px[1] = float(c.y);
        px[2] = float(c.z);
        px[3] = float(c.w);
      }
    }
    samples += rs.samples;
    shaded += rs.shaded;
    bar.advance();
  }
  if (stats) {
    stats->samples = samples;
    stats->shaded = shaded;
  }
}

template <class T>
void render_typed(const Volume<T>& v, const TransferFunction& tf, const Camera& cam,
                  const RenderOptions& o, Image* img, RenderStats* stats) {
  auto t0 = Clock::now();
  const RayParams p = make_ray_params(v.grid, o);
  if (o.reference) {
    // The slow exact path: double precision and the exact piecewise-linear TF.
    auto view = make_view<T, double>(v, tf);
    TFExactView tfv{tf.points.data(), int(tf.points.size())};
    auto rg = make_raygen<double>(cam);
    stats->seconds_setup = seconds_since(t0);
    auto t1 = Clock::now();
    render_tiles(view, tfv, rg, p, o.tile, o.progress, img, stats);
    stats->seconds_render = seconds_since(t1);
  } else {
    auto view = make_view<T, float>(v, tf);
    std::vector<Vec4f> lut = tf.make_lut(kTFLutSize);
    TFLutView tfv{lut.data(), kTFLutSize};
    auto rg = make_raygen<float>(cam);
    stats->seconds_setup = seconds_since(t0);
    auto t1 = Clock::now();
    render_tiles(view, tfv, rg, p, o.tile, o.progress, img, stats);
    stats->seconds_render = seconds_since(t1);
  }
}

}  // namespace

Image render_cpu(const AnyVolume& vol, const TransferFunction& tf, const Camera& cam,
                 const RenderOptions& opts, RenderStats* stats) {
  validate_render_options(opts);
  cam.validate("camera");
  tf.validate("transfer function");
  const RenderOptions o = effective_options(opts);
  RenderStats local;
  RenderStats* s = stats ? stats : &local;
  if (o.threads > 0) omp_set_num_threads(o.threads);
  s->threads = omp_get_max_threads();
  s->device = "cpu (" + std::to_string(s->threads) + " threads)";
  s->rays = std::uint64_t(cam.width) * cam.height;
  Image img(cam.width, cam.height);
  std::visit([&](const auto& v) { render_typed(v, tf, cam, o, &img, s); }, vol);
  return img;
}

Image render_volume(const AnyVolume& vol, const TransferFunction& tf, const Camera& cam,
                    const RenderOptions& o, RenderStats* stats) {
  if (o.device == Device::Cuda) return render_gpu(vol, tf, cam, o, stats);
  if (o.device == Device::Auto && gpu_available()) return render_gpu(vol, tf, cam, o, stats);
  return render_cpu(vol, tf, cam, o, stats);
}

}  // namespace hpv
