// The CUDA frustum-splatting VDI renderer: the GPU twin of vdi_splat_cpu.cpp, calling the same
// per-frustum code (lib/vdi/vdi_splat.h).
//
// Binning (one thread per supersegment): count the 16 x 16 tiles each footprint touches, scan
// the counts (cub::DeviceScan), write (tile, supersegment) pairs, and sort them by tile with
// cub::DeviceRadixSort, which is stable: every tile's bin lists its supersegments in index order,
// as the CPU's does. A pass over the sorted keys marks each tile's [begin, end).
// Rendering (one 256-thread block per tile, a thread per pixel): the block walks its bin 256
// supersegments at a time; each thread computes one footprint's column range per tile row into
// shared memory, then every pixel clips the chunk's frustums that cover it. Two passes of that
// kernel: the first counts each pixel's fragments, a scan gives their offsets in one global
// buffer, the second stores them, sorts each pixel's (sort_fragments) and composites
// (composite_fragments). So the fragments of the whole image live in device memory between
// the two passes (12 bytes each; the count is known before the allocation).
#include <cub/cub.cuh>
#include <cuda_runtime.h>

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

// Per supersegment its generating pixel (lists are in pixel order).
__global__ void seg_pixel_kernel(const std::uint64_t* __restrict__ offsets, const std::uint32_t* __restrict__ counts,
                                 std::size_t pixels, std::uint32_t* __restrict__ seg_pixel) {
  const std::size_t p = std::size_t(blockIdx.x) * blockDim.x + threadIdx.x;
  if (p >= pixels) return;
  for (std::uint32_t k = 0; k < counts[p]; ++k) seg_pixel[offsets[p] + k] = std::uint32_t(p);
}

using Real = SplatReal;

__device__ Footprint<Real> seg_footprint(const VdiView<MarchReal>& vdi, const RayGen<Real>& gen,
                                         const std::uint32_t* seg_pixel, std::uint32_t seg, const SplatView<Real>& nv,
                                         SegFrustum<Real>* fr) {
  const std::uint32_t pix = seg_pixel[seg];
  const GenPixel<Real> gp = gen_pixel(gen, nv, int(pix % std::uint32_t(gen.width)), int(pix / std::uint32_t(gen.width)));
  const Supersegment s = vdi.segs[seg];
  *fr = seg_frustum(gp, s);
  return frustum_footprint(gp, nv, Real(s.t_front), Real(s.t_back));
}

// kFill false: tiles per supersegment into n_tiles; true: the (tile, supersegment) pairs at
// their scanned offsets.
template <bool kFill>
__global__ void bin_kernel(const VdiView<MarchReal> vdi, const RayGen<Real> gen, const std::uint32_t* __restrict__ seg_pixel,
                           std::size_t nsegs, const SplatView<Real> nv, int tiles_x, std::uint64_t* __restrict__ n_tiles,
                           const std::uint64_t* __restrict__ at, std::uint32_t* __restrict__ keys,
                           std::uint32_t* __restrict__ vals) {
  const std::size_t i = std::size_t(blockIdx.x) * blockDim.x + threadIdx.x;
  if (i >= nsegs) return;
  SegFrustum<Real> fr;
  const Footprint<Real> fp = seg_footprint(vdi, gen, seg_pixel, std::uint32_t(i), nv, &fr);
  std::uint64_t n = 0;
  const std::uint64_t base = kFill ? at[i] : 0;
  for_each_footprint_tile(fp, nv.width, kTile, tiles_x, [&](int t) {
    if (kFill) {
      keys[base + n] = std::uint32_t(t);
      vals[base + n] = std::uint32_t(i);
    }
    ++n;
  });
  if (!kFill) n_tiles[i] = n;
}

// Marks each tile's range [begin, end) in the sorted keys (tiles with no entry keep 0, 0).
__global__ void tile_range_kernel(const std::uint32_t* __restrict__ keys, std::size_t n, std::uint64_t* __restrict__ begin,
                                  std::uint64_t* __restrict__ end) {
  const std::size_t i = std::size_t(blockIdx.x) * blockDim.x + threadIdx.x;
  if (i >= n) return;
  const std::uint32_t k = keys[i];
  if (i == 0 || keys[i - 1] != k) begin[k] = i;
  if (i + 1 == n || keys[i + 1] != k) end[k] = i + 1;
}

// One block per tile. kFill false: fragments per pixel into n_frags (and clip tests counted);
// true: fragments stored at frag_at, sorted, composited into out.
template <bool kFill>
__global__ void __launch_bounds__(kTileThreads)
    splat_tile_kernel(const VdiView<MarchReal> vdi, const RayGen<Real> gen, const std::uint32_t* __restrict__ seg_pixel,
                      const RayGen<Real> rg, const SplatView<Real> nv, const RayParams p, int tiles_x,
                      const std::uint64_t* __restrict__ tile_begin,
                      const std::uint64_t* __restrict__ tile_end, const std::uint32_t* __restrict__ bin_segs,
                      std::uint64_t* __restrict__ n_frags, const std::uint64_t* __restrict__ frag_at,
                      SplatFragment* __restrict__ frags, float4* __restrict__ out,
                      unsigned long long* __restrict__ counters) {
  // Raw storage: SegFrustum's members have default initializers, which __shared__ arrays cannot run.
  __shared__ __align__(16) unsigned char s_fr_bytes[kTileThreads * sizeof(SegFrustum<Real>)];
  SegFrustum<Real>* s_fr = reinterpret_cast<SegFrustum<Real>*>(s_fr_bytes);
  __shared__ std::uint32_t s_seg[kTileThreads];
  __shared__ signed char s_x0[kTileThreads][kTile], s_x1[kTileThreads][kTile];  // columns per tile row
  const int tx = int(blockIdx.x) % tiles_x, ty = int(blockIdx.x) / tiles_x;
  const int lx = int(threadIdx.x) % kTile, ly = int(threadIdx.x) / kTile;
  const int x = tx * kTile + lx, y = ty * kTile + ly;
  const bool inside = x < rg.width && y < rg.height;
  const std::size_t pix = inside ? std::size_t(y) * std::size_t(rg.width) + std::size_t(x) : 0;
  SplatRay<Real> ray;
  if (inside) ray = splat_ray(gen, rg, p, x, y);
  std::uint64_t n = 0, clips = 0;
  SplatFragment* mine = kFill && inside ? frags + frag_at[pix] : nullptr;
  const std::uint64_t b0 = tile_begin[blockIdx.x], b1 = tile_end[blockIdx.x];
  for (std::uint64_t c = b0; c < b1; c += kTileThreads) {
    __syncthreads();  // the previous chunk is done with the shared arrays
    if (c + threadIdx.x < b1) {
      const std::uint32_t seg = bin_segs[c + threadIdx.x];
      SegFrustum<Real> fr;
      const Footprint<Real> fp = seg_footprint(vdi, gen, seg_pixel, seg, nv, &fr);
      s_fr[threadIdx.x] = fr;
      s_seg[threadIdx.x] = seg;
      for (int r = 0; r < kTile; ++r) {
        const int row = ty * kTile + r;
        int x0 = 0, x1 = -1;
        if (row >= fp.row0 && row <= fp.row1 && footprint_columns(fp, rg.width, row, row, &x0, &x1)) {
          x0 = hmax(x0, tx * kTile) - tx * kTile;
          x1 = hmin(x1, tx * kTile + kTile - 1) - tx * kTile;
        } else {
          x0 = 0;
          x1 = -1;
        }
        s_x0[threadIdx.x][r] = (signed char)hclamp(x0, -1, kTile);
        s_x1[threadIdx.x][r] = (signed char)hclamp(x1, -1, kTile);
      }
    }
    __syncthreads();
    const int m = int(b1 - c < std::uint64_t(kTileThreads) ? b1 - c : std::uint64_t(kTileThreads));
    if (inside)
      for (int j = 0; j < m; ++j) {
        if (lx < s_x0[j][ly] || lx > s_x1[j][ly]) continue;
        ++clips;
        Real s_in, s_out;
        if (clip_to_frustum(s_fr[j], ray, &s_in, &s_out)) {
          if (kFill) mine[n] = SplatFragment{float(s_in), float(s_out - s_in), s_seg[j]};
          ++n;
        }
      }
  }
  if (!kFill) {
    if (inside) n_frags[pix] = n;
    add_two(clips, 0, &counters[0], &counters[1]);
  } else {
    std::uint64_t composited = 0;
    if (inside) {
      sort_fragments(mine, int(n));
      const Vec4f col = composite_fragments<float>(mine, int(n), vdi.segs, vdi.sigma, p, &composited);
      out[pix] = make_float4(col.x, col.y, col.z, col.w);
    }
    add_two(n, composited, &counters[2], &counters[3]);
  }
}

unsigned blocks_for(std::size_t n, int threads) { return unsigned((n + std::size_t(threads) - 1) / std::size_t(threads)); }

// Exclusive prefix sum of n 64-bit counts into at (device memory); returns the total.
std::uint64_t exclusive_scan(const std::uint64_t* counts, std::uint64_t* at, std::size_t n) {
  if (n == 0) return 0;
  std::size_t temp_bytes = 0;
  HPV_CUDA_CHECK(cub::DeviceScan::ExclusiveSum(nullptr, temp_bytes, counts, at, int(n)));
  DeviceBuffer temp(temp_bytes, "the scan's scratch");
  HPV_CUDA_CHECK(cub::DeviceScan::ExclusiveSum(temp.get(), temp_bytes, counts, at, int(n)));
  std::uint64_t last_at = 0, last_count = 0;
  HPV_CUDA_CHECK(cudaMemcpy(&last_at, at + n - 1, sizeof last_at, cudaMemcpyDeviceToHost));
  HPV_CUDA_CHECK(cudaMemcpy(&last_count, counts + n - 1, sizeof last_count, cudaMemcpyDeviceToHost));
  return last_at + last_count;
}

int bits_for(std::size_t n) {
  int b = 1;
  while ((std::size_t(1) << b) < n) ++b;
  return b;
}

}  // namespace

VdiSplatResult vdi_splat(const VdiView<MarchReal>& vdi, std::size_t pixels, std::size_t nsegs, const RayGen<double>& gen,
                         const RayGen<double>& rg, const RayParams& p, double min_z, float* out_rgba) {
  if (nsegs >= (std::size_t(1) << 31) || pixels >= (std::size_t(1) << 32))
    throw Error("CUDA VDI splat: supports fewer than 2^31 supersegments (got " + std::to_string(nsegs) + ")");
  VdiSplatResult r;
  const SplatView<Real> nv = splat_view(rg, min_z);
  const int tiles_x = (rg.width + kTile - 1) / kTile, tiles_y = (rg.height + kTile - 1) / kTile;
  const std::size_t ntiles = std::size_t(tiles_x) * std::size_t(tiles_y);
  const std::size_t out_pixels = std::size_t(rg.width) * std::size_t(rg.height);
  // Load the modules first (lazy loading), so that the events time the work alone.
  cudaFuncAttributes attr;
  HPV_CUDA_CHECK(cudaFuncGetAttributes(&attr, splat_tile_kernel<true>));
  HPV_CUDA_CHECK(cudaFuncGetAttributes(&attr, splat_tile_kernel<false>));
  HPV_CUDA_CHECK(cudaFuncGetAttributes(&attr, bin_kernel<true>));
  HPV_CUDA_CHECK(cudaFuncGetAttributes(&attr, bin_kernel<false>));

  DeviceBuffer d_counters(kCounterBytes, "the counters");
  DeviceBuffer d_seg_pixel(hmax<std::size_t>(nsegs, 1) * sizeof(std::uint32_t), "the supersegments' pixels");
  DeviceBuffer d_ntiles(hmax<std::size_t>(nsegs, 1) * sizeof(std::uint64_t), "the tiles per supersegment");
  DeviceBuffer d_at(hmax<std::size_t>(nsegs, 1) * sizeof(std::uint64_t), "the bin offsets");
  DeviceBuffer d_begin(ntiles * sizeof(std::uint64_t), "the tile bins' starts");
  DeviceBuffer d_end(ntiles * sizeof(std::uint64_t), "the tile bins' ends");
  DeviceBuffer d_nfrags(out_pixels * sizeof(std::uint64_t), "the fragments per pixel");
  DeviceBuffer d_frag_at(out_pixels * sizeof(std::uint64_t), "the fragment offsets");
  d_counters.zero();
  d_begin.zero();
  d_end.zero();

  CudaEvent start, stop;
  HPV_CUDA_CHECK(cudaEventRecord(start.e));
  constexpr int kThreads = 256;
  unsigned long long* counters = static_cast<unsigned long long*>(d_counters.get());
  seg_pixel_kernel<<<blocks_for(pixels, kThreads), kThreads>>>(vdi.offsets, vdi.counts, pixels,
                                                               d_seg_pixel.as<std::uint32_t>());
  HPV_CUDA_CHECK(cudaGetLastError());
  if (nsegs > 0) {
    bin_kernel<false><<<blocks_for(nsegs, kThreads), kThreads>>>(vdi, gen, d_seg_pixel.as<std::uint32_t>(), nsegs, nv,
                                                                 tiles_x, d_ntiles.as<std::uint64_t>(), nullptr,
                                                                 nullptr, nullptr);
    HPV_CUDA_CHECK(cudaGetLastError());
  }
  const std::uint64_t entries = exclusive_scan(d_ntiles.as<std::uint64_t>(), d_at.as<std::uint64_t>(), nsegs);
  if (entries >= (std::uint64_t(1) << 31))
    throw Error("CUDA VDI splat: " + std::to_string(entries) + " bin entries exceed the radix sort's 2^31");
  r.bin_entries = entries;
  const std::size_t ne = std::size_t(entries) ? std::size_t(entries) : 1;
  DeviceBuffer d_keys(ne * sizeof(std::uint32_t), "the bin keys"), d_vals(ne * sizeof(std::uint32_t), "the bin entries");
  DeviceBuffer d_keys2(ne * sizeof(std::uint32_t), "the sorted bin keys"),
      d_vals2(ne * sizeof(std::uint32_t), "the sorted bin entries");
  if (entries > 0) {
    bin_kernel<true><<<blocks_for(nsegs, kThreads), kThreads>>>(vdi, gen, d_seg_pixel.as<std::uint32_t>(), nsegs, nv,
                                                                tiles_x, nullptr, d_at.as<std::uint64_t>(),
                                                                d_keys.as<std::uint32_t>(), d_vals.as<std::uint32_t>());
    HPV_CUDA_CHECK(cudaGetLastError());
    std::size_t temp_bytes = 0;
    const int n = int(entries), end_bit = bits_for(ntiles);
    HPV_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(nullptr, temp_bytes, d_keys.as<std::uint32_t>(),
                                                   d_keys2.as<std::uint32_t>(), d_vals.as<std::uint32_t>(),
                                                   d_vals2.as<std::uint32_t>(), n, 0, end_bit));
    DeviceBuffer temp(temp_bytes, "the radix sort's scratch");
    HPV_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(temp.get(), temp_bytes, d_keys.as<std::uint32_t>(),
                                                   d_keys2.as<std::uint32_t>(), d_vals.as<std::uint32_t>(),
                                                   d_vals2.as<std::uint32_t>(), n, 0, end_bit));
    tile_range_kernel<<<blocks_for(entries, kThreads), kThreads>>>(d_keys2.as<std::uint32_t>(), entries,
                                                                  d_begin.as<std::uint64_t>(), d_end.as<std::uint64_t>());
    HPV_CUDA_CHECK(cudaGetLastError());
  }
  splat_tile_kernel<false><<<unsigned(ntiles), kTileThreads>>>(
      vdi, gen, d_seg_pixel.as<std::uint32_t>(), rg, nv, p, tiles_x, d_begin.as<std::uint64_t>(), d_end.as<std::uint64_t>(),
      d_vals2.as<std::uint32_t>(), d_nfrags.as<std::uint64_t>(), nullptr, nullptr, nullptr, counters);
  HPV_CUDA_CHECK(cudaGetLastError());
  const std::uint64_t nfrags = exclusive_scan(d_nfrags.as<std::uint64_t>(), d_frag_at.as<std::uint64_t>(), out_pixels);
  DeviceBuffer d_frags((nfrags ? std::size_t(nfrags) : 1) * sizeof(SplatFragment),
                       "the " + std::to_string(nfrags) + " fragments");
  splat_tile_kernel<true><<<unsigned(ntiles), kTileThreads>>>(
      vdi, gen, d_seg_pixel.as<std::uint32_t>(), rg, nv, p, tiles_x, d_begin.as<std::uint64_t>(), d_end.as<std::uint64_t>(),
      d_vals2.as<std::uint32_t>(), nullptr, d_frag_at.as<std::uint64_t>(), d_frags.as<SplatFragment>(),
      reinterpret_cast<float4*>(out_rgba), counters);
  HPV_CUDA_CHECK(cudaGetLastError());
  HPV_CUDA_CHECK(cudaEventRecord(stop.e));
  HPV_CUDA_CHECK(cudaEventSynchronize(stop.e));
  float ms = 0;
  HPV_CUDA_CHECK(cudaEventElapsedTime(&ms, start.e, stop.e));
  r.seconds = double(ms) * 1e-3;
  std::uint64_t c[4] = {0, 0, 0, 0};
  static_assert(sizeof c == kCounterBytes, "counter layout");
  HPV_CUDA_CHECK(cudaMemcpy(c, counters, sizeof c, cudaMemcpyDeviceToHost));
  r.clip_tests = c[0];
  r.fragments = c[2];
  r.composited = c[3];
  return r;
}

}  // namespace hpv::gpu
