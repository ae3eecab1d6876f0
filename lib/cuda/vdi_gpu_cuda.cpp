// The CUDA VDI drivers (CUDA builds only; vdi_gpu_nocuda.cpp replaces them otherwise): the GPU
// twins of vdi_generate_cpu.cpp and vdi_render_cpu.cpp, with the same validation, views and ray
// parameters, running the kernels of vdi_kernel.cu.
//
// VdiStats: seconds_setup = TF table, views, macrocells, allocations and uploads (host clock);
// seconds_generate = from the generation kernel's launch to the end of the last kernel (events):
// the one raycast writing into per-pixel budgets, the device scan, the read-back of the total,
// the allocation of the lists, the packing kernel and the re-march of overflowing rays; the
// download of the arrays afterwards is not in it. samples/shaded count every ray marched,
// re-marched ones included (overflow_rays of them).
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
#include "core/timing.h"

namespace hpv {

namespace {

using Clock = std::chrono::steady_clock;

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
  gpu::DeviceBuffer d_wide(pixels * sizeof(std::uint64_t), "the widened counts");
  gpu::DeviceBuffer d_offsets(pixels * sizeof(std::uint64_t), "the supersegment offsets");
  gpu::DeviceBuffer d_overflow((pixels + 1) * sizeof(std::uint32_t), "the overflow list");
  gpu::DeviceBuffer d_cnt(gpu::kCounterBytes, "the sample counters");
  const std::size_t scan_bytes = gpu::vdi_scan_temp_bytes(pixels);
  gpu::DeviceBuffer d_scan(scan_bytes, "the scan's temporary storage");
  const std::uint32_t budget = gpu::vdi_budget(pixels, sp, vo.gpu_budget);
  gpu::DeviceBuffer d_slots(std::size_t(budget) * pixels * sizeof(Supersegment),
                            "the budget of " + std::to_string(budget) + " supersegments per pixel");
  gpu::DeviceBuffer d_summary(2 * sizeof(std::uint64_t), "the generation summary");
  // The lists' storage, as large as the budget so that the generation need not allocate (a
  // cudaMalloc between the scan and the packing); only lists that overflow can need more.
  gpu::DeviceBuffer d_segs(std::size_t(budget) * pixels * sizeof(Supersegment), "the supersegment lists");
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

  gpu::VdiGenBuffers b;
  b.budget = budget;
  b.counts = d_counts.as<std::uint32_t>();
  b.wide = d_wide.as<std::uint64_t>();
  b.offsets = d_offsets.as<std::uint64_t>();
  b.slots = d_slots.as<Supersegment>();
  b.overflow = d_overflow.as<std::uint32_t>();
  b.summary = d_summary.as<std::uint64_t>();
  b.scan_temp = d_scan.get();
  b.scan_temp_bytes = scan_bytes;
  b.counters = d_cnt.get();
  const gpu::VdiGenResult r = gpu::vdi_generate<T>(view, tfv, rg, p, sp, mc, b, [&](std::size_t n) {
    if (n * sizeof(Supersegment) > d_segs.size())
      d_segs = gpu::DeviceBuffer(n * sizeof(Supersegment), "the " + std::to_string(n) + " supersegments");
    return d_segs.as<Supersegment>();
  }, gpu::launch_config_from_env());
  vdi->counts.resize(pixels);
  d_counts.download(vdi->counts.data(), pixels * sizeof(std::uint32_t));
  vdi->offsets.resize(pixels);
  d_offsets.download(vdi->offsets.data(), pixels * sizeof(std::uint64_t));
  vdi->segments.resize(std::size_t(r.total));
  d_segs.download(vdi->segments.data(), std::size_t(r.total) * sizeof(Supersegment));
  st->seconds_generate = r.seconds;
  st->seconds_march = r.seconds_march;
  st->budget = budget;
  st->overflow_rays = r.overflow_rays;
  st->samples = r.samples;
  st->shaded = r.shaded;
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
  gpu::DeviceBuffer off, cnt, segs, sigma, heads;
  gpu::DeviceBuffer skip[kVdiSkipLevels];
  VdiView<MarchReal> view;
};

// The lists, their extinction and the generating camera, which both renderers read, plus how a
// pixel finds its list: the heads (vdi_cell_heads) for the march, offsets and counts for the
// splat.
enum class ListIndex { Heads, OffsetsAndCounts };

DeviceVdi upload_vdi(const Vdi& v, ListIndex index) {
  DeviceVdi d;
  const std::size_t pixels = v.pixels();
  d.segs = gpu::DeviceBuffer(v.segments.size() * sizeof(Supersegment),
                             "the VDI's " + std::to_string(v.segments.size()) + " supersegments");
  const std::vector<float> sigma = vdi_extinction(v);
  d.sigma = gpu::DeviceBuffer(sigma.size() * sizeof(float), "the supersegments' extinction");
  d.segs.upload(v.segments.data(), v.segments.size() * sizeof(Supersegment));
  d.sigma.upload(sigma.data(), sigma.size() * sizeof(float));
  d.view.segs = d.segs.as<Supersegment>();
  d.view.sigma = d.sigma.as<float>();
  d.view.gen = make_raygen<MarchReal>(v.camera);
  if (index == ListIndex::Heads) {
    const std::vector<VdiCellHead> heads = vdi_cell_heads(v);
    d.heads = gpu::DeviceBuffer(heads.size() * sizeof(VdiCellHead), "the VDI's list heads");
    d.heads.upload(heads.data(), heads.size() * sizeof(VdiCellHead));
    d.view.heads = d.heads.as<VdiCellHead>();
  } else {
    d.off = gpu::DeviceBuffer(pixels * sizeof(std::uint64_t), "the VDI offsets");
    d.cnt = gpu::DeviceBuffer(pixels * sizeof(std::uint32_t), "the VDI counts");
    d.off.upload(v.offsets.data(), pixels * sizeof(std::uint64_t));
    d.cnt.upload(v.counts.data(), pixels * sizeof(std::uint32_t));
    d.view.offsets = d.off.as<std::uint64_t>();
    d.view.counts = d.cnt.as<std::uint32_t>();
  }
  return d;
}

// The march's skipping pyramid (vdi_skip_pyramid) in device memory, into d's view.
void upload_skip_pyramid(const Vdi& v, DeviceVdi* d) {
  const VdiSkipPyramid p = vdi_skip_pyramid(v);
  for (int l = 1; l < kVdiSkipLevels; ++l) {  // level 0 only builds level 1 (VdiSkip::on)
    const std::size_t bytes = p.level[l].size() * sizeof(VdiDepthRange);
    d->skip[l] = gpu::DeviceBuffer(bytes, "the VDI's skipping pyramid");
    d->skip[l].upload(p.level[l].data(), bytes);
    d->view.skip.range[l] = d->skip[l].as<VdiDepthRange>();
    d->view.skip.blocks_x[l] = p.blocks_x[l];
  }
  d->view.skip.bin_origin = p.bin_origin;
  d->view.skip.bin_scale = p.bin_scale;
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
  DeviceVdi d = upload_vdi(v, ListIndex::Heads);
  st->skipping = vdi_march_skips(true);
  if (st->skipping) upload_skip_pyramid(v, &d);
  gpu::DeviceBuffer d_img(out_pixels * 4 * sizeof(float), "the image");
  gpu::DeviceBuffer d_counters(gpu::kCounterBytes, "the counters");
  const RayGen<MarchReal> rg = make_raygen<MarchReal>(cam);
  const RayParams p = vdi_ray_params(v, o);
  st->seconds_setup = seconds_since(t0);

  const gpu::VdiRenderResult r = gpu::vdi_render(d.view, rg, p, d_img.as<float>(), d_counters.get());
  st->seconds_render = r.seconds;
  st->steps = r.steps;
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
  const DeviceVdi d = upload_vdi(v, ListIndex::OffsetsAndCounts);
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
