#include "leap/segment.h"

#include <cmath>
#include <string>

#include "core/error.h"
#include "leap/leap_volume.h"

namespace hpv::leap {

std::vector<std::uint32_t> region_keys(double range) {
  std::vector<std::uint32_t> key(kLeapQuantMax + 1);
  const double width = range * kLeapQuantMax;
  for (int q = 0; q <= kLeapQuantMax; ++q)
    key[q] = range > 0 ? std::uint32_t(std::floor(q / width)) : std::uint32_t(q);
  return key;
}

namespace {

using u32 = std::uint32_t;

// Root of x with path halving. Every parent is <= its child, so the walk ends at the minimum.
inline u32 find_root(u32* parent, u32 x) {
  while (parent[x] != x) {
    parent[x] = parent[parent[x]];
    x = parent[x];
  }
  return x;
}

// Links the larger root to the smaller one.
inline void unite(u32* parent, u32 a, u32 b) {
  a = find_root(parent, a);
  b = find_root(parent, b);
  if (a == b) return;
  if (a < b) parent[b] = a;
  else parent[a] = b;
}

}  // namespace

Buffer<std::uint32_t> segment_regions(const std::vector<std::uint16_t>& q, const Dims& d, double range,
                                           int threads) {
  const std::size_t n = voxel_count(d);
  if (n >= (std::size_t(1) << 32))
    throw Error("leapgen: volumes of 2^32 voxels or more are not supported (" + std::to_string(n) + " voxels)");
  const int nx = d[0], ny = d[1], nz = d[2];
  const std::size_t sy = nx, sz = std::size_t(nx) * ny;
  // Only the equality of keys matters: for bins narrower than one quantum floor(q / width) is
  // one-to-one, the same partition as key = q, so the keys always fit 16 bits.
  std::vector<std::uint16_t> keys(kLeapQuantMax + 1);
  const bool binned = range * kLeapQuantMax > 1;
  const std::vector<u32> wide = region_keys(range);
  for (int v = 0; v <= kLeapQuantMax; ++v) keys[v] = std::uint16_t(binned ? wide[v] : u32(v));
  const std::uint16_t* key = keys.data();
  const std::uint16_t* qv = q.data();
  Buffer<u32> labels(n);
  u32* parent = labels.data();

  const int slabs = std::max(1, std::min(thread_count(threads), nz));
  std::vector<int> z0(slabs + 1);
  for (int s = 0; s <= slabs; ++s) z0[s] = int(std::int64_t(nz) * s / slabs);

  // Phase 1: unions inside each slab (a thread touches only its slab's voxels).
#pragma omp parallel for schedule(static, 1) num_threads(slabs)
  for (int s = 0; s < slabs; ++s) {
    for (int k = z0[s]; k < z0[s + 1]; ++k)
      for (int j = 0; j < ny; ++j) {
        const std::size_t row = k * sz + j * sy;
        for (int i = 0; i < nx; ++i) {
          const u32 v = u32(row + i);
          const std::uint16_t kv = key[qv[v]];
          // The -x neighbour first: v is still a singleton, so link it straight to that root.
          if (i > 0 && key[qv[v - 1]] == kv) parent[v] = find_root(parent, v - 1);
          else parent[v] = v;
          if (j > 0 && key[qv[v - sy]] == kv) unite(parent, v, u32(v - sy));
          if (k > z0[s] && key[qv[v - sz]] == kv) unite(parent, v, u32(v - sz));
        }
      }
  }
  // Phase 2: merge across the slab interfaces (serial; slabs - 1 planes).
  for (int s = 1; s < slabs; ++s) {
    const std::size_t base = std::size_t(z0[s]) * sz;
    for (std::size_t p = 0; p < sz; ++p) {
      const u32 v = u32(base + p);
      if (key[qv[v]] == key[qv[v - sz]]) unite(parent, v, u32(v - sz));
    }
  }
  // Phase 3: flatten. Parents precede children, so in index order a parent is final before its
  // children are visited. Inside a slab a thread does this itself; pointers into earlier slabs
  // are resolved afterwards, slab by slab in order (an earlier slab is then final).
#pragma omp parallel for schedule(static, 1) num_threads(slabs)
  for (int s = 0; s < slabs; ++s) {
    const std::size_t lo = std::size_t(z0[s]) * sz, hi = std::size_t(z0[s + 1]) * sz;
    for (std::size_t v = lo; v < hi; ++v) {
      const u32 p = parent[v];
      if (p >= lo) parent[v] = parent[p];
    }
  }
  for (int s = 1; s < slabs; ++s) {
    const std::size_t lo = std::size_t(z0[s]) * sz, hi = std::size_t(z0[s + 1]) * sz;
#pragma omp parallel for schedule(static) num_threads(thread_count(threads))
    for (std::ptrdiff_t v = std::ptrdiff_t(lo); v < std::ptrdiff_t(hi); ++v) {
      const u32 p = parent[v];
      if (p < lo) parent[v] = parent[p];
    }
  }
  return labels;
}

std::uint64_t count_regions(const Buffer<std::uint32_t>& labels, int threads) {
  std::uint64_t n = 0;
  const std::ptrdiff_t size = std::ptrdiff_t(labels.size());
#pragma omp parallel for schedule(static) reduction(+ : n) num_threads(threads)
  for (std::ptrdiff_t v = 0; v < size; ++v) n += labels[v] == std::uint32_t(v);
  return n;
}

}  // namespace hpv::leap
