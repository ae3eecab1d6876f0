// The CUDA frustum-splatting VDI renderer: the GPU twin of vdi_splat_cpu.cpp, calling the same
// per-frustum code (lib/vdi/vdi_splat.h).
//
// The unit is a whole list (one generating pixel's cell): its frustum from the first front to
// the last back depth. Binning (one thread per list): count the 16 x 16 tiles its footprint
// touches, scan the counts (cub::DeviceScan), write (key, list) pairs with the key = tile, then
// the cell's CellOrder key, and sort them with cub::DeviceRadixSort (stable): every tile's bin
// lists its cells in visibility order. A pass over the sorted keys marks each tile's [begin, end).
// Rendering (one 256-thread block per tile, a thread per pixel, one pass): the block walks its
// bin 256 cells at a time; each thread computes one cell's footprint column range per tile row
// and its pyramid into shared memory, then every pixel clips the chunk's cells that cover it
// (clip_to_pyramid, depth_candidates) and composites their supersegments at once, in its own
// direction through each list (composite_candidates). No fragment is stored or sorted, and a
// block stops when all its pixels have reached ert.
//
// Why whole lists and not the CPU's runs: a cell then has one entry per tile, so a pixel that
// sees the list from behind just walks it backwards (runs of one cell would have to be handed to
// such a pixel in reverse, see vdi_splat_cpu.cpp). The price is the pixels a footprint covers
// over the gaps of a list, which cost a pyramid clip each and yield nothing.
// (Before: one entry per supersegment, two tile passes that stored every fragment in device
// memory and sorted each pixel's; 1.3-22 ms at 512^2 on the H100, 10-150x the march's time.)
// Measured (NVIDIA H200, 512^2, gamma 1, bench/RESULTS.md "The CUDA splat in CellOrder"): 0.57-1.3
// ms at 0-10 degrees and 1.9-5.3 ms at 45-90 on Marschner-Lobb and Shepp-Logan 512^3, still
// 4.7-5.8x the march's time at 45-90 (0.40-0.90 ms): the tile pass is 73-89 % of it there, and
// binning and sorting alone (0.4-0.9 ms with their allocations) exceed the march up to 45.
// A per-row list of the chunk's cells (so that a pixel tests only those covering its row) was
// 1.01-1.17x slower at 45-90 degrees and was not kept.
#include <cub/cub.cuh>
#include <cuda_runtime.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "core/error.h"
#include "cuda/cuda_check.cuh"
#include "cuda/raycast_kernel.h"
#include "cuda/vdi_kernel.h"
#include "vdi/vdi_splat.h"

namespace hpv::gpu {

namespace {

constexpr int kTile = 16, kTileThreads = kTile * kTile;

// Sums two counters over the warp, one atomic per warp (as vdi_kernel.cu's add_counters).
__device__ void add_two(unsigned long long a, unsigned long long b, unsigned long long* c0, unsigned long long* c1) {
  for (int off = 16; off > 0; off >>= 1) {
    a += __shfl_down_sync(0xffffffffu, a, off);
    b += __shfl_down_sync(0xffffffffu, b, off);
  }
  if ((threadIdx.x & 31) == 0) {
    if (a) atomicAdd(c0, a);
    if (b) atomicAdd(c1, b);
  }
}

using Real = SplatReal;

// The footprint of list `pixel`'s whole frustum (it has count > 0 supersegments).
__device__ Footprint<Real> list_footprint(const VdiView<MarchReal>& vdi, const RayGen<Real>& gen, std::uint32_t pixel,
                                          const SplatView<Real>& nv) {
  const GenPixel<Real> gp = gen_pixel(gen, nv, int(pixel % std::uint32_t(gen.width)), int(pixel / std::uint32_t(gen.width)));
  const std::uint64_t first = vdi.offsets[pixel];
  const std::uint32_t n = vdi.counts[pixel];
  return frustum_footprint(gp, nv, Real(vdi.segs[first].t_front), Real(vdi.segs[first + n - 1].t_back));
}

// The column ranges, relative to the tile's first column tx0, of the footprint of gp's frustum
// between depths tf and tb in each of the tile's rows ty0 + r: x0[r] > x1[r] where there are none. The same
// pixels as footprint_columns row by row (the union of the projected edges' x-ranges within each
// row's padded slab, then ceil / floor, clamped to the tile), but swept edge by edge, so that
// only the 8 projected corners stay live: a whole Footprint is 60 doubles, which held the tile
// kernel at 255 registers with spills (ptxas).
__device__ void tile_row_columns(const GenPixel<Real>& gp, Real tf, Real tb, const SplatView<Real>& nv, int tx0, int ty0,
                                 signed char* x0, signed char* x1) {
  Real cx[8], cy[8];
  const bool projected = frustum_corners(gp, nv, tf, tb, cx, cy);
  for (int r = 0; r < kTile; ++r) {
    x0[r] = projected ? (signed char)kTile : (signed char)0;  // not projected: the whole screen
    x1[r] = projected ? (signed char)-1 : (signed char)(kTile - 1);
  }
  if (!projected) return;
  const Real pad = Real(kSplatPad);
  for (int e = 0; e < 12; ++e) {
    int i = frustum_edge(e, 0), j = frustum_edge(e, 1);
    if (cy[i] > cy[j]) { const int t = i; i = j; j = t; }
    const Real ax = cx[i], ay = cy[i], bx = cx[j], by = cy[j];
    const Real slope = by > ay ? (bx - ax) / (by - ay) : Real(0);
    // The rows whose slab [y - pad, y + pad] meets [ay, by], clamped in Real before the cast.
    const int r0 = int(hmax(Real(0), hceil(ay - pad) - Real(ty0)));
    const int r1 = int(hmin(Real(kTile - 1), hfloor(by + pad) - Real(ty0)));
    for (int r = r0; r <= r1; ++r) {
      const Real ylo = Real(ty0 + r) - pad, yhi = Real(ty0 + r) + pad;
      Real xa = ax, xb = bx;
      if (by > ay) {
        xa = ax + (hmax(ylo, ay) - ay) * slope;
        xb = ax + (hmin(yhi, by) - ay) * slope;
      }
      const int c0 = int(hclamp(hceil(hmin(xa, xb) - pad) - Real(tx0), Real(-1), Real(kTile)));
      const int c1 = int(hclamp(hfloor(hmax(xa, xb) + pad) - Real(tx0), Real(-1), Real(kTile)));
      x0[r] = (signed char)hmin(int(x0[r]), c0);
      x1[r] = (signed char)hmax(int(x1[r]), c1);
    }
  }
}

// kFill false: tiles per list into n_tiles; true: the (tile and cell key, list) pairs at their
// scanned offsets.
template <bool kFill>
__global__ void bin_kernel(const VdiView<MarchReal> vdi, const RayGen<Real> gen, std::size_t pixels,
                           const SplatView<Real> nv, const CellOrder order, int key_bits, int tiles_x,
                           std::uint64_t* __restrict__ n_tiles, const std::uint64_t* __restrict__ at,
                           std::uint32_t* __restrict__ keys, std::uint32_t* __restrict__ vals) {
  const std::size_t i = std::size_t(blockIdx.x) * blockDim.x + threadIdx.x;
  if (i >= pixels) return;
  std::uint64_t n = 0;
  if (vdi.counts[i] > 0) {
    const std::uint32_t pixel = std::uint32_t(i);
    const Footprint<Real> fp = list_footprint(vdi, gen, pixel, nv);
    const std::uint32_t ckey = order.key(int(pixel % std::uint32_t(gen.width)), int(pixel / std::uint32_t(gen.width)));
    const std::uint64_t base = kFill ? at[i] : 0;
    for_each_footprint_tile(fp, nv.width, kTile, tiles_x, [&](int t) {
      if (kFill) {
        keys[base + n] = (std::uint32_t(t) << key_bits) | ckey;
        vals[base + n] = pixel;
      }
      ++n;
    });
  }
  if (!kFill) n_tiles[i] = n;
}

// Marks each tile's range [begin, end) in the sorted keys (tiles with no entry keep 0, 0).
__global__ void tile_range_kernel(const std::uint32_t* __restrict__ keys, std::size_t n, int key_bits,
                                  std::uint64_t* __restrict__ begin, std::uint64_t* __restrict__ end) {
  const std::size_t i = std::size_t(blockIdx.x) * blockDim.x + threadIdx.x;
  if (i >= n) return;
  const std::uint32_t k = keys[i] >> key_bits;
  if (i == 0 || (keys[i - 1] >> key_bits) != k) begin[k] = i;
  if (i + 1 == n || (keys[i + 1] >> key_bits) != k) end[k] = i + 1;
}

// A binned cell as the tile's pixels need it: its pyramid and its list.
struct CellEntry {
  PixelBounds<Real> pb;
  Vec3<Real> oc, dc;
  std::uint64_t first;
  std::uint32_t count;
};

// One block per tile: every pixel composites the cells of the tile's bin, in bin order.
__global__ void __launch_bounds__(kTileThreads, 2)  // two blocks per SM: 128 registers (call 3)
    splat_tile_kernel(const VdiView<MarchReal> vdi, const RayGen<Real> gen, const RayGen<Real> rg,
                      const SplatView<Real> nv, const RayParams p, int tiles_x, const std::uint64_t* __restrict__ tile_begin,
                      const std::uint64_t* __restrict__ tile_end, const std::uint32_t* __restrict__ bin_cells,
                      float4* __restrict__ out, unsigned long long* __restrict__ counters) {
  // Raw storage: the members have default initializers, which __shared__ arrays cannot run.
  __shared__ __align__(16) unsigned char s_cell_bytes[kTileThreads * sizeof(CellEntry)];
  CellEntry* s_cell = reinterpret_cast<CellEntry*>(s_cell_bytes);
  __shared__ signed char s_x0[kTileThreads][kTile], s_x1[kTileThreads][kTile];  // columns per tile row
  const int tx = int(blockIdx.x) % tiles_x, ty = int(blockIdx.x) / tiles_x;
  const int lx = int(threadIdx.x) % kTile, ly = int(threadIdx.x) / kTile;
  const int x = tx * kTile + lx, y = ty * kTile + ly;
  const bool inside = x < rg.width && y < rg.height;
  SplatRay<Real> ray;
  if (inside) ray = splat_ray(gen, rg, p, x, y);
  VdiAccum<float> acc = splat_accum<float>(p);
  std::uint64_t clips = 0, composited = 0;
  const std::uint64_t b0 = tile_begin[blockIdx.x], b1 = tile_end[blockIdx.x];
  for (std::uint64_t c = b0; c < b1; c += kTileThreads) {
    // Every pixel of the tile done (outside the image, missed the box or opaque): stop. The
    // barrier also keeps the previous chunk's shared arrays until everyone is done with them.
    if (__syncthreads_and(!inside || !ray.hit || acc.terminated())) break;
    if (c + threadIdx.x < b1) {
      const std::uint32_t pixel = bin_cells[c + threadIdx.x];
      // The pyramid once for both uses: the pixels' clips and the footprint.
      const GenPixel<Real> gp =
          gen_pixel(gen, nv, int(pixel % std::uint32_t(gen.width)), int(pixel / std::uint32_t(gen.width)));
      CellEntry e;
      e.pb = gp.pb;
      e.oc = gp.oc;
      e.dc = gp.dc;
      e.first = vdi.offsets[pixel];
      e.count = vdi.counts[pixel];
      s_cell[threadIdx.x] = e;
      tile_row_columns(gp, Real(vdi.segs[e.first].t_front), Real(vdi.segs[e.first + e.count - 1].t_back), nv,
                       tx * kTile, ty * kTile, s_x0[threadIdx.x], s_x1[threadIdx.x]);
    }
    __syncthreads();
    const int m = int(b1 - c < std::uint64_t(kTileThreads) ? b1 - c : std::uint64_t(kTileThreads));
    if (inside && ray.hit)
      for (int j = 0; j < m && !acc.terminated(); ++j) {
        if (lx < s_x0[j][ly] || lx > s_x1[j][ly]) continue;
        const CellEntry& e = s_cell[j];
        const PyramidClip<Real> pc = clip_to_pyramid(e.pb, e.oc, e.dc, ray);
        if (!pc.hit) continue;
        const Supersegment* list = vdi.segs + e.first;
        std::uint32_t k0, k1;
        depth_candidates(pc, list, e.count, &k0, &k1);
        clips += k1 - k0;
        composited += composite_candidates(pc, list, vdi.sigma + e.first, k0, k1, &acc);
      }
  }
  if (inside) {
    const Vec4f col = acc.result(p.background);
    out[std::size_t(y) * std::size_t(rg.width) + std::size_t(x)] = make_float4(col.x, col.y, col.z, col.w);
  }
  add_two(clips, composited, &counters[0], &counters[1]);
}

unsigned blocks_for(std::size_t n, int threads) { return unsigned((n + std::size_t(threads) - 1) / std::size_t(threads)); }

// Exclusive prefix sum of n 64-bit counts into at (device memory), with scratch `temp` of
// exclusive_scan_bytes(n); returns the total.
std::size_t exclusive_scan_bytes(std::size_t n) {
  std::size_t temp_bytes = 0;
  HPV_CUDA_CHECK(cub::DeviceScan::ExclusiveSum(nullptr, temp_bytes, static_cast<const std::uint64_t*>(nullptr),
                                               static_cast<std::uint64_t*>(nullptr), int(n)));
  return temp_bytes;
}

std::uint64_t exclusive_scan(const std::uint64_t* counts, std::uint64_t* at, std::size_t n, void* temp,
                             std::size_t temp_bytes) {
  if (n == 0) return 0;
  HPV_CUDA_CHECK(cub::DeviceScan::ExclusiveSum(temp, temp_bytes, counts, at, int(n)));
  std::uint64_t last[2] = {0, 0};
  HPV_CUDA_CHECK(cudaMemcpy(&last[0], at + n - 1, sizeof last[0], cudaMemcpyDeviceToHost));
  HPV_CUDA_CHECK(cudaMemcpy(&last[1], counts + n - 1, sizeof last[1], cudaMemcpyDeviceToHost));
  return last[0] + last[1];
}

int bits_for(std::size_t n) {
  int b = 1;
  while ((std::size_t(1) << b) < n) ++b;
  return b;
}

float elapsed_ms(const CudaEvent& a, const CudaEvent& b) {
  float ms = 0;
  HPV_CUDA_CHECK(cudaEventElapsedTime(&ms, a.e, b.e));
  return ms;
}

}  // namespace

VdiSplatResult vdi_splat(const VdiView<MarchReal>& vdi, std::size_t pixels, std::size_t nsegs, const RayGen<double>& gen,
                         const RayGen<double>& rg, const RayParams& p, double min_z, float* out_rgba) {
  if (nsegs >= (std::size_t(1) << 31) || pixels >= (std::size_t(1) << 32))
    throw Error("CUDA VDI splat: supports fewer than 2^31 supersegments (got " + std::to_string(nsegs) + ")");
  VdiSplatResult r;
  const SplatView<Real> nv = splat_view(rg, min_z);
  const CellOrder order = cell_order(gen, rg);
  const int tiles_x = (rg.width + kTile - 1) / kTile, tiles_y = (rg.height + kTile - 1) / kTile;
  const std::size_t ntiles = std::size_t(tiles_x) * std::size_t(tiles_y);
  const int key_bits = bits_for(std::size_t(order.kmax) + 1), tile_bits = bits_for(ntiles);
  if (key_bits + tile_bits > 32)
    throw Error("CUDA VDI splat: " + std::to_string(ntiles) + " tiles and a " + std::to_string(gen.width) + " x " +
                std::to_string(gen.height) + " VDI do not fit the 32-bit sort key");
  // Load the modules first (lazy loading), so that the events time the work alone.
  cudaFuncAttributes attr;
  HPV_CUDA_CHECK(cudaFuncGetAttributes(&attr, splat_tile_kernel));
  HPV_CUDA_CHECK(cudaFuncGetAttributes(&attr, bin_kernel<true>));
  HPV_CUDA_CHECK(cudaFuncGetAttributes(&attr, bin_kernel<false>));

  DeviceBuffer d_counters(kCounterBytes, "the counters");
  DeviceBuffer d_ntiles(hmax<std::size_t>(pixels, 1) * sizeof(std::uint64_t), "the tiles per list");
  DeviceBuffer d_at(hmax<std::size_t>(pixels, 1) * sizeof(std::uint64_t), "the bin offsets");
  DeviceBuffer d_begin(ntiles * sizeof(std::uint64_t), "the tile bins' starts");
  DeviceBuffer d_end(ntiles * sizeof(std::uint64_t), "the tile bins' ends");
  const std::size_t scan_bytes = exclusive_scan_bytes(pixels);
  DeviceBuffer d_scan(hmax<std::size_t>(scan_bytes, 1), "the scan's scratch");
  d_counters.zero();
  d_begin.zero();
  d_end.zero();

  CudaEvent start, binned, sorted, stop;
  HPV_CUDA_CHECK(cudaEventRecord(start.e));
  constexpr int kThreads = 256;
  unsigned long long* counters = static_cast<unsigned long long*>(d_counters.get());
  if (pixels > 0) {
    bin_kernel<false><<<blocks_for(pixels, kThreads), kThreads>>>(vdi, gen, pixels, nv, order, key_bits, tiles_x,
                                                                  d_ntiles.as<std::uint64_t>(), nullptr, nullptr, nullptr);
    HPV_CUDA_CHECK(cudaGetLastError());
  }
  const std::uint64_t entries =
      exclusive_scan(d_ntiles.as<std::uint64_t>(), d_at.as<std::uint64_t>(), pixels, d_scan.get(), scan_bytes);
  if (entries >= (std::uint64_t(1) << 31))
    throw Error("CUDA VDI splat: " + std::to_string(entries) + " bin entries exceed the radix sort's 2^31");
  r.bin_entries = entries;
  const std::size_t ne = std::size_t(entries) ? std::size_t(entries) : 1;
  DeviceBuffer d_keys(ne * sizeof(std::uint32_t), "the bin keys"), d_vals(ne * sizeof(std::uint32_t), "the bin entries");
  DeviceBuffer d_keys2(ne * sizeof(std::uint32_t), "the sorted bin keys"),
      d_vals2(ne * sizeof(std::uint32_t), "the sorted bin entries");
  if (entries > 0)
    bin_kernel<true><<<blocks_for(pixels, kThreads), kThreads>>>(vdi, gen, pixels, nv, order, key_bits, tiles_x, nullptr,
                                                                 d_at.as<std::uint64_t>(), d_keys.as<std::uint32_t>(),
                                                                 d_vals.as<std::uint32_t>());
  HPV_CUDA_CHECK(cudaGetLastError());
  HPV_CUDA_CHECK(cudaEventRecord(binned.e));
  if (entries > 0) {
    std::size_t temp_bytes = 0;
    const int n = int(entries);
    HPV_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(nullptr, temp_bytes, d_keys.as<std::uint32_t>(),
                                                   d_keys2.as<std::uint32_t>(), d_vals.as<std::uint32_t>(),
                                                   d_vals2.as<std::uint32_t>(), n, 0, key_bits + tile_bits));
    DeviceBuffer temp(temp_bytes, "the radix sort's scratch");
    HPV_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(temp.get(), temp_bytes, d_keys.as<std::uint32_t>(),
                                                   d_keys2.as<std::uint32_t>(), d_vals.as<std::uint32_t>(),
                                                   d_vals2.as<std::uint32_t>(), n, 0, key_bits + tile_bits));
    tile_range_kernel<<<blocks_for(entries, kThreads), kThreads>>>(d_keys2.as<std::uint32_t>(), entries, key_bits,
                                                                  d_begin.as<std::uint64_t>(), d_end.as<std::uint64_t>());
    HPV_CUDA_CHECK(cudaGetLastError());
  }
  HPV_CUDA_CHECK(cudaEventRecord(sorted.e));
  splat_tile_kernel<<<unsigned(ntiles), kTileThreads>>>(
      vdi, gen, rg, nv, p, tiles_x, d_begin.as<std::uint64_t>(), d_end.as<std::uint64_t>(), d_vals2.as<std::uint32_t>(),
      reinterpret_cast<float4*>(out_rgba), counters);
  HPV_CUDA_CHECK(cudaGetLastError());
  HPV_CUDA_CHECK(cudaEventRecord(stop.e));
  HPV_CUDA_CHECK(cudaEventSynchronize(stop.e));
  r.seconds = double(elapsed_ms(start, stop)) * 1e-3;
  // HPV_VDI_SPLAT_PHASES=1: the three phases' times on stderr (for bench/RESULTS.md's analysis).
  if (const char* env = std::getenv("HPV_VDI_SPLAT_PHASES"); env && env[0] == '1')
    std::fprintf(stderr, "vdi splat phases ms: bin %.4f sort %.4f tiles %.4f (entries %llu)\n",
                 double(elapsed_ms(start, binned)), double(elapsed_ms(binned, sorted)), double(elapsed_ms(sorted, stop)),
                 static_cast<unsigned long long>(entries));
  std::uint64_t c[4] = {0, 0, 0, 0};
  static_assert(sizeof c == kCounterBytes, "counter layout");
  HPV_CUDA_CHECK(cudaMemcpy(c, counters, sizeof c, cudaMemcpyDeviceToHost));
  r.clip_tests = c[0];
  r.fragments = c[1];
  r.composited = c[1];
  return r;
}

}  // namespace hpv::gpu
