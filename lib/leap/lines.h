// Internal helpers of lib/leap: OpenMP passes over the lines of a 3-D array (x fastest), the
// voxel mask bits shared by the stages, and Chebyshev (box) dilation of a mask bit.
//
// A line pass calls work(line, n, a, b) on every line along one axis: the n samples of the line
// are contiguous in `line` (lines along y and z are gathered into a buffer in tiles of adjacent
// x, one cache line wide, and scattered back afterwards), and (a, b) name the line:
//   axis 0 (x): a = j, b = k     axis 1 (y): a = i, b = k     axis 2 (z): a = i, b = j.
// Every line is handled by one thread, which touches only that line, so passes are race-free
// and their results independent of the thread count.
#pragma once
#include <omp.h>
#include <sys/mman.h>

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <utility>
#include <vector>

namespace hpv::leap {

using Dims = std::array<int, 3>;

// Asks for transparent huge pages on the 2 MiB-aligned part of [p, p + bytes) (advice only).
inline void advise_huge_pages(void* p, std::size_t bytes) {
  constexpr std::uintptr_t kHuge = std::uintptr_t(2) << 20;
  const std::uintptr_t lo = (reinterpret_cast<std::uintptr_t>(p) + kHuge - 1) & ~(kHuge - 1);
  const std::uintptr_t hi = (reinterpret_cast<std::uintptr_t>(p) + bytes) & ~(kHuge - 1);
  if (hi > lo) madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);
}

// Allocator of the per-voxel work arrays: elements are default-initialized (no zeroing pass:
// every stage writes its array completely), and large blocks are 2 MiB aligned and marked for
// transparent huge pages, which cuts the page faults of first touch (a large part of the time
// of a 512^3 run on a virtual machine) by a factor of up to 512.
template <class T>
struct WorkAllocator {
  using value_type = T;
  WorkAllocator() = default;
  template <class U>
  WorkAllocator(const WorkAllocator<U>&) noexcept {}
  T* allocate(std::size_t n) {
    const std::size_t bytes = n * sizeof(T);
    void* p = nullptr;
    if (bytes >= (std::size_t(8) << 20)) {
      constexpr std::size_t kHuge = std::size_t(2) << 20;
      if (posix_memalign(&p, kHuge, bytes) != 0) throw std::bad_alloc();
      madvise(p, bytes, MADV_HUGEPAGE);  // advice only: failure is harmless
    } else {
      p = std::malloc(bytes ? bytes : 1);
      if (!p) throw std::bad_alloc();
    }
    return static_cast<T*>(p);
  }
  void deallocate(T* p, std::size_t) noexcept { std::free(p); }
  template <class U>
  void construct(U* p) noexcept {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... A>
  void construct(U* p, A&&... a) {
    ::new (static_cast<void*>(p)) U(std::forward<A>(a)...);
  }
  template <class U>
  bool operator==(const WorkAllocator<U>&) const noexcept { return true; }
  template <class U>
  bool operator!=(const WorkAllocator<U>&) const noexcept { return false; }
};

// A per-voxel work array (labels, mask, leap values): vector(n) leaves the elements unset.
template <class T>
using Buffer = std::vector<T, WorkAllocator<T>>;

inline std::size_t voxel_count(const Dims& d) { return std::size_t(d[0]) * d[1] * d[2]; }

// The OpenMP thread count for `requested` (0 = OpenMP's default).
inline int thread_count(int requested) { return requested > 0 ? requested : omp_get_max_threads(); }

// Per-voxel flags (one byte a voxel).
namespace mask {
constexpr std::uint8_t kFeature = 1;     // has a 26-neighbour of another region
constexpr std::uint8_t kCandidate = 2;   // its (2G+1)^3 neighbourhood (clipped) is its region
constexpr std::uint8_t kLeap = 4;        // leap voxel
constexpr std::uint8_t kGuard = 8;       // guard voxel
constexpr std::uint8_t kTmpA = 16;       // scratch of one stage
constexpr std::uint8_t kTmpB = 32;       // scratch of one stage
constexpr std::uint8_t kRootMark = 64;   // set on a region's root voxel (its label): region is marked
}  // namespace mask

// make_worker() is called once per thread and returns the callable (it may own scratch buffers).
template <class T, class MakeWorker>
void for_each_line(T* data, const Dims& d, int axis, int threads, MakeWorker make_worker) {
  const int nx = d[0], ny = d[1], nz = d[2];
  constexpr int kTile = int(64 / sizeof(T)) > 8 ? int(64 / sizeof(T)) : 8;
#pragma omp parallel num_threads(threads)
  {
    auto work = make_worker();
    if (axis == 0) {
      const long rows = long(ny) * nz;
#pragma omp for schedule(static)
      for (long r = 0; r < rows; ++r) work(data + std::size_t(r) * nx, nx, int(r % ny), int(r / ny));
    } else {
      const int n = axis == 1 ? ny : nz;
      const int outer = axis == 1 ? nz : ny;
      const long tiles = (nx + kTile - 1) / kTile;
      std::vector<T> buf(std::size_t(kTile) * n);
#pragma omp for schedule(static)
      for (long t = 0; t < long(outer) * tiles; ++t) {
        const int o = int(t / tiles), i0 = int(t % tiles) * kTile, w = std::min(kTile, nx - i0);
        auto base = [&](int m) {
          return axis == 1 ? (std::size_t(o) * ny + m) * nx + i0 : (std::size_t(m) * ny + o) * nx + i0;
        };
        for (int m = 0; m < n; ++m) {
          const T* src = data + base(m);
          for (int u = 0; u < w; ++u) buf[std::size_t(u) * n + m] = src[u];
        }
        for (int u = 0; u < w; ++u) work(buf.data() + std::size_t(u) * n, n, i0 + u, o);
        for (int m = 0; m < n; ++m) {
          T* dst = data + base(m);
          for (int u = 0; u < w; ++u) dst[u] = buf[std::size_t(u) * n + m];
        }
      }
    }
  }
}

// Sets bit `dst` of every voxel that has a voxel with bit `src` within Chebyshev distance
// `radius` (inside the box), and clears it elsewhere. src may equal dst. Separable: a 1-D
// dilation along x, then y, then z (the Chebyshev ball is the product of three intervals).
// Along y and z whole rows slide at once: per x, the number of set bits in the window of rows
// [m - r, m + r] is kept up to date (add the row entering, subtract the row leaving, whose
// original bits a ring of 2r + 2 rows remembers), which vectorizes over x.
inline void dilate_bit(Buffer<std::uint8_t>& m, const Dims& d, std::uint8_t src, std::uint8_t dst, int radius,
                       int threads) {
  const int nx = d[0], ny = d[1], nz = d[2];
  const std::size_t sz = std::size_t(nx) * ny;
  const int r = radius;
  std::uint8_t* M = m.data();
  // x: one row at a time.
#pragma omp parallel num_threads(threads)
  {
    std::vector<std::uint8_t> in(nx);
#pragma omp for schedule(static)
    for (long row = 0; row < long(ny) * nz; ++row) {
      std::uint8_t* line = M + std::size_t(row) * nx;
      for (int i = 0; i < nx; ++i) in[i] = (line[i] & src) != 0;
      int count = 0;  // set bits in [i - r, i + r]
      for (int i = 0; i < std::min(r, nx); ++i) count += in[i];
      for (int i = 0; i < nx; ++i) {
        if (i + r < nx) count += in[i + r];
        if (i - r - 1 >= 0) count -= in[i - r - 1];
        line[i] = count ? std::uint8_t(line[i] | dst) : std::uint8_t(line[i] & ~dst);
      }
    }
  }
  // y and z: sliding windows of rows.
  auto slide = [nx, r, dst](std::uint8_t* base, int nrows, std::size_t stride, std::vector<std::uint8_t>& ring,
                            std::vector<std::uint16_t>& count) {
    const int slots = 2 * r + 2;
    ring.resize(std::size_t(slots) * nx);
    count.assign(nx, 0);
    for (int t = 0; t < nrows + r; ++t) {
      if (t < nrows) {  // row t enters
        const std::uint8_t* row = base + std::size_t(t) * stride;
        std::uint8_t* saved = ring.data() + std::size_t(t % slots) * nx;
        for (int i = 0; i < nx; ++i) {
          saved[i] = (row[i] & dst) != 0;
          count[i] = std::uint16_t(count[i] + saved[i]);
        }
      }
      const int leaving = t - 2 * r - 1;
      if (leaving >= 0) {
        const std::uint8_t* saved = ring.data() + std::size_t(leaving % slots) * nx;
        for (int i = 0; i < nx; ++i) count[i] = std::uint16_t(count[i] - saved[i]);
      }
      const int out = t - r;  // its window [out - r, out + r] is complete
      if (out >= 0) {
        std::uint8_t* row = base + std::size_t(out) * stride;
        for (int i = 0; i < nx; ++i) row[i] = count[i] ? std::uint8_t(row[i] | dst) : std::uint8_t(row[i] & ~dst);
      }
    }
  };
#pragma omp parallel num_threads(threads)
  {
    std::vector<std::uint8_t> ring;
    std::vector<std::uint16_t> count;
#pragma omp for schedule(static)
    for (int k = 0; k < nz; ++k) slide(M + std::size_t(k) * sz, ny, std::size_t(nx), ring, count);
#pragma omp for schedule(static)
    for (int j = 0; j < ny; ++j) slide(M + std::size_t(j) * nx, nz, sz, ring, count);
  }
}

}  // namespace hpv::leap
