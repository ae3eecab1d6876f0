// The OpenMP frustum-splatting VDI renderer (the method: vdi_splat.h).
//
// The unit of work is a run: consecutive supersegments of one list (one generating pixel) whose
// gaps project to at most kRunGapPixels in the new view. A run's supersegments are slices of
// one pyramid, so the frustum between the run's first front and last back depth contains them
// all: its footprint is computed once for the run, and each pixel it covers clips its ray to the
// pyramid once and then only to the depth planes of the run's supersegments its depth range
// meets (depth_candidates). Per supersegment (the CUDA kernel's unit) the footprints, their
// per-row column ranges and the pyramid clips were repeated for every supersegment of a list,
// and those were half of a render's time at 90 degrees (bench/RESULTS.md, VDI); by runs the
// render is 1.2-1.3x faster at 45-90 degrees on Shepp-Logan 512^3 (RESULTS.md, "CPU splat by
// runs"), with the same fragments. Splitting at wide gaps keeps a run's footprint from
// covering empty space between its supersegments.
//
// Two phases, both independent of the thread count:
//  1. Binning: the lists, in index order, split into fixed bands of generating rows; each band
//     (in parallel) splits its lists into runs and lists the output tiles every run's footprint
//     touches. The (tile, run) pairs are then sorted, stably, by the run's cell in CellOrder
//     (vdi_splat.h) and then by tile, so every bin holds its runs in visibility order, a cell's
//     runs in list order.
//  2. Per tile (in parallel, dynamic): every binned run, in that order, is clipped against the
//     tile's pixels its footprint covers, and each fragment is composited at once into its
//     pixel; a pixel whose opacity reached ert is skipped from then on. A cell binned with
//     several runs is taken twice: its runs in order for the pixels that see its list from the
//     front, then in reverse for those that see it from behind (CellOrder's rule).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <vector>

#include "core/error.h"
#include "vdi/vdi.h"
#include "vdi/vdi_splat.h"
#include "vdi/vdi_splat_runs.h"
#include "vdi/vdi_tiles.h"

namespace hpv {

namespace {

using Clock = std::chrono::steady_clock;

// Bands of generating rows for the binning pass: fixed (not per thread), so that the bins'
// order is the same whatever the thread count.
constexpr int kBinBands = 64;

// A run binned to a tile: supersegments [seg, seg + count) of generating pixel `pixel`
// (row-major).
struct RunRef {
  std::uint32_t seg, count, pixel;
};

// Everything the per-tile pass reads.
struct SplatScene {
  const Vdi* vdi;
  const float* sigma;
  RayGen<SplatReal> gen, rg;
  SplatView<SplatReal> nv;
  RayParams p;
  int tile, tiles_x, tiles_y;
  CellOrder order;
};

// A footprint's pixel columns [x0, x1] in one row (x0 > x1: none). 16 bits: widths up to
// kMaxCpuSplatWidth (vdi.h).
struct ColRange {
  std::int16_t x0, x1;
};

// A run with its footprint's column range in each of its rows: binning computes them once per
// run, and the tile pass reads them instead of recomputing the footprint and the row's
// columns for every tile the run touches (2.6 tiles per supersegment at 90 degrees on
// Shepp-Logan 512^3; the footprints and the per-row columns were a third of a render).
struct RunSpan {
  RunRef ref;
  int row0, rows;      // rows [row0, row0 + rows)
  std::uint32_t cols;  // their ranges: BandBins::cols[cols, cols + rows)
};

// One band of generating rows: its runs and the (tile, run) pairs they are binned to, in
// supersegment order.
struct BandBins {
  std::vector<RunSpan> runs;
  std::vector<ColRange> cols;
  std::vector<std::uint32_t> tile, run;
};

// Appends run `ref` of gp with its rows to b and bins it to every tile its rows' columns touch.
void bin_run(const SplatScene& sc, const GenPixel<SplatReal>& gp, const Supersegment* list, const RunRef& ref,
             BandBins* b) {
  const Footprint<SplatReal> fp = run_footprint(gp, sc.nv, list, ref.count);
  if (!fp.on_screen && !fp.whole) return;
  const std::uint32_t run = std::uint32_t(b->runs.size());
  b->runs.push_back(RunSpan{ref, fp.row0, fp.row1 - fp.row0 + 1, std::uint32_t(b->cols.size())});
  const int width = sc.rg.width, tile = sc.tile;
  for (int ty = fp.row0 / tile; ty <= fp.row1 / tile; ++ty) {
    int lo = width, hi = -1;  // the columns of the band's rows, for its tiles
    for (int y = std::max(fp.row0, ty * tile); y <= std::min(fp.row1, ty * tile + tile - 1); ++y) {
      int x0 = 1, x1 = 0;
      if (footprint_columns(fp, width, y, y, &x0, &x1)) {
        lo = std::min(lo, x0);
        hi = std::max(hi, x1);
      }
      b->cols.push_back(ColRange{std::int16_t(x0), std::int16_t(x1)});
    }
    for (int tx = lo / tile; hi >= lo && tx <= hi / tile; ++tx) {
      b->tile.push_back(std::uint32_t(ty * sc.tiles_x + tx));
      b->run.push_back(run);
    }
  }
}

BandBins bin_band(const SplatScene& sc, int row0, int row1) {
  BandBins b;
  const Vdi& v = *sc.vdi;
  for (int py = row0; py < row1; ++py)
    for (int px = 0; px < v.camera.width; ++px) {
      const std::size_t pixel = std::size_t(py) * std::size_t(v.camera.width) + std::size_t(px);
      if (v.counts[pixel] == 0) continue;
      const GenPixel<SplatReal> gp = gen_pixel(sc.gen, sc.nv, px, py);
      const Supersegment* list = v.segments.data() + v.offsets[pixel];
      for_each_run(gp, sc.nv, list, v.counts[pixel], [&](std::uint32_t first, std::uint32_t count) {
        bin_run(sc, gp, list + first, RunRef{std::uint32_t(v.offsets[pixel] + first), count, std::uint32_t(pixel)},
                &b);
      });
    }
  return b;
}

// A binned entry: run `run` of band `band`.
struct BinEntry {
  std::uint32_t band, run;
};

// The per-tile bins: refs[start[t], start[t + 1]) is tile t's, in supersegment order.
struct TileBins {
  std::vector<BandBins> bands;
  std::vector<std::uint64_t> start;
  std::vector<BinEntry> refs;
};

// Sorts the bands' (tile, run) pairs into the per-tile bins: stably by the run's CellOrder key,
// then stably by tile (two counting sorts), so each bin lists its runs in visibility order and,
// among equal keys, in supersegment order.
void sort_into_bins(const SplatScene& sc, std::size_t ntiles, TileBins* bins) {
  std::size_t total = 0;
  for (const BandBins& bb : bins->bands) total += bb.tile.size();
  const int gw = sc.vdi->camera.width;
  auto key_of = [&](const BinEntry& e) {
    const std::uint32_t pixel = bins->bands[e.band].runs[e.run].ref.pixel;
    return sc.order.key(int(pixel % std::uint32_t(gw)), int(pixel / std::uint32_t(gw)));
  };
  std::vector<std::uint64_t> at(std::size_t(sc.order.kmax) + 2, 0);
  for (std::uint32_t b = 0; b < bins->bands.size(); ++b)
    for (std::uint32_t i = 0; i < bins->bands[b].tile.size(); ++i) ++at[key_of(BinEntry{b, bins->bands[b].run[i]}) + 1];
  for (std::size_t k = 1; k < at.size(); ++k) at[k] += at[k - 1];
  std::vector<BinEntry> by_key(total);
  std::vector<std::uint32_t> tile_of(total);
  for (std::uint32_t b = 0; b < bins->bands.size(); ++b) {
    const BandBins& bb = bins->bands[b];
    for (std::uint32_t i = 0; i < bb.tile.size(); ++i) {
      const BinEntry e{b, bb.run[i]};
      const std::uint64_t j = at[key_of(e)]++;
      by_key[j] = e;
      tile_of[j] = bb.tile[i];
    }
  }
  bins->start.assign(ntiles + 1, 0);
  for (std::uint32_t t : tile_of) ++bins->start[std::size_t(t) + 1];
  for (std::size_t t = 1; t <= ntiles; ++t) bins->start[t] += bins->start[t - 1];
  std::vector<std::uint64_t> next(bins->start.begin(), bins->start.end() - 1);
  bins->refs.resize(total);
  for (std::size_t j = 0; j < total; ++j) bins->refs[next[tile_of[j]]++] = by_key[j];
}

TileBins bin_runs(const SplatScene& sc) {
  const int H = sc.vdi->camera.height, nb = std::min(H, kBinBands);
  const std::size_t ntiles = std::size_t(sc.tiles_x) * std::size_t(sc.tiles_y);
  TileBins bins;
  bins.bands.resize(static_cast<std::size_t>(nb));
#pragma omp parallel for schedule(dynamic, 1)
  for (int b = 0; b < nb; ++b)
    bins.bands[std::size_t(b)] = bin_band(sc, int(std::int64_t(H) * b / nb), int(std::int64_t(H) * (b + 1) / nb));
  sort_into_bins(sc, ntiles, &bins);
  return bins;
}

// Per-thread scratch of the tile pass, reused from tile to tile.
struct TileScratch {
  std::vector<SplatRay<SplatReal>> rays;  // per pixel, set up when a footprint first reaches it ...
  std::vector<unsigned char> has_ray;     // ... (the background, which none covers, needs none)
  std::vector<VdiAccum<float>> accum;
};

// The pyramid of a generating pixel as the clip needs it: bounds and central ray.
struct PixelPyramid {
  PixelBounds<SplatReal> pb;
  Vec3<SplatReal> oc, dc;
};

PixelPyramid pixel_pyramid(const RayGen<SplatReal>& gen, std::uint32_t pixel) {
  const int px = int(pixel % std::uint32_t(gen.width)), py = int(pixel / std::uint32_t(gen.width));
  PixelPyramid pp;
  pp.pb = pixel_bounds(gen, px, py);
  gen.ray(px, py, &pp.oc, &pp.dc);
  return pp;
}

// Which pixels composite_run serves: all, or only those that see the list from the front
// (depth increasing along the ray, PyramidClip::dd >= 0) or from behind.
enum class Facing { Any, Front, Behind };

// Clips run sp to the pixels of tile r its rows' columns cover (those facing it as asked) and
// composites the fragments into them.
void composite_run(const SplatScene& sc, const RunSpan& sp, const ColRange* cols, const PixelPyramid& pp,
                   const TileRect& r, Facing facing, TileScratch* ts, VdiRenderStats* st) {
  const Supersegment* list = sc.vdi->segments.data() + sp.ref.seg;
  const float* sigma = sc.sigma + sp.ref.seg;
  const int tw = r.x1 - r.x0;
  for (int y = std::max(sp.row0, r.y0); y <= std::min(sp.row0 + sp.rows - 1, r.y1 - 1); ++y) {
    const ColRange c = cols[y - sp.row0];
    for (int x = std::max(int(c.x0), r.x0); x <= std::min(int(c.x1), r.x1 - 1); ++x) {
      const std::uint32_t lp = std::uint32_t((y - r.y0) * tw + (x - r.x0));
      VdiAccum<float>& acc = ts->accum[lp];
      if (acc.terminated()) continue;
      if (!ts->has_ray[lp]) {
        ts->rays[lp] = splat_ray(sc.gen, sc.rg, sc.p, x, y);
        ts->has_ray[lp] = 1;
      }
      const SplatRay<SplatReal>& ray = ts->rays[lp];
      if (facing != Facing::Any && (dot(ray.d, pp.dc) < SplatReal(0)) != (facing == Facing::Behind)) continue;
      const PyramidClip<SplatReal> pc = clip_to_pyramid(pp.pb, pp.oc, pp.dc, ray);
      if (!pc.hit) continue;
      std::uint32_t k0, k1;
      depth_candidates(pc, list, sp.ref.count, &k0, &k1);
      st->clip_tests += k1 - k0;
      st->fragments += composite_candidates(pc, list, sigma, k0, k1, &acc);
    }
  }
}

void render_tile(const SplatScene& sc, const TileBins& bins, const TileRect& r, TileScratch* ts, Image* img,
                 VdiRenderStats* st) {
  const int tw = r.x1 - r.x0, np = tw * (r.y1 - r.y0);
  ts->rays.resize(std::size_t(np));
  ts->has_ray.assign(std::size_t(np), 0);
  ts->accum.assign(std::size_t(np), splat_accum<float>(sc.p));
  auto span = [&](std::uint64_t i) -> const RunSpan& {
    return bins.bands[bins.refs[i].band].runs[bins.refs[i].run];
  };
  auto cols = [&](std::uint64_t i) {
    const BandBins& bb = bins.bands[bins.refs[i].band];
    return bb.cols.data() + bb.runs[bins.refs[i].run].cols;
  };
  const std::uint64_t end = bins.start[std::size_t(r.index) + 1];
  for (std::uint64_t i = bins.start[std::size_t(r.index)]; i < end;) {
    const std::uint32_t cell = span(i).ref.pixel;
    std::uint64_t j = i + 1;  // a cell's runs are consecutive in the bin, in list order
    while (j < end && span(j).ref.pixel == cell) ++j;
    const PixelPyramid pp = pixel_pyramid(sc.gen, cell);
    if (j == i + 1) {
      composite_run(sc, span(i), cols(i), pp, r, Facing::Any, ts, st);
    } else {
      for (std::uint64_t k = i; k < j; ++k) composite_run(sc, span(k), cols(k), pp, r, Facing::Front, ts, st);
      for (std::uint64_t k = j; k-- > i;) composite_run(sc, span(k), cols(k), pp, r, Facing::Behind, ts, st);
    }
    i = j;
  }
  st->composited += st->fragments;  // every fragment clipped is composited (none after ert)
  for (int lp = 0; lp < np; ++lp) {
    const Vec4f c = ts->accum[std::size_t(lp)].result(sc.p.background);
    float* px = img->pixel(r.x0 + lp % tw, r.y0 + lp / tw);
    px[0] = c.x;
    px[1] = c.y;
    px[2] = c.z;
    px[3] = c.w;
  }
}

}  // namespace

Image render_vdi_splat_cpu(const Vdi& v, const Camera& cam, const RenderOptions& o, VdiRenderStats* stats) {
  begin_vdi_render(v, cam, o);
  require(v.segments.size() < std::numeric_limits<std::uint32_t>::max() &&
              v.pixels() < std::numeric_limits<std::uint32_t>::max(),
          "--vdi-method splat", "supports up to 2^32 - 1 supersegments and generating pixels");
  require(cam.width <= kMaxCpuSplatWidth, "--vdi-method splat",
          "supports images up to " + std::to_string(kMaxCpuSplatWidth) + " pixels wide on the CPU");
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
                vdi_ray_params(v, o), o.tile, (cam.width + o.tile - 1) / o.tile, (cam.height + o.tile - 1) / o.tile,
                cell_order(make_raygen<SplatReal>(v.camera), rg)};
  st->seconds_setup = vdi_seconds_since(t0);

  const auto t1 = Clock::now();
  const TileBins bins = bin_runs(sc);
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
