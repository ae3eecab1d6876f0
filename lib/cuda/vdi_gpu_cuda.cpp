// The CUDA VDI drivers (CUDA builds only; vdi_gpu_nocuda.cpp replaces them otherwise): the GPU
// twins of vdi_generate_cpu.cpp and vdi_render_cpu.cpp, with the same validation, views and ray
// parameters, running the kernels of vdi_kernel.cu.
//
// VdiStats: seconds_setup = TF table, views, macrocells, allocations and uploads (host clock);
// seconds_generate = count kernel + the host scan of the counts and the offsets' upload + fill
// kernel; the download of the supersegments afterwards is in neither. samples/shaded are those of
// one pass (the fill pass repeats them exactly).
#include <chrono>
#include <string>
#include <vector>

#include "core/error.h"
#include "cuda/raycast_kernel.h"
#include "cuda/vdi_kernel.h"
#include "render/macrocell.h"
#include "render/render.h"
#include "vdi/vdi.h"
#include "vdi/vdi_march.h"
#include "vdi/vdi_splat.h"

namespace hpv {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

void require_gpu() {
  std::string why;
  if (!gpu_available(&why)) throw Error("--device cuda: " + why);
}

template <class T>
void generate_typed(const Volume<T>& v, const TransferFunction& tf, const Camera& cam, const RenderOptions& o,
                    const VdiOptions& vo, Vdi* vdi, VdiStats* st) {
  const auto t0 = Clock::now();
  require(v.data.size() == v.grid.voxel_count(), "volume", "data size does not match the grid");
  const RayParams p = make_ray_params(v.grid, o);
  const SupersegmentParams sp = supersegment_params(vo);
  const std::size_t pixels = vdi->pixels();

  gpu::DeviceBuffer d_vol(v.data.size() * sizeof(T), "the volume");
  gpu::DeviceBuffer d_counts(pixels * sizeof(std::uint32_t), "the supersegment counts");
  gpu::DeviceBuffer d_offsets(pixels * sizeof(std::uint64_t), "the supersegment offsets");
  gpu::DeviceBuffer d_cnt(gpu::kCounterBytes, "the sample counters");
  d_vol.upload(v.data.data(), v.data.size() * sizeof(T));
  auto view = make_view<T, float>(v, tf);
  view.data = d_vol.as<T>();
  const std::vector<Vec4f> lut = tf.make_lut(kTFLutSize);
  gpu::DeviceBuffer d_lut(lut.size() * sizeof(Vec4f), "the transfer-function table");
  d_lut.upload(lut.data(), lut.size() * sizeof(Vec4f));
  const TFLutView tfv{d_lut.as<Vec4f>(), int(lut.size())};
  const RayGen<float> rg = make_raygen<float>(cam);

  MacrocellView mcv;
  const MacrocellView* mc = nullptr;
  gpu::DeviceBuffer d_mc;
  if (o.skip == Skip::Macrocell) {
    MacrocellGrid grid = build_macrocells(v, o.brick);
    classify_macrocells(grid, tf, lut, double(view.tf_scale), double(view.tf_offset));
    st->transparent_bricks = transparent_fraction(grid);
    mcv = macrocell_view(grid);
    d_mc = gpu::DeviceBuffer(grid.opaque.size(), "the macrocell flags");
    d_mc.upload(grid.opaque.data(), grid.opaque.size());
    mcv.opaque = d_mc.as<std::uint8_t>();
    mc = &mcv;
  }
  st->seconds_setup = seconds_since(t0);

  const gpu::VdiGenResult r1 =
      gpu::vdi_count<T>(view, tfv, rg, p, sp, mc, d_counts.as<std::uint32_t>(), d_cnt.get());
  const auto t_scan = Clock::now();
  vdi->counts.resize(pixels);
  d_counts.download(vdi->counts.data(), pixels * sizeof(std::uint32_t));
  vdi->offsets = offsets_from_counts(vdi->counts);
  const std::size_t total = pixels ? std::size_t(vdi->offsets.back() + vdi->counts.back()) : 0;
  d_offsets.upload(vdi->offsets.data(), pixels * sizeof(std::uint64_t));
  gpu::DeviceBuffer d_segs(total * sizeof(Supersegment), "the " + std::to_string(total) + " supersegments");
  const double scan_seconds = seconds_since(t_scan);
  const gpu::VdiGenResult r2 = gpu::vdi_fill<T>(view, tfv, rg, p, sp, mc, d_offsets.as<std::uint64_t>(),
                                                d_segs.as<Supersegment>(), d_cnt.get());
  if (r2.samples != r1.samples)
    throw Error("CUDA VDI: the fill pass took " + std::to_string(r2.samples) + " samples, the count pass " +
                std::to_string(r1.samples));
  vdi->segments.resize(total);
  d_segs.download(vdi->segments.data(), total * sizeof(Supersegment));
  st->seconds_generate = r1.seconds + scan_seconds + r2.seconds;
  st->samples = r1.samples;
  st->shaded = r1.shaded;
}

}  // namespace

Vdi generate_vdi_gpu(const AnyVolume& vol, const TransferFunction& tf, const Camera& cam, const RenderOptions& opts,
                     const VdiOptions& vo, VdiStats* stats) {
  const RenderOptions o = begin_vdi_generation(tf, cam, opts, vo);
  require_gpu();
  VdiStats local;
  VdiStats* st = stats ? stats : &local;
  *st = VdiStats();
  st->device = gpu::device_name();
  st->rays = std::uint64_t(cam.width) * std::uint64_t(cam.height);
  Vdi vdi;
  vdi.camera = cam;
  vdi.box_min = grid_of(vol).box_min();
  vdi.box_max = grid_of(vol).box_max();
  vdi.half = vo.half;
  vdi.parameters = vdi_parameters_json(tf, o, vo);
  std::visit([&](const auto& v) { generate_typed(v, tf, cam, o, vo, &vdi, st); }, vol);
  return vdi;
}

namespace {

// A VDI in device memory, and the view of it the kernels take.
struct DeviceVdi {
  gpu::DeviceBuffer off, cnt, segs, sigma;
  VdiView<float> view;
};

DeviceVdi upload_vdi(const Vdi& v) {
  DeviceVdi d;
  const std::size_t pixels = v.pixels();
  d.off = gpu::DeviceBuffer(pixels * sizeof(std::uint64_t), "the VDI offsets");
  d.cnt = gpu::DeviceBuffer(pixels * sizeof(std::uint32_t), "the VDI counts");
  d.segs = gpu::DeviceBuffer(v.segments.size() * sizeof(Supersegment),
                             "the VDI's " + std::to_string(v.segments.size()) + " supersegments");
  const std::vector<float> sigma = vdi_extinction(v);
  d.sigma = gpu::DeviceBuffer(sigma.size() * sizeof(float), "the supersegments' extinction");
  d.off.upload(v.offsets.data(), pixels * sizeof(std::uint64_t));
  d.cnt.upload(v.counts.data(), pixels * sizeof(std::uint32_t));
  d.segs.upload(v.segments.data(), v.segments.size() * sizeof(Supersegment));
  d.sigma.upload(sigma.data(), sigma.size() * sizeof(float));
  d.view.offsets = d.off.as<std::uint64_t>();
  d.view.counts = d.cnt.as<std::uint32_t>();
  d.view.segs = d.segs.as<Supersegment>();
  d.view.sigma = d.sigma.as<float>();
  d.view.gen = make_raygen<float>(v.camera);
  return d;
}

// Checks, stats reset and the device name, shared by both renderers.
VdiRenderStats* begin_gpu_render(const Vdi& v, const Camera& cam, const RenderOptions& o, const char* method,
                                 VdiRenderStats* stats, VdiRenderStats* local) {
  begin_vdi_render(v, cam, o);
  require_gpu();
  VdiRenderStats* st = stats ? stats : local;
  *st = VdiRenderStats();
  st->method = method;
  st->device = gpu::device_name();
  st->rays = std::uint64_t(cam.width) * std::uint64_t(cam.height);
  return st;
}

}  // namespace

Image render_vdi_gpu(const Vdi& v, const Camera& cam, const RenderOptions& o, VdiRenderStats* stats) {
  VdiRenderStats local;
  VdiRenderStats* st = begin_gpu_render(v, cam, o, "march", stats, &local);
  const auto t0 = Clock::now();
  const std::size_t out_pixels = std::size_t(cam.width) * std::size_t(cam.height);
  const DeviceVdi d = upload_vdi(v);
  gpu::DeviceBuffer d_img(out_pixels * 4 * sizeof(float), "the image");
  gpu::DeviceBuffer d_counters(gpu::kCounterBytes, "the counters");
  const RayGen<float> rg = make_raygen<float>(cam);
  const RayParams p = vdi_ray_params(v, o);
  st->seconds_setup = seconds_since(t0);

  const gpu::VdiRenderResult r = gpu::vdi_render(d.view, rg, p, d_img.as<float>(), d_counters.get());
  st->seconds_render = r.seconds;
  st->cells = r.cells;
  st->composited = r.composited;
  Image img(cam.width, cam.height);
  d_img.download(img.rgba.data(), out_pixels * 4 * sizeof(float));
  return img;
}

Image render_vdi_splat_gpu(const Vdi& v, const Camera& cam, const RenderOptions& o, VdiRenderStats* stats) {
  VdiRenderStats local;
  VdiRenderStats* st = begin_gpu_render(v, cam, o, "splat", stats, &local);
  const auto t0 = Clock::now();
  const std::size_t out_pixels = std::size_t(cam.width) * std::size_t(cam.height);
  const DeviceVdi d = upload_vdi(v);
  gpu::DeviceBuffer d_img(out_pixels * 4 * sizeof(float), "the image");
  const RayParams p = vdi_ray_params(v, o);
  st->seconds_setup = seconds_since(t0);

  const gpu::VdiSplatResult r =
      gpu::vdi_splat(d.view, v.pixels(), v.segments.size(), make_raygen<SplatReal>(v.camera), make_raygen<SplatReal>(cam),
                     p, splat_min_z<SplatReal>(v.box_min, v.box_max), d_img.as<float>());
  st->seconds_render = r.seconds;
  st->bin_entries = r.bin_entries;
  st->clip_tests = r.clip_tests;
  st->fragments = r.fragments;
  st->composited = r.composited;
  Image img(cam.width, cam.height);
  d_img.download(img.rgba.data(), out_pixels * 4 * sizeof(float));
  return img;
}

}  // namespace hpv
