// Choosing between the march and the splat renderer (VdiMethod::Auto) and the dispatch to the
// devices.
//
// Sampled quantities drive both estimates:
//   cells:      generating cells the new rays cross (the march's DDA steps, empty cells
//               included), from a grid of up to 32 x 32 new rays clipped to the box and the
//               generating view;
//   F:          pixels the supersegments' footprints cover (about the fragments both methods
//               composite),
//   runs:       the CPU splat's runs (vdi_splat_runs.h), and
//   run pixels: the pixels their footprints cover (the splat's pyramid clips), all three from
//               up to 1024 non-empty lists spread over the image.
// march = rays * per_ray + cells * per_cell + F * per_fragment,
// splat = runs * per_run + run_pixels * per_run_pixel + F * per_fragment_splat + rays * per_pixel,
// with the weights fitted by non-negative least squares (residuals weighted by 1 / sqrt(time))
// to CPU runs of the three scenes of bench/vdi_bench.py (512^2, gamma 1 and 0.15, 0-90 degrees,
// 2 threads) by bench/vdi_auto_fit.py, after the march's list heads (bench/RESULTS.md, VDI,
// "auto refitted"): it picks the faster method in 24 of those 30 cases; the misses cost
// 1.01-1.16x (Marschner-Lobb 128^3 at 5 and 10 degrees, gamma 1: 1.12x and 1.16x). Sampling
// costs a few ms.
#include <chrono>
#include <cmath>

#include "core/error.h"
#include "render/render.h"
#include "vdi/vdi.h"
#include "vdi/vdi_splat.h"
#include "vdi/vdi_splat_runs.h"
#include "vdi/vdi_tiles.h"

namespace hpv {

namespace {

// Nanoseconds per unit (wall time, 2 threads, the shared 2-core machine at load average 0.8-1.5;
// only the ratios matter). The fit gives run pixels no weight of their own: they are about F at
// the angles where the splat's time matters (bench/results/vdi_auto_fit/).
struct CostModel {
  double per_ray, per_cell, per_fragment;                        // march
  double per_run, per_run_pixel, per_fragment_splat, per_pixel;  // splat
};
constexpr CostModel kCpuCost{64.3, 1.75, 31.1, 186, 0, 22.3, 24.4};

constexpr int kRaySamples = 32;     // per image axis
constexpr std::size_t kListSamples = 1024;

// Mean generating cells crossed per new ray (0 for rays that miss), over a grid of rays.
double mean_cells_per_ray(const Vdi& v, const Camera& cam) {
  const RayGen<double> gen = make_raygen<double>(v.camera), rg = make_raygen<double>(cam);
  const int nx = std::min(cam.width, kRaySamples), ny = std::min(cam.height, kRaySamples);
  double sum = 0;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      Vec3d o, d;
      rg.ray(int((i + 0.5) * cam.width / nx), int((j + 0.5) * cam.height / ny), &o, &d);
      double s0, s1;
      if (!intersect_box(o, d, v.box_min, v.box_max, &s0, &s1) || !clip_to_view(gen, to_gen_frame(gen, o, d), &s0, &s1))
        continue;
      // Projections of points just inside both ends (an end may sit at a perspective apex).
      const double e = 1e-3 * (s1 - s0);
      double x0, y0, x1, y1;
      if (!project_point(gen, o + d * (s0 + e), 0.0, &x0, &y0) || !project_point(gen, o + d * (s1 - e), 0.0, &x1, &y1))
        continue;
      sum += std::fabs(x1 - x0) + std::fabs(y1 - y0) + 1;
    }
  return sum / double(nx * ny);
}

// Pixels covered by one footprint (the clips the splat tries for it).
double footprint_pixels(const Footprint<SplatReal>& fp, int width) {
  if (fp.whole) return double(width) * double(fp.row1 - fp.row0 + 1);
  double n = 0;
  for (int y = fp.row0; fp.on_screen && y <= fp.row1; ++y) {
    int x0, x1;
    if (footprint_columns(fp, width, y, y, &x0, &x1)) n += x1 - x0 + 1;
  }
  return n;
}

// The splat's work, extrapolated from every stride-th non-empty list: F (pixels covered by the
// supersegments' footprints, about the fragments), the runs and the pixels their footprints
// cover (the splat's pyramid clips; vdi_splat_runs.h).
struct SplatWork {
  double F = 0, runs = 0, run_pixels = 0;
};

SplatWork sample_splat_work(const Vdi& v, const Camera& cam) {
  SplatWork w;
  std::size_t lists = 0;
  for (std::uint32_t c : v.counts) lists += c > 0;
  if (lists == 0) return w;
  const std::size_t stride = std::max<std::size_t>(1, lists / kListSamples);
  const RayGen<SplatReal> gen = make_raygen<SplatReal>(v.camera);
  const SplatView<SplatReal> nv = splat_view(make_raygen<SplatReal>(cam), splat_min_z<SplatReal>(v.box_min, v.box_max));
  std::size_t seen = 0, sampled = 0;
  for (int py = 0; py < v.camera.height; ++py)
    for (int px = 0; px < v.camera.width; ++px) {
      const std::size_t pixel = std::size_t(py) * std::size_t(v.camera.width) + std::size_t(px);
      const std::uint32_t n = v.counts[pixel];
      if (n == 0 || seen++ % stride != 0) continue;
      ++sampled;
      const GenPixel<SplatReal> gp = gen_pixel(gen, nv, px, py);
      const Supersegment* list = v.segments.data() + v.offsets[pixel];
      for (std::uint32_t k = 0; k < n; ++k)
        w.F += footprint_pixels(frustum_footprint(gp, nv, SplatReal(list[k].t_front), SplatReal(list[k].t_back)),
                                cam.width);
      for_each_run(gp, nv, list, n, [&](std::uint32_t first, std::uint32_t count) {
        w.runs += 1;
        w.run_pixels += footprint_pixels(run_footprint(gp, nv, list + first, count), cam.width);
      });
    }
  const double scale = double(lists) / double(sampled);
  w.F *= scale;
  w.runs *= scale;
  w.run_pixels *= scale;
  return w;
}

}  // namespace

const char* vdi_method_name(VdiMethod m) {
  switch (m) {
    case VdiMethod::March: return "march";
    case VdiMethod::Splat: return "splat";
    case VdiMethod::Auto: return "auto";
  }
  return "?";
}

VdiMethod parse_vdi_method(const std::string& s) {
  if (s == "march") return VdiMethod::March;
  if (s == "splat") return VdiMethod::Splat;
  if (s == "auto") return VdiMethod::Auto;
  throw InputError("--vdi-method: expected march, splat or auto (got '" + s + "')");
}

VdiCostEstimate estimate_vdi_cost(const Vdi& v, const Camera& cam) {
  const CostModel& c = kCpuCost;
  const double rays = double(cam.width) * double(cam.height);
  VdiCostEstimate e;
  const double cells = rays * mean_cells_per_ray(v, cam);
  const SplatWork w = sample_splat_work(v, cam);
  e.features = VdiCostFeatures{rays, cells, w.F, w.runs, w.run_pixels};
  e.march = 1e-9 * (rays * c.per_ray + cells * c.per_cell + w.F * c.per_fragment);
  e.splat = 1e-9 * (w.runs * c.per_run + w.run_pixels * c.per_run_pixel + w.F * c.per_fragment_splat +
                    rays * c.per_pixel);
  return e;
}

Image render_vdi(const Vdi& v, const Camera& cam, const RenderOptions& o, VdiRenderStats* stats, VdiMethod method) {
  const bool gpu = o.device == Device::Cuda || (o.device == Device::Auto && gpu_available());
  VdiRenderStats local;
  VdiRenderStats* st = stats ? stats : &local;
  double choose = 0;
  VdiCostEstimate est;
  if (method == VdiMethod::Auto) {
    begin_vdi_render(v, cam, o);
    const auto t0 = std::chrono::steady_clock::now();
    est = estimate_vdi_cost(v, cam);
    // On the GPU the march wins everywhere measured (H200, Marschner-Lobb and Shepp-Logan 512^3
    // at 512^2, gamma 1: 0.05-0.9 ms at 0-90 degrees against 0.5-5.3 ms for the CUDA splat, 4-14x
    // the march's time), so auto takes it there; the estimate (CPU weights) is still recorded.
    method = gpu || cam.width > kMaxCpuSplatWidth ? VdiMethod::March : est.pick();
    choose = vdi_seconds_since(t0);
  }
  Image img;
  if (method == VdiMethod::Splat)
    img = gpu ? render_vdi_splat_gpu(v, cam, o, st) : render_vdi_splat_cpu(v, cam, o, st);
  else
    img = gpu ? render_vdi_gpu(v, cam, o, st) : render_vdi_cpu(v, cam, o, st);
  st->seconds_choose = choose;
  st->estimated_march = est.march;
  st->estimated_splat = est.splat;
  st->estimate_features = est.features;
  return img;
}

}  // namespace hpv
