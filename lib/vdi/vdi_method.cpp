// Choosing between the march and the splat renderer (VdiMethod::Auto) and the dispatch to the
// devices.
//
// Two sampled quantities drive both estimates:
//   cells: generating cells the new rays cross (the march's DDA steps, empty cells included),
//          from a grid of up to 32 x 32 new rays clipped to the box and the generating view;
//   F:     pixels the footprints cover (the splat's clips, about the fragments both methods
//          composite), from up to 4096 supersegments spread over the index range.
// march = rays * per_ray + cells * per_cell + F * per_fragment,
// splat = supersegments * per_segment + F * per_clip + rays * per_pixel,
// with the weights fitted by least squares to bench/vdi_bench.py's CPU runs (512^2, three scenes,
// gamma 1 and 0.15, 0-90 degrees; bench/RESULTS.md, VDI): it picks the faster method in 28 of
// those 30 cases (the two misses: the CT head at gamma 0.15, 45 and 90 degrees, where it keeps
// the march, 30 % and 60 % slower there). Sampling costs 1-3 ms.
#include <chrono>
#include <cmath>

#include "core/error.h"
#include "render/render.h"
#include "vdi/vdi.h"
#include "vdi/vdi_splat.h"
#include "vdi/vdi_tiles.h"

namespace hpv {

namespace {

// Nanoseconds per unit (wall time, 2 threads; only the ratios matter).
struct CostModel {
  double per_ray, per_cell, per_fragment;    // march
  double per_segment, per_clip, per_pixel;   // splat
};
constexpr CostModel kCpuCost{97, 0.7, 112, 339, 84, 73};

constexpr int kRaySamples = 32;     // per image axis
constexpr std::size_t kSegSamples = 4096;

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

// Mean pixels covered per supersegment, over every stride-th supersegment.
double mean_footprint_pixels(const Vdi& v, const Camera& cam) {
  if (v.segments.empty()) return 0;
  const std::size_t stride = std::max<std::size_t>(1, v.segments.size() / kSegSamples);
  const RayGen<SplatReal> gen = make_raygen<SplatReal>(v.camera);
  const SplatView<SplatReal> nv = splat_view(make_raygen<SplatReal>(cam), splat_min_z<SplatReal>(v.box_min, v.box_max));
  double sum = 0;
  std::size_t n = 0;
  for (int py = 0; py < v.camera.height; ++py)
    for (int px = 0; px < v.camera.width; ++px) {
      const std::size_t pixel = std::size_t(py) * std::size_t(v.camera.width) + std::size_t(px);
      const std::uint64_t a = v.offsets[pixel], b = a + v.counts[pixel];
      std::uint64_t k = (a + stride - 1) / stride * stride;
      if (k >= b) continue;
      const GenPixel<SplatReal> gp = gen_pixel(gen, nv, px, py);
      for (; k < b; k += stride, ++n)
        sum += footprint_pixels(frustum_footprint(gp, nv, SplatReal(v.segments[k].t_front), SplatReal(v.segments[k].t_back)),
                                cam.width);
    }
  return n ? sum / double(n) : 0;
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
  const double rays = double(cam.width) * double(cam.height), segs = double(v.segments.size());
  VdiCostEstimate e;
  const double cells = rays * mean_cells_per_ray(v, cam), F = segs * mean_footprint_pixels(v, cam);
  e.march = 1e-9 * (rays * c.per_ray + cells * c.per_cell + F * c.per_fragment);
  e.splat = 1e-9 * (segs * c.per_segment + F * c.per_clip + rays * c.per_pixel);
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
    // On the GPU the march wins everywhere measured (H100, Marschner-Lobb 512^3 at 512^2, gamma
    // 1.5: 0.54 / 0.78 ms at 45 / 90 degrees against 8.6 / 12.3 ms for the CUDA splat), so auto
    // takes it there; the estimate (CPU weights) is still recorded.
    method = gpu ? VdiMethod::March : est.pick();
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
  return img;
}

}  // namespace hpv
