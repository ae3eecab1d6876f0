// The OpenMP driver: tiles of pixels scheduled dynamically (ray costs vary wildly between
// empty and dense regions). Every pixel is computed independently, so the image is the same
// whatever the thread count. The per-ray integrators come from lib/core and are the ones the
// CUDA kernels call.
#include <omp.h>

#include <algorithm>
#include <cstdio>
#include <chrono>

#include "core/error.h"
#include "core/macrocell.h"
#include "core/progress.h"
#include "core/raycast_leap.h"
#include "leap/leap_volume.h"
#include "render/leap_setup.h"
#include "render/macrocell.h"
#include "render/render.h"
#include "core/timing.h"

namespace hpv {

namespace {

using Clock = std::chrono::steady_clock;

// Runs ray(o, d, &ray_stats, &leap_stats) for every pixel, tile by tile.
template <class R, class RayFn>
void render_tiles(const RayGen<R>& rg, int tile, bool progress, const RayFn& ray, Image* img, RenderStats* stats) {
  const int tx = (img->width + tile - 1) / tile, ty = (img->height + tile - 1) / tile;
  std::uint64_t samples = 0, shaded = 0, leaps = 0;
  double leap_length = 0;
  Progress bar("render", std::uint64_t(tx) * ty, progress);
#pragma omp parallel for schedule(dynamic, 1) reduction(+ : samples, shaded, leaps, leap_length)
  for (int t = 0; t < tx * ty; ++t) {
    const int x0 = (t % tx) * tile, y0 = (t / tx) * tile;
    const int x1 = std::min(x0 + tile, img->width), y1 = std::min(y0 + tile, img->height);
    RayStats rs;
    LeapRayStats<R> ls;
    for (int y = y0; y < y1; ++y) {
      for (int x = x0; x < x1; ++x) {
        Vec3<R> o, d;
        rg.ray(x, y, &o, &d);
        Vec4<R> c = ray(o, d, &rs, &ls);
        float* px = img->pixel(x, y);
        px[0] = float(c.x);
        px[1] = float(c.y);
        px[2] = float(c.z);
        px[3] = float(c.w);
      }
    }
    samples += rs.samples;
    shaded += rs.shaded;
    leaps += ls.leaps;
    leap_length += ls.leap_length;
    bar.advance();
  }
  stats->samples = samples;
  stats->shaded = shaded;
  stats->leaps = leaps;
  stats->leap_length = leap_length;
}

template <class T>
void render_typed(const Volume<T>& v, const TransferFunction& tf, const Camera& cam, const RenderOptions& o,
                  Image* img, RenderStats* stats) {
  auto t0 = Clock::now();
  const RayParams p = make_ray_params(v.grid, o);
  with_tf(tf, o.reference, [&](auto zero, const auto& tfv, const std::vector<Vec4f>& lut) {
    using R = decltype(zero);
    auto view = make_view<T, R>(v, tf);
    auto rg = make_raygen<R>(cam);
    MacrocellGrid grid;
    if (o.skip == Skip::Macrocell) {
      grid = build_macrocells(v, o.brick);
      classify_macrocells(grid, tf, lut, double(view.tf_scale), double(view.tf_offset));
      stats->transparent_bricks = transparent_fraction(grid);
      if (!macrocells_can_skip(stats->transparent_bricks)) stats->skip = kMacrocellPlainNote;
    }
    if (o.skip == Skip::Macrocell && macrocells_can_skip(stats->transparent_bricks)) {
      MacrocellView mc = macrocell_view(grid);
      stats->seconds_setup = seconds_since(t0);
      auto t1 = Clock::now();
      render_tiles(rg, o.tile, o.progress,
                   [&](Vec3<R> ro, Vec3<R> rd, RayStats* rs, LeapRayStats<R>*) {
                     return integrate_ray_macrocell<R>(view, tfv, mc, ro, rd, p, rs);
                   },
                   img, stats);
      stats->seconds_render = seconds_since(t1);
    } else {
      stats->seconds_setup = seconds_since(t0);
      auto t1 = Clock::now();
      render_tiles(rg, o.tile, o.progress,
                   [&](Vec3<R> ro, Vec3<R> rd, RayStats* rs, LeapRayStats<R>*) {
                     return integrate_ray<R>(view, tfv, ro, rd, p, rs);
                   },
                   img, stats);
      stats->seconds_render = seconds_since(t1);
    }
  });
}

// Shared checks and stats set-up of both CPU entry points.
RenderOptions begin_cpu_render(const TransferFunction& tf, const Camera& cam, const RenderOptions& opts,
                               RenderStats* s) {
  validate_render_options(opts);
  cam.validate("camera");
  tf.validate("transfer function");
  const RenderOptions o = effective_options(opts);
  if (o.threads > 0) omp_set_num_threads(o.threads);
  s->threads = omp_get_max_threads();
  s->device = "cpu (" + std::to_string(s->threads) + " threads)";
  s->rays = std::uint64_t(cam.width) * cam.height;
  s->skip = skip_name(o.skip);
  return o;
}

}  // namespace

Image render_cpu(const AnyVolume& vol, const TransferFunction& tf, const Camera& cam, const RenderOptions& opts,
                 RenderStats* stats) {
  RenderStats local;
  RenderStats* s = stats ? stats : &local;
  const RenderOptions o = begin_cpu_render(tf, cam, opts, s);
  if (o.skip == Skip::Leap)
    throw InputError("--skip leap needs a leap volume: run leapgen on the volume and render its output");
  Image img(cam.width, cam.height);
  std::visit([&](const auto& v) { render_typed(v, tf, cam, o, &img, s); }, vol);
  return img;
}

Image render_leap_cpu(const LeapVolume& lv, const TransferFunction& tf, const Camera& cam, const RenderOptions& opts,
                      RenderStats* stats) {
  RenderStats local;
  RenderStats* s = stats ? stats : &local;
  RenderOptions o = begin_cpu_render(tf, cam, opts, s);
  s->skip = "leap";
  Image img(cam.width, cam.height);
  auto t0 = Clock::now();
  const RayParams p = make_ray_params(lv.grid, o);
  with_tf(tf, o.reference, [&](auto zero, const auto& tfv, const std::vector<Vec4f>&) {
    using R = decltype(zero);
    LeapView<R> view = make_leap_view<R>(lv, tf);
    auto rg = make_raygen<R>(cam);
    s->seconds_setup = seconds_since(t0);
    auto t1 = Clock::now();
    render_tiles(rg, o.tile, o.progress,
                 [&](Vec3<R> ro, Vec3<R> rd, RayStats* rs, LeapRayStats<R>* ls) {
                   return integrate_ray_leap<R>(view, tfv, ro, rd, p, rs, ls);
                 },
                 &img, s);
    s->seconds_render = seconds_since(t1);
  });
  return img;
}

Image render_volume(const AnyVolume& vol, const TransferFunction& tf, const Camera& cam, const RenderOptions& o,
                    RenderStats* stats) {
  if (o.device == Device::Cuda) return render_gpu(vol, tf, cam, o, stats);
  if (o.device == Device::Auto && gpu_available()) return render_gpu(vol, tf, cam, o, stats);
  return render_cpu(vol, tf, cam, o, stats);
}

bool has_leap_voxels(const LeapVolume& lv) {
  return std::any_of(lv.data.begin(), lv.data.end(), [](std::uint16_t q) { return (q & kLeapBit) != 0; });
}

double leap_voxel_fraction(const LeapVolume& lv) {
  if (lv.data.empty()) return 0;
  const auto n = std::count_if(lv.data.begin(), lv.data.end(), [](std::uint16_t q) { return (q & kLeapBit) != 0; });
  return double(n) / double(lv.data.size());
}

namespace {

// Gives every leap voxel the value of a face neighbour that has one, breadth first from the
// density voxels: the guard layer (at least one voxel thick, all of one region's value) is the
// only density a region's leap voxels touch, so the flood carries exactly that value inward.
void fill_leap_voxels(const Grid& g, std::vector<std::uint16_t>* data) {
  const std::size_t nx = g.dims[0], ny = g.dims[1], nz = g.dims[2];
  std::vector<std::size_t> frontier, next;
  auto is_leap = [&](std::size_t i) { return ((*data)[i] & kLeapBit) != 0; };
  auto visit_neighbours = [&](std::size_t i, const auto& fn) {
    const std::size_t x = i % nx, y = (i / nx) % ny, z = i / (nx * ny);
    if (x > 0) fn(i - 1);
    if (x + 1 < nx) fn(i + 1);
    if (y > 0) fn(i - nx);
    if (y + 1 < ny) fn(i + nx);
    if (z > 0) fn(i - nx * ny);
    if (z + 1 < nz) fn(i + nx * ny);
  };
  for (std::size_t i = 0; i < data->size(); ++i)
    if (is_leap(i)) {
      bool touches_density = false;
      visit_neighbours(i, [&](std::size_t j) { touches_density = touches_density || !is_leap(j); });
      if (touches_density) frontier.push_back(i);
    }
  while (!frontier.empty()) {
    // Assign a whole layer from the previous one, then collect the next layer.
    std::vector<std::uint16_t> values(frontier.size());
    for (std::size_t k = 0; k < frontier.size(); ++k)
      visit_neighbours(frontier[k], [&](std::size_t j) {
        if (!is_leap(j)) values[k] = (*data)[j];
      });
    for (std::size_t k = 0; k < frontier.size(); ++k) (*data)[frontier[k]] = values[k];
    next.clear();
    for (std::size_t i : frontier)
      visit_neighbours(i, [&](std::size_t j) {
        if (is_leap(j)) next.push_back(j);
      });
    std::sort(next.begin(), next.end());
    next.erase(std::unique(next.begin(), next.end()), next.end());
    frontier.swap(next);
  }
  // A volume without any density voxel (one region filling the box, leapgen
  // --no-guard-box-faces) keeps no value for it: 0, what the leap integrator substitutes there
  // too (find_region_value finds no guard).
  for (std::uint16_t& q : *data)
    if (q & kLeapBit) q = 0;
}

}  // namespace

Volume<std::uint16_t> density_volume(const LeapVolume& lv) {
  Volume<std::uint16_t> v;
  v.grid = lv.grid;
  v.data = lv.data;
  fill_leap_voxels(v.grid, &v.data);
  v.value_scale = lv.quant_scale;
  v.value_offset = lv.quant_offset;
  v.min_value = lv.min_value;  // the TF domain defaults to the source's range, as on the leap path
  v.max_value = lv.max_value;
  return v;
}

// Measured with bench/gpu_skip.sh (H100 and its host's CPU with 2 threads, bench/RESULTS.md):
// on the CPU the leap integrator costs about what the plain path costs per sample, and the CT
// head with 2 % leap voxels rendered at 0.95-0.99x of --skip none, with 22 % at 1.06-1.08x; on the
// GPU its extra registers (80 against 56) cost more than leaping saves until most of the volume
// leaps: the CT head (2-43 %) at 0.76-0.82x, smoke.vdb at 42 / 64 / 72 % at 0.92 / 0.97 / 1.08x,
// noise-free Shepp-Logan 512^3 (89 %) at 4.4x.
double leap_min_fraction(bool gpu) { return gpu ? 0.70 : 0.10; }

Image render_leap(const LeapVolume& vol, const TransferFunction& tf, const Camera& cam, const RenderOptions& o,
                  RenderStats* stats) {
  const bool gpu = o.device == Device::Cuda || (o.device == Device::Auto && gpu_available());
  // Without leap voxels (noisy data; no region that is wide enough) the leap integrator cannot
  // leap and would only pay for its voxel-kind tests (H100: 1.33x the plain kernel's time on
  // Shepp-Logan 512^3 with noise 0.01); with few of them it saves less than it costs. The volume
  // is then the plain 15-bit density volume it encodes, rendered on the plain path: the same
  // samples, exact for --range 0 (and with each region's value for larger ranges).
  const double fraction = leap_voxel_fraction(vol);
  const bool pays = fraction > 0 && (o.leap == LeapPolicy::Always || fraction >= leap_min_fraction(gpu));
  if (!pays) {
    RenderOptions plain = o;
    plain.skip = Skip::None;
    RenderStats local;
    RenderStats* s = stats ? stats : &local;
    Image img = render_volume(AnyVolume(density_volume(vol)), tf, cam, plain, s);
    char note[160];
    if (fraction == 0)
      std::snprintf(note, sizeof note, "leap (no leap voxels: plain path)");
    else
      std::snprintf(note, sizeof note, "leap (%.1f %% leap voxels, below the %.0f %% where leaping pays on the %s: plain path)",
                    100 * fraction, 100 * leap_min_fraction(gpu), gpu ? "GPU" : "CPU");
    s->skip = note;
    return img;
  }
  if (gpu) return render_leap_gpu(vol, tf, cam, o, stats);
  return render_leap_cpu(vol, tf, cam, o, stats);
}

}  // namespace hpv
