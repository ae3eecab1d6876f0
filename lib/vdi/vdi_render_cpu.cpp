// The OpenMP VDI renderer: tiles of new rays, each marched through the VDI's grid of lists by
// march_vdi_ray (lib/vdi/vdi_march.h), the function the CUDA kernel calls too.
#include <chrono>

#include "core/error.h"
#include "vdi/vdi.h"
#include "vdi/vdi_march.h"
#include "vdi/vdi_tiles.h"

namespace hpv {

namespace {

using Clock = std::chrono::steady_clock;

}  // namespace

RayParams vdi_ray_params(const Vdi& v, const RenderOptions& o) {
  RayParams p;
  p.ert = o.ert;
  p.background = o.background;
  p.box_min = v.box_min;
  p.box_max = v.box_max;
  return p;
}

void begin_vdi_render(const Vdi& v, const Camera& cam, const RenderOptions& o) {
  validate_render_options(o);
  cam.validate("camera");
  require(!o.reference, "--reference", "does not apply to VDI rendering");
  require(v.offsets.size() == v.pixels() && v.counts.size() == v.pixels(), "VDI",
          "offsets and counts must hold one entry per generating pixel");
}

Image render_vdi_cpu(const Vdi& v, const Camera& cam, const RenderOptions& o, VdiRenderStats* stats) {
  begin_vdi_render(v, cam, o);
  VdiRenderStats local;
  VdiRenderStats* st = stats ? stats : &local;
  *st = VdiRenderStats();
  st->method = "march";
  st->threads = vdi_threads(o.threads);
  st->device = "cpu (" + std::to_string(st->threads) + " threads)";
  st->rays = std::uint64_t(cam.width) * std::uint64_t(cam.height);

  const auto t0 = Clock::now();
  VdiView<MarchReal> view;
  const std::vector<VdiCellHead> heads = vdi_cell_heads(v);
  view.heads = heads.data();
  view.segs = v.segments.data();
  const std::vector<float> sigma = vdi_extinction(v);
  view.sigma = sigma.data();
  st->skipping = vdi_march_skips(false);
  const VdiSkipPyramid pyramid = st->skipping ? vdi_skip_pyramid(v) : VdiSkipPyramid{};
  if (st->skipping) view.skip = skip_view(pyramid);
  view.gen = make_raygen<MarchReal>(v.camera);
  const RayGen<MarchReal> rg = make_raygen<MarchReal>(cam);
  const RayParams p = vdi_ray_params(v, o);
  st->seconds_setup = vdi_seconds_since(t0);

  const auto t1 = Clock::now();
  Image img(cam.width, cam.height);
  std::vector<VdiRayStats> tile_stats(std::size_t(tile_count(cam.width, cam.height, o.tile)));
  parallel_tiles(cam.width, cam.height, o.tile, o.progress, "render", [&](const TileRect& r) {
    VdiRayStats* rs = &tile_stats[std::size_t(r.index)];
    for (int y = r.y0; y < r.y1; ++y)
      for (int x = r.x0; x < r.x1; ++x) {
        Vec3<MarchReal> ro, rd;
        rg.ray(x, y, &ro, &rd);
        const Vec4<MarchReal> c = march_vdi_ray<MarchReal>(view, ro, rd, p, rs);
        float* px = img.pixel(x, y);
        px[0] = float(c.x);
        px[1] = float(c.y);
        px[2] = float(c.z);
        px[3] = float(c.w);
      }
  });
  st->seconds_render = vdi_seconds_since(t1);
  for (const VdiRayStats& rs : tile_stats) {
    st->steps += rs.steps;
    st->cells += rs.cells;
    st->composited += rs.composited;
  }
  return img;
}

}  // namespace hpv
