// The OpenMP frustum-splatting VDI renderer (the method: vdi_splat.h).
//
// Two phases, both independent of the thread count:
//  1. Binning: the supersegments, in index order, split into fixed bands of generating rows;
//     each band (in parallel) lists the output tiles every supersegment's footprint touches.
//     The bands' lists are then scattered into one bin per tile, in band order, so every bin
//     holds its supersegments in index order.
//  2. Per tile (in parallel, dynamic): every binned supersegment is clipped against the tile's
//     pixels its footprint covers; the fragments are grouped by pixel, sorted front to back by
//     fragment_before and composited. Only one tile's fragments exist per thread at a time.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <vector>

#include "core/error.h"
#include "vdi/vdi.h"
#include "vdi/vdi_splat.h"
#include "vdi/vdi_tiles.h"

namespace hpv {

namespace {

using Clock = std::chrono::steady_clock;

// Bands of generating rows for the binning pass: fixed (not per thread), so that the bins'
// order is the same whatever the thread count.
constexpr int kBinBands = 64;

// A supersegment binned to a tile: its index and its generating pixel (row-major).
struct BinRef {
  std::uint32_t seg, pixel;
};

// Everything the per-tile pass reads.
struct SplatScene {
  const Vdi* vdi;
  const float* sigma;
  RayGen<SplatReal> gen, rg;
  SplatView<SplatReal> nv;
  RayParams p;
  int tile, tiles_x, tiles_y;
};

// Tiles per supersegment, in index order: one list of (tile, BinRef) per band of generating rows.
struct BandBins {
  std::vector<std::uint32_t> tile;
  std::vector<BinRef> ref;
};

BandBins bin_band(const SplatScene& sc, int row0, int row1) {
  BandBins b;
  const Vdi& v = *sc.vdi;
  for (int py = row0; py < row1; ++py)
    for (int px = 0; px < v.camera.width; ++px) {
      const std::size_t pixel = std::size_t(py) * std::size_t(v.camera.width) + std::size_t(px);
      if (v.counts[pixel] == 0) continue;
      const GenPixel<SplatReal> gp = gen_pixel(sc.gen, sc.nv, px, py);
      for (std::uint32_t k = 0; k < v.counts[pixel]; ++k) {
        const std::uint64_t seg = v.offsets[pixel] + k;
        const Supersegment& s = v.segments[seg];
        const Footprint<SplatReal> fp = frustum_footprint(gp, sc.nv, SplatReal(s.t_front), SplatReal(s.t_back));
        for_each_footprint_tile(fp, sc.rg.width, sc.tile, sc.tiles_x, [&](int t) {
          b.tile.push_back(std::uint32_t(t));
          b.ref.push_back(BinRef{std::uint32_t(seg), std::uint32_t(pixel)});
        });
      }
    }
  return b;
}

// The per-tile bins: bins[start[t], start[t + 1]) is tile t's, in supersegment order.
struct TileBins {
  std::vector<std::uint64_t> start;
  std::vector<BinRef> refs;
};

TileBins bin_supersegments(const SplatScene& sc) {
  const int H = sc.vdi->camera.height, nb = std::min(H, kBinBands);
  const std::size_t ntiles = std::size_t(sc.tiles_x) * std::size_t(sc.tiles_y);
  std::vector<BandBins> bands(static_cast<std::size_t>(nb));
#pragma omp parallel for schedule(dynamic, 1)
  for (int b = 0; b < nb; ++b) bands[std::size_t(b)] = bin_band(sc, int(std::int64_t(H) * b / nb), int(std::int64_t(H) * (b + 1) / nb));
  // Counts per (band, tile), scanned tile-major so that each tile's bin lists the bands in order.
  std::vector<std::uint64_t> at(std::size_t(nb) * ntiles, 0);
  for (int b = 0; b < nb; ++b)
    for (std::uint32_t t : bands[std::size_t(b)].tile) ++at[std::size_t(b) * ntiles + t];
  TileBins bins;
  bins.start.assign(ntiles + 1, 0);
  std::uint64_t sum = 0;
  for (std::size_t t = 0; t < ntiles; ++t) {
    bins.start[t] = sum;
    for (int b = 0; b < nb; ++b) {
      const std::uint64_t c = at[std::size_t(b) * ntiles + t];
      at[std::size_t(b) * ntiles + t] = sum;
      sum += c;
    }
  }
  bins.start[ntiles] = sum;
  bins.refs.resize(sum);
#pragma omp parallel for schedule(dynamic, 1)
  for (int b = 0; b < nb; ++b) {
    std::uint64_t* next = &at[std::size_t(b) * ntiles];
    const BandBins& bb = bands[std::size_t(b)];
    for (std::size_t i = 0; i < bb.tile.size(); ++i) bins.refs[next[bb.tile[i]]++] = bb.ref[i];
  }
  return bins;
}

// A fragment and the tile-local pixel it belongs to.
struct TileFragment {
  SplatFragment f;
  std::uint32_t pixel;
};

// pyramid_of of a pixel that no supersegment has reached yet in this tile (its ray not set up).
constexpr std::uint32_t kNoPyramid = std::numeric_limits<std::uint32_t>::max();

// Per-thread scratch of the tile pass, reused from tile to tile.
struct TileScratch {
  std::vector<SplatRay<SplatReal>> rays;         // per pixel, set up when first needed: ...
  std::vector<PyramidClip<SplatReal>> pyramid;   // ... the clip to the pyramid of ...
  std::vector<std::uint32_t> pyramid_of;         // ... this generating pixel (or kNoPyramid)
  std::vector<TileFragment> frags;
  std::vector<SplatFragment> sorted;
  std::vector<std::uint32_t> first;
};

// Clips every supersegment of tile r's bin against the pixels its footprint covers there.
void tile_fragments(const SplatScene& sc, const TileBins& bins, const TileRect& r, TileScratch* ts,
                    VdiRenderStats* st) {
  const Vdi& v = *sc.vdi;
  const int tw = r.x1 - r.x0;
  ts->frags.clear();
  GenPixel<SplatReal> gp;
  std::uint32_t gp_pixel = std::numeric_limits<std::uint32_t>::max();
  for (std::uint64_t i = bins.start[std::size_t(r.index)]; i < bins.start[std::size_t(r.index) + 1]; ++i) {
    const BinRef b = bins.refs[i];
    if (b.pixel != gp_pixel) {  // a list's supersegments are binned consecutively: one pyramid each
      gp_pixel = b.pixel;
      gp = gen_pixel(sc.gen, sc.nv, int(b.pixel % std::uint32_t(v.camera.width)),
                     int(b.pixel / std::uint32_t(v.camera.width)));
    }
    const Supersegment& s = v.segments[b.seg];
    const SegFrustum<SplatReal> fr = seg_frustum(gp, s);
    const Footprint<SplatReal> fp = frustum_footprint(gp, sc.nv, SplatReal(s.t_front), SplatReal(s.t_back));
    for (int y = std::max(fp.row0, r.y0); y <= std::min(fp.row1, r.y1 - 1); ++y) {
      int x0, x1;
      if (!footprint_columns(fp, sc.rg.width, y, y, &x0, &x1)) continue;
      for (int x = std::max(x0, r.x0); x <= std::min(x1, r.x1 - 1); ++x) {
        const std::uint32_t lp = std::uint32_t((y - r.y0) * tw + (x - r.x0));
        SplatReal s_in, s_out;
        ++st->clip_tests;
        if (ts->pyramid_of[lp] != b.pixel) {
          // Rays are set up lazily: the background, which no footprint covers, needs none.
          if (ts->pyramid_of[lp] == kNoPyramid) ts->rays[lp] = splat_ray(sc.gen, sc.rg, sc.p, x, y);
          ts->pyramid_of[lp] = b.pixel;
          ts->pyramid[lp] = clip_to_pyramid(gp.pb, gp.oc, gp.dc, ts->rays[lp]);
        }
        if (clip_to_depths(ts->pyramid[lp], fr.tf, fr.tb, &s_in, &s_out))
          ts->frags.push_back(TileFragment{SplatFragment{float(s_in), float(s_out - s_in), b.seg}, lp});
      }
    }
  }
  st->fragments += ts->frags.size();
}

// Groups the tile's fragments by pixel (a counting sort keeps the emission order), sorts each
// pixel's front to back and composites them into the image.
void composite_tile(const SplatScene& sc, const TileRect& r, TileScratch* ts, Image* img, VdiRenderStats* st) {
  const int tw = r.x1 - r.x0, np = tw * (r.y1 - r.y0);
  ts->first.assign(std::size_t(np) + 1, 0);
  for (const TileFragment& f : ts->frags) ++ts->first[f.pixel + 1];
  for (int i = 0; i < np; ++i) ts->first[std::size_t(i) + 1] += ts->first[std::size_t(i)];
  ts->sorted.resize(ts->frags.size());
  {
    std::vector<std::uint32_t> next(ts->first.begin(), ts->first.end() - 1);
    for (const TileFragment& f : ts->frags) ts->sorted[next[f.pixel]++] = f.f;
  }
  for (int lp = 0; lp < np; ++lp) {
    SplatFragment* a = ts->sorted.data() + ts->first[std::size_t(lp)];
    const int n = int(ts->first[std::size_t(lp) + 1] - ts->first[std::size_t(lp)]);
    sort_fragments(a, n);
    const Vec4f c = composite_fragments<float>(a, n, sc.vdi->segments.data(), sc.sigma, sc.p, &st->composited);
    float* px = img->pixel(r.x0 + lp % tw, r.y0 + lp / tw);
    px[0] = c.x;
    px[1] = c.y;
    px[2] = c.z;
    px[3] = c.w;
  }
}

void render_tile(const SplatScene& sc, const TileBins& bins, const TileRect& r, TileScratch* ts, Image* img,
                 VdiRenderStats* st) {
  const std::size_t np = std::size_t((r.x1 - r.x0) * (r.y1 - r.y0));
  ts->rays.resize(np);
  ts->pyramid.resize(np);
  ts->pyramid_of.assign(np, kNoPyramid);
  tile_fragments(sc, bins, r, ts, st);
  composite_tile(sc, r, ts, img, st);
}

}  // namespace

Image render_vdi_splat_cpu(const Vdi& v, const Camera& cam, const RenderOptions& o, VdiRenderStats* stats) {
  begin_vdi_render(v, cam, o);
  require(v.segments.size() < std::numeric_limits<std::uint32_t>::max() &&
              v.pixels() < std::numeric_limits<std::uint32_t>::max(),
          "--vdi-method splat", "supports up to 2^32 - 1 supersegments and generating pixels");
  VdiRenderStats local;
  VdiRenderStats* st = stats ? stats : &local;
  *st = VdiRenderStats();
  st->method = "splat";
  st->threads = vdi_threads(o.threads);
  st->device = "cpu (" + std::to_string(st->threads) + " threads)";
  st->rays = std::uint64_t(cam.width) * std::uint64_t(cam.height);

  const auto t0 = Clock::now();
  const std::vector<float> sigma = vdi_extinction(v);
  const RayGen<SplatReal> rg = make_raygen<SplatReal>(cam);
  SplatScene sc{&v, sigma.data(), make_raygen<SplatReal>(v.camera), rg,
                splat_view(rg, splat_min_z<SplatReal>(v.box_min, v.box_max)),
                vdi_ray_params(v, o), o.tile, (cam.width + o.tile - 1) / o.tile, (cam.height + o.tile - 1) / o.tile};
  st->seconds_setup = vdi_seconds_since(t0);

  const auto t1 = Clock::now();
  const TileBins bins = bin_supersegments(sc);
  st->bin_entries = bins.refs.size();
  Image img(cam.width, cam.height);
  std::vector<VdiRenderStats> tile_stats(std::size_t(tile_count(cam.width, cam.height, o.tile)));
  std::vector<TileScratch> scratch(static_cast<std::size_t>(omp_get_max_threads()));
  parallel_tiles(cam.width, cam.height, o.tile, o.progress, "render", [&](const TileRect& r) {
    render_tile(sc, bins, r, &scratch[std::size_t(omp_get_thread_num())], &img, &tile_stats[std::size_t(r.index)]);
  });
  st->seconds_render = vdi_seconds_since(t1);
  for (const VdiRenderStats& ts : tile_stats) {
    st->clip_tests += ts.clip_tests;
    st->fragments += ts.fragments;
    st->composited += ts.composited;
  }
  return img;
}

}  // namespace hpv
