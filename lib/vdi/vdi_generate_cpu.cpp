// The OpenMP VDI generator: one pass over tiles, each appending its pixels' supersegments to its
// own list (generate_supersegments, the per-ray code the CUDA kernels call too), then a scan of
// the per-pixel counts and a copy into row-major pixel order. One pass with a copy beats
// the GPU's count-then-fill here: a second raycast costs far more than moving 24 bytes per
// supersegment.
#include <algorithm>
#include <chrono>

#include "core/error.h"
#include "render/macrocell.h"
#include "vdi/vdi.h"
#include "vdi/vdi_tiles.h"

namespace hpv {

namespace {

using Clock = std::chrono::steady_clock;

// Appends a ray's supersegments to its tile's list and counts them.
struct ListSink {
  std::vector<Supersegment>* out;
  std::uint32_t n = 0;
  void emit(const Supersegment& s) {
    out->push_back(s);
    ++n;
  }
};

// Appends the tiles' lists to vdi->segments in row-major pixel order (counts and offsets
// already computed), freeing them. Serial appends into reserved storage: a parallel scatter
// needs the array sized first, and std::vector's value-initialization of it cost more (3 % of a
// Marschner-Lobb 128^3 generation at 512^2, gamma 0.15) than the copy itself.
void gather_tiles(std::vector<std::vector<Supersegment>>& tile_segs, int width, int height, int tile, Vdi* vdi) {
  const int n = tile_count(width, height, tile);
  std::vector<std::size_t> cursor(std::size_t(n), 0);
  vdi->segments.clear();
  vdi->segments.reserve(vdi->counts.empty() ? 0 : std::size_t(vdi->offsets.back() + vdi->counts.back()));
  for (int y = 0; y < height; ++y)
    for (int x0 = 0; x0 < width; x0 += tile) {
      const int t = tile_index(x0, y, width, tile);
      const TileRect r = tile_rect(t, width, height, tile);
      std::size_t c = 0;
      for (int x = r.x0; x < r.x1; ++x) c += vdi->counts[std::size_t(y) * std::size_t(width) + std::size_t(x)];
      const Supersegment* src = tile_segs[std::size_t(t)].data() + cursor[std::size_t(t)];
      vdi->segments.insert(vdi->segments.end(), src, src + c);
      cursor[std::size_t(t)] += c;
      if (r.y1 == y + 1 && x0 + tile >= width) {
        // The last pixel row of this row of tiles: its lists are all copied.
        for (int tx = 0; tx < width; tx += tile)
          std::vector<Supersegment>().swap(tile_segs[std::size_t(tile_index(tx, y, width, tile))]);
      }
    }
}

template <class T>
void generate_typed(const Volume<T>& v, const TransferFunction& tf, const Camera& cam, const RenderOptions& o,
                    const VdiOptions& vo, Vdi* vdi, VdiStats* st, Image* direct) {
  const auto t0 = Clock::now();
  const RayParams p = make_ray_params(v.grid, o);
  const SupersegmentParams sp = supersegment_params(vo);
  const std::vector<Vec4f> lut = tf.make_lut(kTFLutSize);
  const TFLutView tfv{lut.data(), kTFLutSize};
  const auto view = make_view<T, float>(v, tf);
  const RayGen<float> rg = make_raygen<float>(cam);
  MacrocellGrid grid;
  MacrocellView mcv;
  const MacrocellView* mc = nullptr;
  if (o.skip == Skip::Macrocell) {
    grid = build_macrocells(v, o.brick);
    classify_macrocells(grid, tf, lut, double(view.tf_scale), double(view.tf_offset));
    st->transparent_bricks = transparent_fraction(grid);
    mcv = macrocell_view(grid);
    mc = &mcv;
  }
  st->seconds_setup = vdi_seconds_since(t0);

  const auto t1 = Clock::now();
  const int W = cam.width, H = cam.height;
  const int ntiles = tile_count(W, H, o.tile);
  std::vector<std::vector<Supersegment>> tile_segs(static_cast<std::size_t>(ntiles));
  std::vector<RayStats> tile_stats(static_cast<std::size_t>(ntiles));
  vdi->counts.assign(vdi->pixels(), 0);
  parallel_tiles(W, H, o.tile, o.progress, "vdigen", [&](const TileRect& r) {
    ListSink sink{&tile_segs[std::size_t(r.index)]};
    sink.out->reserve(std::size_t(r.x1 - r.x0) * std::size_t(r.y1 - r.y0) * 2);
    RayStats* rs = &tile_stats[std::size_t(r.index)];
    for (int y = r.y0; y < r.y1; ++y)
      for (int x = r.x0; x < r.x1; ++x) {
        Vec3f ro, rd;
        rg.ray(x, y, &ro, &rd);
        sink.n = 0;
        if (!direct) {
          generate_supersegments<float, false>(view, tfv, mc, ro, rd, p, sp, sink, rs);
        } else {
          const Vec4f c = generate_supersegments<float>(view, tfv, mc, ro, rd, p, sp, sink, rs);
          float* px = direct->pixel(x, y);
          px[0] = c.x;
          px[1] = c.y;
          px[2] = c.z;
          px[3] = c.w;
        }
        vdi->counts[std::size_t(y) * std::size_t(W) + std::size_t(x)] = sink.n;
      }
  });
  vdi->offsets = offsets_from_counts(vdi->counts);
  gather_tiles(tile_segs, W, H, o.tile, vdi);
  st->seconds_generate = vdi_seconds_since(t1);
  for (const RayStats& rs : tile_stats) {
    st->samples += rs.samples;
    st->shaded += rs.shaded;
  }
}

}  // namespace

Vdi generate_vdi_cpu(const AnyVolume& vol, const TransferFunction& tf, const Camera& cam, const RenderOptions& opts,
                     const VdiOptions& vo, VdiStats* stats, Image* direct) {
  const RenderOptions o = begin_vdi_generation(tf, cam, opts, vo);
  VdiStats local;
  VdiStats* st = stats ? stats : &local;
  *st = VdiStats();
  st->threads = vdi_threads(o.threads);
  st->device = "cpu (" + std::to_string(st->threads) + " threads)";
  st->rays = std::uint64_t(cam.width) * std::uint64_t(cam.height);
  Vdi vdi;
  vdi.camera = cam;
  vdi.box_min = grid_of(vol).box_min();
  vdi.box_max = grid_of(vol).box_max();
  vdi.half = vo.half;
  vdi.parameters = vdi_parameters_json(tf, o, vo);
  if (direct) *direct = Image(cam.width, cam.height);
  std::visit([&](const auto& v) { generate_typed(v, tf, cam, o, vo, &vdi, st, direct); }, vol);
  return vdi;
}

}  // namespace hpv
