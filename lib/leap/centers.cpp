#include "leap/centers.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <nanoflann.hpp>

#include "core/error.h"
#include "leap/edt.h"
#include "synthetic/synthetic.h"

namespace hpv::leap {

bool is_center(std::uint64_t seed, std::uint64_t index, double probability) {
  // The top 53 bits of SplitMix64 output number `index` as a uniform number in [0, 1).
  const double u = double(synthetic::splitmix64_at(seed ^ 0x6C65617067656E31ull, index) >> 11) * 0x1.0p-53;
  return u < probability;
}

namespace {

using u32 = std::uint32_t;

// Feature voxels as 16-bit coordinates (6 bytes each), seen by nanoflann as world points.
struct FeatureCloud {
  std::vector<std::array<std::uint16_t, 3>> pts;
  LeapGeometry geo;
  std::size_t kdtree_get_point_count() const { return pts.size(); }
  double kdtree_get_pt(std::size_t idx, std::size_t dim) const {
    const double s = dim == 0 ? geo.sx : dim == 1 ? geo.sy : geo.sz;
    return (pts[idx][dim] + 0.5) * s;
  }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const { return false; }
};

using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, FeatureCloud, double, u32>,
                                                 FeatureCloud, 3, u32>;

constexpr u32 kHas = 0x80000000u;  // S entry holds a value (kHas | S)

inline void atomic_max(u32* p, u32 value) {
  u32 cur = __atomic_load_n(p, __ATOMIC_RELAXED);
  while (cur < value && !__atomic_compare_exchange_n(p, &cur, value, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {
  }
}

}  // namespace

Buffer<std::uint32_t> leap_values_centers(Buffer<std::uint8_t>& m, const Buffer<std::uint32_t>& labels,
                                               const Grid& g, const LeapParams& p, LeapStats* stats) {
  const Dims& d = g.dims;
  const int nx = d[0], ny = d[1], nz = d[2];
  const std::size_t sz = std::size_t(nx) * ny;
  const std::ptrdiff_t n = std::ptrdiff_t(voxel_count(d));
  const int threads = thread_count(p.threads);
  const LeapGeometry geo = leap_geometry(g);
  std::uint8_t* M = m.data();
  const u32* L = labels.data();
  Buffer<u32> S(std::size_t(n), 0);

  // Regions with candidates: mark their root voxels (serial; roots are shared between threads).
  std::uint64_t candidates = 0;
  for (std::ptrdiff_t v = 0; v < n; ++v)
    if (M[v] & mask::kCandidate) {
      M[L[v]] |= mask::kRootMark;
      ++candidates;
    }
  FeatureCloud cloud;
  cloud.geo = geo;
  if (candidates > 0) {
    if (std::max({nx, ny, nz}) > 65536)
      throw InputError("--leap-method centers: at most 65536 voxels per axis (use --leap-method edt)");
    for (std::ptrdiff_t v = 0; v < n; ++v)
      if ((M[v] & mask::kFeature) && (M[L[v]] & mask::kRootMark))
        cloud.pts.push_back({std::uint16_t(v % nx), std::uint16_t((v / nx) % ny), std::uint16_t(v / std::ptrdiff_t(sz))});
  }
  for (std::ptrdiff_t v = 0; v < n; ++v) M[v] &= std::uint8_t(~mask::kRootMark);
  if (stats) {
    stats->tree_points = cloud.pts.size();
    stats->centers = stats->group_voxels = stats->exact_queries = 0;
  }
  if (candidates == 0) return S;

  std::unique_ptr<Tree> tree;
  if (!cloud.pts.empty()) {
    tree = std::make_unique<Tree>(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(16));  // builds the index
  }
  auto coords = [&](std::ptrdiff_t v) {
    return std::array<long, 3>{long(v % nx), long((v / nx) % ny), long(v / std::ptrdiff_t(sz))};
  };
  // The exact S of voxel v (no features at all: the whole volume is one region, d_f = +inf).
  auto exact = [&](std::ptrdiff_t v) -> u32 {
    if (!tree) return leap_steps(std::numeric_limits<double>::infinity(), geo);
    const auto c = coords(v);
    const double qp[3] = {(c[0] + 0.5) * geo.sx, (c[1] + 0.5) * geo.sy, (c[2] + 0.5) * geo.sz};
    u32 idx = 0;
    double d2 = 0;
    nanoflann::KNNResultSet<double, u32> rs(1);
    rs.init(&idx, &d2);
    tree->findNeighbors(rs, qp, nanoflann::SearchParams());
    const auto& f = cloud.pts[idx];
    return leap_steps(squared_distance(c[0] - f[0], c[1] - f[1], c[2] - f[2], geo), geo);
  };

  // 1+2: centres get their exact value.
  std::uint64_t centers = 0;
#pragma omp parallel for schedule(dynamic, 4096) reduction(+ : centers) num_threads(threads)
  for (std::ptrdiff_t v = 0; v < n; ++v)
    if ((M[v] & mask::kCandidate) && is_center(p.seed, std::uint64_t(v), p.center_probability)) {
      S[v] = kHas | exact(v);
      ++centers;
    }
  // 3: groups. A centre's own entry never changes (no group value exceeds an exact value).
  const double eps = 1e-9;  // keeps floating-point rounding from ever rounding a group value up
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
  for (std::ptrdiff_t v = 0; v < n; ++v) {
    if (!(M[v] & mask::kCandidate) || !is_center(p.seed, std::uint64_t(v), p.center_probability)) continue;
    const u32 sc = __atomic_load_n(&S[v], __ATOMIC_RELAXED) & ~kHas;
    const double radius = p.center_radius * sc * geo.unit;
    const double r2 = radius * radius;
    const auto c = coords(v);
    const long rx = long(radius / geo.sx), ry = long(radius / geo.sy), rz = long(radius / geo.sz);
    if (rx == 0 && ry == 0 && rz == 0) continue;
    for (long k = std::max(0L, c[2] - rz); k <= std::min<long>(nz - 1, c[2] + rz); ++k)
      for (long j = std::max(0L, c[1] - ry); j <= std::min<long>(ny - 1, c[1] + ry); ++j) {
        const double rest = r2 - squared_distance(0, j - c[1], k - c[2], geo);
        if (rest < 0) continue;
        const long ri = std::min(rx, long(std::sqrt(rest) / geo.sx) + 1);  // the row's extent (+1: rounding)
        const std::size_t row = std::size_t(k) * sz + std::size_t(j) * nx;
        for (long i = std::max(0L, c[0] - ri); i <= std::min<long>(nx - 1, c[0] + ri); ++i) {
          const std::size_t w = row + std::size_t(i);
          if (!(M[w] & mask::kCandidate)) continue;
          const u32 cur = __atomic_load_n(&S[w], __ATOMIC_RELAXED);
          // Any other voxel is at least reference_length = 8 units away, so its group value is at
          // most sc - 9: nothing to gain where the value is already sc - 8 or more.
          if ((cur & kHas) && (cur & ~kHas) + 8 >= sc) continue;
          const double dd = squared_distance(i - c[0], j - c[1], k - c[2], geo);
          if (dd > r2) continue;
          const double val = std::floor(double(sc) - std::sqrt(dd) / geo.unit - eps);
          if (val < 0) continue;
          atomic_max(&S[w], kHas | u32(val));
        }
      }
  }
  // 4: candidates without a value get their own query; then strip the marker.
  std::uint64_t grouped = 0, leftover = 0;
#pragma omp parallel for schedule(dynamic, 4096) reduction(+ : grouped, leftover) num_threads(threads)
  for (std::ptrdiff_t v = 0; v < n; ++v) {
    if (!(M[v] & mask::kCandidate)) continue;
    if (S[v] & kHas) {
      grouped += !is_center(p.seed, std::uint64_t(v), p.center_probability);
      S[v] &= ~kHas;
    } else {
      S[v] = exact(v);
      ++leftover;
    }
  }
  if (stats) {
    stats->centers = centers;
    stats->group_voxels = grouped;
    stats->exact_queries = centers + leftover;
  }
  return S;
}

}  // namespace hpv::leap
