// leapgen: integrated leap volumes (lib/leap, tools/leapgen). Every property is checked against
// brute force on small random volumes: regions by flood fill, features and distances by direct
// search over all feature voxels, the guard layer voxel by voxel.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <set>

#include "core/error.h"
#include "io/volume_io.h"
#include "leap/centers.h"
#include "leap/classify.h"
#include "leap/edt.h"
#include "leap/leap_volume.h"
#include "leap/quantize.h"
#include "leap/segment.h"
#include "support/run_tool.h"

namespace hpv {
namespace {

using leap::Dims;
using test::run_tool;
using test::TempDir;

constexpr double kInf = std::numeric_limits<double>::infinity();

std::size_t index_of(const Dims& d, int i, int j, int k) { return (std::size_t(k) * d[1] + j) * d[0] + i; }

// Random axis-aligned boxes of a few constant values over a base value; random dims, anisotropic
// spacing and origin. Equal values of touching boxes merge into one region.
Volume<float> random_blocks(std::uint32_t seed, int max_dim = 24, double noise = 0.0) {
  std::mt19937 rng(seed);
  auto uni = [&](double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); };
  auto pick = [&](int a, int b) { return std::uniform_int_distribution<int>(a, b)(rng); };
  Volume<float> v;
  for (int a = 0; a < 3; ++a) v.grid.dims[a] = pick(std::max(6, max_dim / 2), max_dim);
  v.grid.spacing = Vec3d(uni(0.6, 1.6), uni(0.6, 1.6), uni(0.6, 1.6));
  v.grid.origin = Vec3d(uni(-5, 5), uni(-5, 5), uni(-5, 5));
  const float palette[5] = {0.0f, 1.0f, 2.5f, 4.0f, 7.0f};
  v.data.assign(v.grid.voxel_count(), palette[pick(0, 4)]);
  const int boxes = pick(2, 7);
  for (int b = 0; b < boxes; ++b) {
    int lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      const int n = v.grid.dims[a];
      const int len = pick(std::min(n, 3), n);
      lo[a] = pick(0, n - len);
      hi[a] = lo[a] + len;
    }
    const float value = palette[pick(0, 4)];
    for (int k = lo[2]; k < hi[2]; ++k)
      for (int j = lo[1]; j < hi[1]; ++j)
        for (int i = lo[0]; i < hi[0]; ++i) v.data[index_of(v.grid.dims, i, j, k)] = value;
  }
  if (noise > 0) {
    std::normal_distribution<float> g(0.0f, float(noise));
    for (float& x : v.data) x += g(rng);
  }
  finalize_volume(v, "random_blocks");
  return v;
}

// ------------------------------------------------------------------ brute-force references

// Flood fill (6-connected, equal key); components are visited from their smallest index, so
// each label is the minimum voxel index of its component.
leap::Buffer<std::uint32_t> flood_labels(const std::vector<std::uint16_t>& q, const Dims& d, double range) {
  const auto key = leap::region_keys(range);
  const std::size_t n = leap::voxel_count(d);
  leap::Buffer<std::uint32_t> label(n, 0xFFFFFFFFu);
  std::deque<std::size_t> queue;
  for (std::size_t s = 0; s < n; ++s) {
    if (label[s] != 0xFFFFFFFFu) continue;
    label[s] = std::uint32_t(s);
    queue.push_back(s);
    while (!queue.empty()) {
      const std::size_t v = queue.front();
      queue.pop_front();
      const int i = int(v % d[0]), j = int((v / d[0]) % d[1]), k = int(v / (std::size_t(d[0]) * d[1]));
      const int nb[6][3] = {{i - 1, j, k}, {i + 1, j, k}, {i, j - 1, k}, {i, j + 1, k}, {i, j, k - 1}, {i, j, k + 1}};
      for (const auto& c : nb) {
        if (c[0] < 0 || c[1] < 0 || c[2] < 0 || c[0] >= d[0] || c[1] >= d[1] || c[2] >= d[2]) continue;
        const std::size_t w = index_of(d, c[0], c[1], c[2]);
        if (label[w] == 0xFFFFFFFFu && key[q[w]] == key[q[v]]) {
          label[w] = std::uint32_t(s);
          queue.push_back(w);
        }
      }
    }
  }
  return label;
}

struct Reference {
  Dims d;
  leap::LeapGeometry geo;
  std::vector<std::uint16_t> q;
  leap::Buffer<std::uint32_t> labels;
  std::vector<char> feature;
  std::vector<std::array<int, 3>> features;
  std::vector<double> d2;  // squared distance to the nearest feature (+inf: none)

  // Chebyshev distance to the nearest voxel of another label > guard (clipped to the box; with
  // box_faces the outside of the box counts as another label).
  bool candidate(std::size_t v, int guard, bool box_faces = false) const {
    const int i = int(v % d[0]), j = int((v / d[0]) % d[1]), k = int(v / (std::size_t(d[0]) * d[1]));
    if (box_faces && (std::min({i, j, k}) < guard || i >= d[0] - guard || j >= d[1] - guard || k >= d[2] - guard))
      return false;
    for (int c = std::max(0, k - guard); c <= std::min(d[2] - 1, k + guard); ++c)
      for (int b = std::max(0, j - guard); b <= std::min(d[1] - 1, j + guard); ++b)
        for (int a = std::max(0, i - guard); a <= std::min(d[0] - 1, i + guard); ++a)
          if (labels[index_of(d, a, b, c)] != labels[v]) return false;
    return true;
  }
  // The exact floor of the definition, written out independently of leap_steps.
  std::uint32_t steps(std::size_t v) const {
    if (d2[v] == kInf) return 32767;
    const double t = (std::sqrt(d2[v]) - geo.reach) / geo.unit;
    return t <= 0 ? 0 : t >= 32767 ? 32767 : std::uint32_t(std::floor(t));
  }
};

Reference reference(const Volume<float>& vol, double range) {
  Reference r;
  r.d = vol.grid.dims;
  r.geo = leap::leap_geometry(vol.grid);
  r.q = leap::quantize_volume(AnyVolume(vol), 1).q;
  r.labels = flood_labels(r.q, r.d, range);
  const Dims& d = r.d;
  const std::size_t n = leap::voxel_count(d);
  r.feature.assign(n, 0);
  for (int k = 0; k < d[2]; ++k)
    for (int j = 0; j < d[1]; ++j)
      for (int i = 0; i < d[0]; ++i) {
        const std::size_t v = index_of(d, i, j, k);
        for (int c = -1; c <= 1; ++c)
          for (int b = -1; b <= 1; ++b)
            for (int a = -1; a <= 1; ++a) {
              const int x = i + a, y = j + b, z = k + c;
              if (x < 0 || y < 0 || z < 0 || x >= d[0] || y >= d[1] || z >= d[2]) continue;
              if (r.labels[index_of(d, x, y, z)] != r.labels[v]) r.feature[v] = 1;
            }
        if (r.feature[v]) r.features.push_back({i, j, k});
      }
  r.d2.assign(n, kInf);
  for (int k = 0; k < d[2]; ++k)
    for (int j = 0; j < d[1]; ++j)
      for (int i = 0; i < d[0]; ++i) {
        double best = kInf;
        for (const auto& f : r.features) {
          const double x = double(i - f[0]) * r.geo.sx, y = double(j - f[1]) * r.geo.sy, z = double(k - f[2]) * r.geo.sz;
          best = std::min(best, (x * x + y * y) + z * z);
        }
        r.d2[index_of(d, i, j, k)] = best;
      }
  return r;
}

// Rounded mean q of each region.
std::map<std::uint32_t, std::uint16_t> region_means(const Reference& r) {
  std::map<std::uint32_t, std::pair<std::uint64_t, std::uint64_t>> acc;
  for (std::size_t v = 0; v < r.q.size(); ++v) {
    acc[r.labels[v]].first += r.q[v];
    acc[r.labels[v]].second += 1;
  }
  std::map<std::uint32_t, std::uint16_t> mean;
  for (const auto& [l, sc] : acc) mean[l] = std::uint16_t((sc.first + sc.second / 2) / sc.second);
  return mean;
}

// Checks a built leap volume against the reference: leap values never above the exact bound
// (and equal to it for edt), leap voxels exactly where the definition puts them (edt), the guard
// layer, untouched density elsewhere, and the stencil invariant.
void check_leap_volume(const LeapVolume& lv, const Reference& r, int guard, bool exact_method,
                       std::uint64_t* leaps_out = nullptr, bool box_faces = false) {
  const Dims& d = r.d;
  const std::size_t n = leap::voxel_count(d);
  ASSERT_EQ(lv.data.size(), n);
  const auto mean = region_means(r);
  std::uint64_t leaps = 0;
  std::vector<char> near_leap(n, 0);  // within Chebyshev distance G of a leap voxel
  for (std::size_t v = 0; v < n; ++v) {
    if (!lv.is_leap(v)) continue;
    ++leaps;
    const std::uint32_t s = lv.data[v] & kLeapValueMask;
    ASSERT_TRUE(r.candidate(v, guard, box_faces)) << "leap voxel " << v << " is not a candidate";
    ASSERT_GE(s, 8u) << "leap shorter than the reference length at " << v;
    // Never overestimated: S * unit <= d_f - |spacing|.
    if (r.d2[v] < kInf) {
      ASSERT_LE(s * lv.leap_unit, std::sqrt(r.d2[v]) - r.geo.reach + 1e-12) << "voxel " << v;
    }
    if (exact_method) {
      ASSERT_EQ(s, r.steps(v)) << "voxel " << v;
    } else {
      ASSERT_LE(s, r.steps(v)) << "voxel " << v;
    }
    const int i = int(v % d[0]), j = int((v / d[0]) % d[1]), k = int(v / (std::size_t(d[0]) * d[1]));
    for (int c = std::max(0, k - guard); c <= std::min(d[2] - 1, k + guard); ++c)
      for (int b = std::max(0, j - guard); b <= std::min(d[1] - 1, j + guard); ++b)
        for (int a = std::max(0, i - guard); a <= std::min(d[0] - 1, i + guard); ++a) near_leap[index_of(d, a, b, c)] = 1;
  }
  if (exact_method) {
    for (std::size_t v = 0; v < n; ++v)
      ASSERT_EQ(lv.is_leap(v), r.candidate(v, guard, box_faces) && r.steps(v) >= 8) << "voxel " << v;
  }
  // Guard voxels hold the region mean; all other density voxels keep q.
  for (std::size_t v = 0; v < n; ++v) {
    if (lv.is_leap(v)) continue;
    if (near_leap[v]) {
      ASSERT_EQ(lv.data[v], mean.at(r.labels[v])) << "guard voxel " << v;
    } else {
      ASSERT_EQ(lv.data[v], r.q[v]) << "density voxel " << v;
    }
  }
  // Every 2x2x2 stencil with a leap voxel: only leap and guard voxels of that one region.
  for (int k = 0; k + 1 < std::max(2, d[2]); ++k)
    for (int j = 0; j + 1 < std::max(2, d[1]); ++j)
      for (int i = 0; i + 1 < std::max(2, d[0]); ++i) {
        std::vector<std::size_t> st;
        for (int c = 0; c < 2; ++c)
          for (int b = 0; b < 2; ++b)
            for (int a = 0; a < 2; ++a)
              st.push_back(index_of(d, std::min(i + a, d[0] - 1), std::min(j + b, d[1] - 1), std::min(k + c, d[2] - 1)));
        std::size_t leap_voxel = n;
        for (std::size_t v : st)
          if (lv.is_leap(v)) leap_voxel = v;
        if (leap_voxel == n) continue;
        for (std::size_t v : st) {
          ASSERT_EQ(r.labels[v], r.labels[leap_voxel]) << "stencil at " << i << "," << j << "," << k;
          if (!lv.is_leap(v)) {
            ASSERT_EQ(lv.data[v], mean.at(r.labels[v])) << "stencil at " << i << "," << j << "," << k;
          }
        }
      }
  if (leaps_out) *leaps_out = leaps;
}

// ------------------------------------------------------------------ quantization

TEST(LeapQuantize, ErrorWithinHalfQuantum) {
  Volume<float> v;
  v.grid.dims = {17, 13, 11};
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-3.5f, 12.25f);
  for (std::size_t i = 0; i < v.grid.voxel_count(); ++i) v.data.push_back(u(rng));
  finalize_volume(v, "t");
  const auto qz = leap::quantize_volume(AnyVolume(v), 2);
  EXPECT_DOUBLE_EQ(qz.offset, v.min_value);
  EXPECT_DOUBLE_EQ(qz.scale, (v.max_value - v.min_value) / 32767);
  std::uint16_t lo = 65535, hi = 0;
  for (std::size_t i = 0; i < v.data.size(); ++i) {
    EXPECT_LE(std::abs(qz.q[i] * qz.scale + qz.offset - v.data[i]), 0.5 * qz.scale * (1 + 1e-9)) << i;
    lo = std::min(lo, qz.q[i]);
    hi = std::max(hi, qz.q[i]);
  }
  EXPECT_EQ(lo, 0);
  EXPECT_EQ(hi, 32767);
}

TEST(LeapQuantize, IntegerValuesStayDistinct) {
  // CT-like: i16 stored as u16 + offset, 30001 distinct values in use; and every u8 value.
  Volume<std::uint16_t> v;
  v.grid.dims = {30001, 1, 1};
  v.value_offset = -32768;
  for (int i = 0; i < 30001; ++i) v.data.push_back(std::uint16_t(31768 + i));  // -1000 .. 29000
  finalize_volume(v, "t");
  auto q = leap::quantize_volume(AnyVolume(v), 2).q;
  for (std::size_t i = 1; i < q.size(); ++i) ASSERT_LT(q[i - 1], q[i]) << i;
  Volume<std::uint8_t> b;
  b.grid.dims = {256, 1, 1};
  for (int i = 0; i < 256; ++i) b.data.push_back(std::uint8_t(255 - i));
  finalize_volume(b, "t");
  q = leap::quantize_volume(AnyVolume(b), 1).q;
  for (std::size_t i = 1; i < q.size(); ++i) ASSERT_GT(q[i - 1], q[i]) << i;
}

TEST(LeapQuantize, ConstantVolume) {
  Volume<float> v;
  v.grid.dims = {4, 5, 6};
  v.data.assign(120, 2.75f);
  finalize_volume(v, "t");
  const auto qz = leap::quantize_volume(AnyVolume(v), 2);
  EXPECT_EQ(qz.scale, 1.0);
  EXPECT_EQ(qz.offset, 2.75);
  for (auto x : qz.q) ASSERT_EQ(x, 0);
}

// ------------------------------------------------------------------ segmentation

TEST(LeapSegment, RangeZeroGivesExactlyTheConstantRegions) {
  // Boxes of distinct constants on a background: the regions are the connected pieces of
  // equal value, exactly as a flood fill finds them.
  for (std::uint32_t seed = 1; seed <= 8; ++seed) {
    const auto vol = random_blocks(seed);
    const auto q = leap::quantize_volume(AnyVolume(vol), 1).q;
    const auto labels = leap::segment_regions(q, vol.grid.dims, 0.0, 2);
    EXPECT_EQ(labels, flood_labels(q, vol.grid.dims, 0.0)) << "seed " << seed;
    // and every region is a set of equal original values
    std::map<std::uint32_t, float> value;
    for (std::size_t v = 0; v < labels.size(); ++v) {
      auto [it, fresh] = value.emplace(labels[v], vol.data[v]);
      ASSERT_EQ(it->second, vol.data[v]);
    }
  }
}

TEST(LeapSegment, TwoBoxesTouchingOnlyAtAnEdgeAreTwoRegions) {
  Volume<float> v;
  v.grid.dims = {4, 4, 1};
  v.data = {1, 1, 0, 0,  //
            1, 1, 0, 0,  //
            0, 0, 1, 1,  //
            0, 0, 1, 1};
  finalize_volume(v, "t");
  const auto q = leap::quantize_volume(AnyVolume(v), 1).q;
  const auto labels = leap::segment_regions(q, v.grid.dims, 0.0, 1);
  EXPECT_EQ(leap::count_regions(labels, 1), 4u);
  EXPECT_EQ(labels[0], 0u);
  EXPECT_EQ(labels[15], 10u);
  EXPECT_EQ(labels[3], 2u);
  EXPECT_EQ(labels[12], 8u);
}

TEST(LeapSegment, LabelsIndependentOfThreadCount) {
  for (std::uint32_t seed = 11; seed <= 14; ++seed)
    for (double range : {0.0, 0.05, 0.3}) {
      const auto vol = random_blocks(seed, 40, 0.15);
      const auto q = leap::quantize_volume(AnyVolume(vol), 1).q;
      const auto one = leap::segment_regions(q, vol.grid.dims, range, 1);
      for (int t : {2, 3, 7}) EXPECT_EQ(leap::segment_regions(q, vol.grid.dims, range, t), one) << seed << " " << t;
      EXPECT_EQ(one, flood_labels(q, vol.grid.dims, range)) << seed;
    }
}

TEST(LeapSegment, EveryRegionSpansLessThanTheRange) {
  for (std::uint32_t seed = 21; seed <= 24; ++seed) {
    const auto vol = random_blocks(seed, 24, 0.3);
    const auto qz = leap::quantize_volume(AnyVolume(vol), 1);
    for (double range : {0.01, 0.05, 0.2, 1.0}) {
      const auto labels = leap::segment_regions(qz.q, vol.grid.dims, range, 2);
      EXPECT_EQ(labels, flood_labels(qz.q, vol.grid.dims, range));
      std::map<std::uint32_t, std::pair<int, int>> span;
      for (std::size_t v = 0; v < labels.size(); ++v) {
        auto [it, fresh] = span.emplace(labels[v], std::pair<int, int>{qz.q[v], qz.q[v]});
        it->second.first = std::min<int>(it->second.first, qz.q[v]);
        it->second.second = std::max<int>(it->second.second, qz.q[v]);
      }
      for (const auto& [l, s] : span) {
        ASSERT_LT(s.second - s.first, range * 32767) << "range " << range;
        ASSERT_LT((s.second - s.first) * qz.scale, range * (qz.max_value - qz.min_value));
      }
      if (range < 1) {
        EXPECT_GT(span.size(), 1u);
      }
    }
  }
}

// ------------------------------------------------------------------ features and EDT

TEST(LeapEdt, FeaturesAndLeapValuesEqualBruteForce) {
  for (std::uint32_t seed = 31; seed <= 40; ++seed) {
    const auto vol = random_blocks(seed);
    const Reference r = reference(vol, 0.0);
    leap::Buffer<std::uint8_t> m(r.q.size(), 0);
    const auto features = leap::mark_features(r.labels, r.d, m, 2);
    EXPECT_EQ(features, r.features.size());
    for (std::size_t v = 0; v < m.size(); ++v) ASSERT_EQ((m[v] & leap::mask::kFeature) != 0, r.feature[v] != 0) << v;
    const auto steps = leap::leap_values_edt(m, vol.grid, 2);
    for (std::size_t v = 0; v < m.size(); ++v) ASSERT_EQ(steps[v], r.steps(v)) << "seed " << seed << " voxel " << v;
    for (int g = 1; g <= 3; ++g) {
      auto mg = m;
      leap::mark_candidates(mg, r.d, g, 2);
      for (std::size_t v = 0; v < m.size(); ++v)
        ASSERT_EQ((mg[v] & leap::mask::kCandidate) != 0, r.candidate(v, g)) << "seed " << seed << " G " << g;
    }
  }
}

TEST(LeapEdt, LocalSearchEqualsTheTransform) {
  // The shell search used for sparse candidates gives the EDT's values bit for bit.
  for (std::uint32_t seed = 101; seed <= 108; ++seed) {
    const auto vol = random_blocks(seed, 24, seed % 2 ? 0.0 : 0.02);
    const Reference r = reference(vol, seed % 2 ? 0.0 : 0.05);
    leap::Buffer<std::uint8_t> m(r.q.size(), 0);
    leap::mark_features(r.labels, r.d, m, 2);
    const auto cands = leap::mark_candidates(m, r.d, 1 + int(seed % 3), 2);
    const auto edt = leap::leap_values_edt(m, vol.grid, 2);
    leap::Buffer<std::uint32_t> local;
    ASSERT_TRUE(leap::leap_values_local(m, vol.grid, 2, std::uint64_t(1) << 40, local));
    for (std::size_t v = 0; v < m.size(); ++v) {
      if (m[v] & leap::mask::kCandidate) {
        ASSERT_EQ(local[v], edt[v]) << "seed " << seed << " voxel " << v;
      }
    }
    if (cands > 10) {
      EXPECT_FALSE(leap::leap_values_local(m, vol.grid, 1, 10, local));
    }
  }
}

TEST(LeapEdt, ThinAndFlatVolumes) {
  // Lines and planes exercise the passes with one-voxel axes.
  for (Dims d : {Dims{40, 1, 1}, Dims{1, 1, 37}, Dims{23, 19, 1}, Dims{1, 29, 2}}) {
    Volume<float> v;
    v.grid.dims = d;
    v.grid.spacing = Vec3d(0.7, 1.3, 0.9);
    for (std::size_t i = 0; i < v.grid.voxel_count(); ++i) v.data.push_back(i % 17 < 12 ? 1.0f : 0.0f);
    finalize_volume(v, "t");
    const Reference r = reference(v, 0.0);
    leap::Buffer<std::uint8_t> m(r.q.size(), 0);
    leap::mark_features(r.labels, r.d, m, 2);
    const auto steps = leap::leap_values_edt(m, v.grid, 2);
    for (std::size_t i = 0; i < m.size(); ++i) ASSERT_EQ(steps[i], r.steps(i)) << i;
  }
}

// ------------------------------------------------------------------ the built volume

// The tests of the definition check the clipped neighbourhood (guard_box_faces off) unless they
// turn the box-face guards on themselves; leapgen's default is on.
LeapParams params(int guard, double range, LeapMethod method = LeapMethod::Edt) {
  LeapParams p;
  p.guard_box_faces = false;
  p.guard = guard;
  p.range = range;
  p.method = method;
  return p;
}

TEST(LeapBuild, EdtMatchesTheDefinitionAndKeepsTheGuardInvariant) {
  std::uint64_t total_leaps = 0;
  for (std::uint32_t seed = 41; seed <= 52; ++seed) {
    const auto vol = random_blocks(seed);
    const Reference r = reference(vol, 0.0);
    for (int g : {1, 2, 3}) {
      LeapStats st;
      const LeapVolume lv = build_leap_volume(AnyVolume(vol), params(g, 0.0), &st);
      std::uint64_t leaps = 0;
      check_leap_volume(lv, r, g, true, &leaps);
      if (HasFatalFailure()) return;
      EXPECT_EQ(st.leap_voxels, leaps);
      total_leaps += leaps;
    }
  }
  EXPECT_GT(total_leaps, 1000u);  // the volumes do exercise leap voxels
}

TEST(LeapBuild, GuardBoxFacesKeepsLeapsAwayFromTheFaces) {
  std::uint64_t total_leaps = 0;
  for (std::uint32_t seed = 53; seed <= 58; ++seed) {
    const auto vol = random_blocks(seed);
    const Reference r = reference(vol, 0.0);
    for (int g : {1, 2}) {
      LeapParams p = params(g, 0.0);
      p.guard_box_faces = true;
      const LeapVolume lv = build_leap_volume(AnyVolume(vol), p);
      std::uint64_t leaps = 0;
      check_leap_volume(lv, r, g, true, &leaps, true);
      if (HasFatalFailure()) return;
      total_leaps += leaps;
      EXPECT_EQ(lv.parameters["guard_box_faces"], true);
    }
  }
  EXPECT_GT(total_leaps, 100u);
  // A constant volume: leap voxels inside, a guard layer G thick at every face.
  Volume<float> v;
  v.grid.dims = {9, 8, 7};
  v.data.assign(v.grid.voxel_count(), 1.5f);
  finalize_volume(v, "t");
  LeapParams p = params(2, 0.0);
  p.guard_box_faces = true;
  const LeapVolume lv = build_leap_volume(AnyVolume(v), p);
  for (int k = 0; k < 7; ++k)
    for (int j = 0; j < 8; ++j)
      for (int i = 0; i < 9; ++i) {
        const bool inner = i >= 2 && i <= 6 && j >= 2 && j <= 5 && k >= 2 && k <= 4;
        ASSERT_EQ(lv.data[index_of(v.grid.dims, i, j, k)], inner ? (kLeapBit | 32767) : 0) << i << " " << j << " " << k;
      }
}

TEST(LeapBuild, RangeAboveZeroOnNoisyBlocks) {
  std::uint64_t total_leaps = 0;
  for (std::uint32_t seed = 61; seed <= 66; ++seed) {
    const auto vol = random_blocks(seed, 24, 0.05);
    for (double range : {0.02, 0.1}) {
      const Reference r = reference(vol, range);
      const LeapVolume lv = build_leap_volume(AnyVolume(vol), params(2, range));
      std::uint64_t leaps = 0;
      check_leap_volume(lv, r, 2, true, &leaps);
      if (HasFatalFailure()) return;
      total_leaps += leaps;
    }
  }
  EXPECT_GT(total_leaps, 100u);
}

TEST(LeapBuild, CentersNeverExceedTheExactValues) {
  std::uint64_t total_leaps = 0, grouped = 0;
  for (std::uint32_t seed = 71; seed <= 75; ++seed) {
    const auto vol = random_blocks(seed);
    const Reference r = reference(vol, 0.0);
    for (double prob : {0.1, 0.25, 1.0})
      for (double radius : {0.0, 0.25, 1.0}) {
        LeapParams p = params(2, 0.0, LeapMethod::Centers);
        p.center_probability = prob;
        p.center_radius = radius;
        p.seed = seed;
        LeapStats st;
        const LeapVolume lv = build_leap_volume(AnyVolume(vol), p, &st);
        std::uint64_t leaps = 0;
        check_leap_volume(lv, r, 2, radius == 0.0, &leaps);  // no groups: every value is exact
        if (HasFatalFailure()) return;
        total_leaps += leaps;
        grouped += st.group_voxels;
        EXPECT_EQ(st.exact_queries + st.group_voxels, st.candidate_voxels);
      }
  }
  EXPECT_GT(total_leaps, 1000u);
  EXPECT_GT(grouped, 1000u);
}

TEST(LeapBuild, PointsWithinTheLeapHaveStencilsInTheRegion) {
  // The guarantee itself: any point within S * leap_unit of a leap voxel's centre has a
  // trilinear stencil (clamp-to-edge) made only of voxels of that voxel's region.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  std::uint64_t checked = 0;
  for (std::uint32_t seed = 81; seed <= 88; ++seed) {
    const auto vol = random_blocks(seed);
    const Grid& g = vol.grid;
    const LeapVolume lv = build_leap_volume(AnyVolume(vol), params(1, 0.0));
    const auto labels = flood_labels(leap::quantize_volume(AnyVolume(vol), 1).q, g.dims, 0.0);
    for (std::size_t v = 0; v < lv.data.size(); ++v) {
      if (!lv.is_leap(v)) continue;
      const double len = lv.leap_length(v);
      const int ci = int(v % g.dims[0]), cj = int((v / g.dims[0]) % g.dims[1]),
                ck = int(v / (std::size_t(g.dims[0]) * g.dims[1]));
      for (int t = 0; t < 8; ++t) {
        Vec3d dir(u(rng), u(rng), u(rng));
        if (length(dir) < 1e-3) continue;
        dir = dir * (len * (t == 0 ? 1.0 : std::abs(u(rng))) / length(dir));
        // the point in voxel-index space (voxel centres at integers)
        const double p[3] = {ci + dir.x / g.spacing.x, cj + dir.y / g.spacing.y, ck + dir.z / g.spacing.z};
        bool inside = true;
        int lo[3];
        for (int a = 0; a < 3; ++a) {
          if (p[a] < -0.5 || p[a] > g.dims[a] - 0.5) inside = false;  // rays end at the box
          lo[a] = int(std::floor(p[a]));
        }
        if (!inside) continue;
        for (int c = 0; c < 2; ++c)
          for (int b = 0; b < 2; ++b)
            for (int a = 0; a < 2; ++a) {
              const int x = std::clamp(lo[0] + a, 0, g.dims[0] - 1), y = std::clamp(lo[1] + b, 0, g.dims[1] - 1),
                        z = std::clamp(lo[2] + c, 0, g.dims[2] - 1);
              ASSERT_EQ(labels[index_of(g.dims, x, y, z)], labels[v]) << "seed " << seed << " voxel " << v;
            }
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 10000u);
}

TEST(LeapBuild, ConstantVolumeIsOneRegionWithoutFeatures) {
  Volume<float> v;
  v.grid.dims = {9, 7, 5};
  v.grid.spacing = Vec3d(1, 2, 0.5);
  v.data.assign(v.grid.voxel_count(), 3.5f);
  finalize_volume(v, "t");
  LeapStats st;
  const LeapVolume lv = build_leap_volume(AnyVolume(v), params(2, 0.0), &st);
  EXPECT_EQ(st.regions, 1u);
  EXPECT_EQ(st.feature_voxels, 0u);
  EXPECT_EQ(lv.quant_scale, 1.0);
  EXPECT_EQ(lv.quant_offset, 3.5);
  EXPECT_EQ(lv.leap_unit, 0.5 / 8);
  // d_f = +inf: every voxel leaps as far as the encoding allows.
  for (auto x : lv.data) ASSERT_EQ(x, kLeapBit | 32767);
  EXPECT_EQ(st.leap_voxels, v.grid.voxel_count());
}

TEST(LeapBuild, NoiseHasNoLeapVoxels) {
  Volume<float> v;
  v.grid.dims = {20, 18, 16};
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(0, 1);
  for (std::size_t i = 0; i < v.grid.voxel_count(); ++i) v.data.push_back(u(rng));
  finalize_volume(v, "t");
  const auto q = leap::quantize_volume(AnyVolume(v), 1).q;
  for (LeapMethod m : {LeapMethod::Edt, LeapMethod::Centers}) {
    LeapStats st;
    const LeapVolume lv = build_leap_volume(AnyVolume(v), params(2, 0.0, m), &st);
    EXPECT_EQ(st.leap_voxels, 0u);
    EXPECT_EQ(st.guard_voxels, 0u);
    EXPECT_EQ(lv.data, q);  // unchanged density
    EXPECT_GT(st.regions, v.grid.voxel_count() / 2);
  }
}

TEST(LeapBuild, OutputIndependentOfThreadCount) {
  const auto vol = random_blocks(91, 40, 0.02);
  for (LeapMethod m : {LeapMethod::Edt, LeapMethod::Centers}) {
    LeapParams p = params(2, 0.05, m);
    p.threads = 1;
    const LeapVolume one = build_leap_volume(AnyVolume(vol), p);
    for (int t : {2, 3}) {
      p.threads = t;
      EXPECT_EQ(build_leap_volume(AnyVolume(vol), p).data, one.data) << leap_method_name(m) << " " << t;
    }
  }
}

TEST(LeapBuild, RvalueOverloadFreesTheInputAndGivesTheSameResult) {
  const auto vol = random_blocks(92);
  const LeapVolume a = build_leap_volume(AnyVolume(vol), params(2, 0.0));
  AnyVolume moved(vol);
  const LeapVolume b = build_leap_volume(std::move(moved), params(2, 0.0));
  EXPECT_EQ(a.data, b.data);
  EXPECT_EQ(std::get<Volume<float>>(moved).data.capacity(), 0u);
}

TEST(LeapBuild, StatsJson) {
  const auto vol = random_blocks(93);
  LeapStats st;
  const LeapVolume lv = build_leap_volume(AnyVolume(vol), params(2, 0.0), &st);
  const nlohmann::json& j = lv.stats;
  for (const char* k : {"regions", "regions_with_leap_voxels", "leap_fraction", "guard_fraction", "mean_leap",
                        "max_leap", "seconds", "peak_rss_bytes"})
    EXPECT_TRUE(j.contains(k)) << k;
  for (const char* k : {"quantize", "segment", "features", "edt", "classify", "total"})
    EXPECT_TRUE(j["seconds"].contains(k)) << k;
  EXPECT_EQ(j["leap_voxels"].get<std::uint64_t>(), st.leap_voxels);
  EXPECT_DOUBLE_EQ(j["max_leap"]["world"].get<double>(), st.max_leap_steps * lv.leap_unit);
  EXPECT_DOUBLE_EQ(j["mean_leap"]["voxels"].get<double>(),
                   st.mean_leap_steps * lv.leap_unit / vol.grid.reference_length());
  EXPECT_EQ(lv.parameters["guard"], 2);
  EXPECT_EQ(lv.parameters["leap_method"], "edt");
}

// ------------------------------------------------------------------ parameters

template <class F>
void expect_input_error(F&& f, const std::string& part) {
  try {
    f();
    ADD_FAILURE() << "no InputError (wanted '" << part << "')";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
  }
}

TEST(LeapParams, BadParametersRefused) {
  struct Case {
    LeapParams p;
    std::string part;
  };
  std::vector<Case> cases;
  auto add = [&](auto change, const std::string& part) {
    LeapParams p;
    change(p);
    cases.push_back({p, part});
  };
  add([](LeapParams& p) { p.range = -0.01; }, "--range");
  add([](LeapParams& p) { p.range = 1.5; }, "--range");
  add([](LeapParams& p) { p.range = std::nan(""); }, "--range");
  add([](LeapParams& p) { p.guard = 0; }, "--guard");
  add([](LeapParams& p) { p.guard = 65; }, "--guard");
  add([](LeapParams& p) { p.center_probability = 0; }, "--center-probability");
  add([](LeapParams& p) { p.center_probability = 1.01; }, "--center-probability");
  add([](LeapParams& p) { p.center_radius = -0.1; }, "--center-radius");
  add([](LeapParams& p) { p.center_radius = 2; }, "--center-radius");
  add([](LeapParams& p) { p.threads = -1; }, "--threads");
  const auto vol = random_blocks(1, 8);
  for (const auto& c : cases) {
    expect_input_error([&] { validate_leap_params(c.p); }, c.part);
    expect_input_error([&] { build_leap_volume(AnyVolume(vol), c.p); }, c.part);
  }
  expect_input_error([] { parse_leap_method("kdtree"); }, "--leap-method");
  EXPECT_EQ(parse_leap_method("centers"), LeapMethod::Centers);
  LeapParams ok;
  ok.guard = 64;
  ok.range = 1;
  ok.center_probability = 1;
  ok.center_radius = 0;
  EXPECT_NO_THROW(validate_leap_params(ok));
}

TEST(LeapCenters, ChoiceOfCentresIsDeterministic) {
  int hits = 0;
  for (std::uint64_t i = 0; i < 100000; ++i) {
    const bool c = leap::is_center(7, i, 0.25);
    EXPECT_EQ(c, leap::is_center(7, i, 0.25));
    hits += c;
  }
  EXPECT_NEAR(hits / 100000.0, 0.25, 0.01);
  for (std::uint64_t i = 0; i < 1000; ++i) EXPECT_TRUE(leap::is_center(3, i, 1.0));
}

// ------------------------------------------------------------------ files

TEST(LeapIo, RoundTrip) {
  TempDir dir;
  const std::string path = dir.file("leap.h5");
  const auto vol = random_blocks(95, 30);
  const LeapVolume lv = build_leap_volume(AnyVolume(vol), params(2, 0.0));
  ArtifactInfo info;
  info.tool = "test";
  info.parameters = {{"guard", 2}, {"answer", 42}};
  info.inputs = {"random_blocks(95)"};
  write_leap_volume(lv, path, info);
  const LeapVolume back = read_leap_volume(path);
  EXPECT_EQ(back.data, lv.data);
  EXPECT_EQ(back.grid.dims, lv.grid.dims);
  EXPECT_EQ(back.grid.spacing.x, lv.grid.spacing.x);
  EXPECT_EQ(back.grid.spacing.z, lv.grid.spacing.z);
  EXPECT_EQ(back.grid.origin.y, lv.grid.origin.y);
  EXPECT_EQ(back.quant_scale, lv.quant_scale);
  EXPECT_EQ(back.quant_offset, lv.quant_offset);
  EXPECT_EQ(back.min_value, lv.min_value);
  EXPECT_EQ(back.max_value, lv.max_value);
  EXPECT_EQ(back.leap_unit, lv.leap_unit);
  EXPECT_EQ(back.guard, 2);
  EXPECT_EQ(back.range, 0.0);
  EXPECT_EQ(back.parameters["answer"], 42);
  EXPECT_EQ(back.stats["leap_voxels"], lv.stats["leap_voxels"]);
  EXPECT_TRUE(back.stats["seconds"].contains("write"));
  const ArtifactInfo a = read_artifact_attributes(path);
  EXPECT_EQ(a.format, kLeapFormat);
  EXPECT_EQ(a.tool, "test");
  EXPECT_EQ(a.inputs, info.inputs);
  // A leap volume is not a plain volume.
  expect_input_error([&] { load_volume(path); }, "is a 'hpvkit.leapvolume/1' artifact, expected 'hpvkit.volume/1'");
}

TEST(LeapIo, RoundTripOfManyChunks) {
  // Several 64^3 chunks with partial edge chunks, compressed in parallel outside HDF5's filter
  // pipeline: HDF5 must read back exactly what was written, smooth and noisy chunks alike.
  Volume<float> v;
  v.grid.dims = {130, 67, 70};
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(0, 1);
  for (int k = 0; k < 70; ++k)
    for (int j = 0; j < 67; ++j)
      for (int i = 0; i < 130; ++i) v.data.push_back(i < 65 ? (k < 35 ? 0.25f : 0.75f) : u(rng));
  finalize_volume(v, "t");
  const LeapVolume lv = build_leap_volume(AnyVolume(v), params(2, 0.0));
  EXPECT_GT(lv.stats["leap_voxels"].get<double>(), 0);
  TempDir dir;
  write_leap_volume(lv, dir.file("big.h5"), ArtifactInfo{});
  EXPECT_EQ(read_leap_volume(dir.file("big.h5")).data, lv.data);
}

TEST(LeapIo, RefusesOtherFiles) {
  TempDir dir;
  const std::string vol_path = dir.file("volume.h5");
  ArtifactInfo info;
  info.tool = "test";
  save_volume(AnyVolume(random_blocks(96, 8)), vol_path, info);
  expect_input_error([&] { read_leap_volume(vol_path); },
                     vol_path + ": is a 'hpvkit.volume/1' artifact, expected 'hpvkit.leapvolume/1'");
  const std::string text = dir.file("text.h5");
  std::ofstream(text) << "not hdf5\n";
  expect_input_error([&] { read_leap_volume(text); }, text + ": not an HDF5 file");
  expect_input_error([&] { read_leap_volume(dir.file("missing.h5")); }, "missing.h5: cannot open");
  // A file claiming the format but lacking the dataset or an attribute.
  const std::string fake = dir.file("fake.h5");
  {
    hid_t f = H5Fcreate(fake.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    ArtifactInfo a;
    a.format = kLeapFormat;
    write_artifact_attributes(f, a);
    H5Fclose(f);
  }
  expect_input_error([&] { read_leap_volume(fake); }, "no dataset '/leap'");
  const std::string partial = dir.file("partial.h5");
  {
    hid_t f = H5Fcreate(partial.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    ArtifactInfo a;
    a.format = kLeapFormat;
    write_artifact_attributes(f, a);
    hsize_t dims[3] = {2, 3, 4};
    hid_t sp = H5Screate_simple(3, dims, nullptr);
    hid_t ds = H5Dcreate2(f, "leap", H5T_STD_U16LE, sp, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    H5Dclose(ds);
    H5Sclose(sp);
    H5Fclose(f);
  }
  expect_input_error([&] { read_leap_volume(partial); }, "missing attribute 'spacing'");
}

// ------------------------------------------------------------------ the tool

TEST(LeapCli, BuildsAFileAndStats) {
  TempDir dir;
  const std::string out = dir.file("sl.h5"), stats = dir.file("sl.json");
  auto r = run_tool("leapgen", "'synthetic:shepp-logan?n=48' -q --range 0.01 -o " + out + " --stats " + stats);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(r.output.empty()) << r.output;
  const LeapVolume lv = read_leap_volume(out);
  EXPECT_EQ(lv.grid.dims, (std::array<int, 3>{48, 48, 48}));
  EXPECT_EQ(lv.range, 0.01);
  std::ifstream in(stats);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_GT(j["leap_voxels"].get<double>(), 0);
  EXPECT_GT(j["peak_rss_bytes"].get<double>(), 0);
  for (const char* k : {"load", "quantize", "segment", "features", "edt", "classify", "write", "total"})
    EXPECT_TRUE(j["seconds"].contains(k)) << k;
  const ArtifactInfo a = read_artifact_attributes(out);
  EXPECT_EQ(a.tool, "leapgen");
  EXPECT_EQ(a.parameters["range"], 0.01);
  EXPECT_EQ(a.parameters["guard"], 2);
  EXPECT_EQ(a.inputs, std::vector<std::string>{"synthetic:shepp-logan?n=48"});
  // The centers method on the CT head (a raw file with reader options).
  const std::string head = test::shared_data("volumes/headsq_64x64x93_int16le.raw.gz");
  if (test::file_exists(head)) {
    r = run_tool("leapgen", "'" + head + "' --dims 64x64x93 --dtype i16 --spacing 3.2,3.2,1.5 --range 0.05 " +
                                "--leap-method centers --guard 1 --guard-box-faces -q -o " + dir.file("head.h5"));
    ASSERT_EQ(r.exit_code, 0) << r.output;
    const LeapVolume h = read_leap_volume(dir.file("head.h5"));
    EXPECT_EQ(h.parameters["leap_method"], "centers");
    EXPECT_EQ(h.parameters["guard_box_faces"], true);
    EXPECT_EQ(h.guard, 1);
    EXPECT_EQ(h.grid.spacing.z, 1.5);
    EXPECT_GT(h.stats["leap_voxels"].get<double>(), 0);
  }
}

TEST(LeapCli, BadUsageExitsTwoWithoutOutput) {
  TempDir dir;
  const std::string out = dir.file("x.h5");
  const std::string vol = "'synthetic:sphere?n=8' ";
  ArtifactInfo info;
  info.tool = "test";
  save_volume(AnyVolume(random_blocks(97, 8)), dir.file("plain.h5"), info);
  const LeapVolume lv = build_leap_volume(AnyVolume(random_blocks(97, 8)), params(2, 0.0));
  write_leap_volume(lv, dir.file("already.h5"), info);
  struct Case {
    std::string args, phrase;
  } cases[] = {
      {vol + "--range 2 -o " + out, "--range"},
      {vol + "--range -0.5 -o " + out, "--range"},
      {vol + "--guard 0 -o " + out, "--guard"},
      {vol + "--guard 65 -o " + out, "--guard"},
      {vol + "--guard 1.5 -o " + out, "--guard"},
      {vol + "--center-probability 0 -o " + out, "--center-probability"},
      {vol + "--center-probability 1.5 -o " + out, "--center-probability"},
      {vol + "--center-radius -1 -o " + out, "--center-radius"},
      {vol + "--leap-method kdtree -o " + out, "--leap-method"},
      {vol + "--threads 0 -o " + out, "--threads"},
      {vol + "-o " + dir.file("x.vdb"), "unsupported leap volume format"},
      {vol, "--output"},
      {"/nonexistent/v.h5 -o " + out, "/nonexistent/v.h5"},
      {"'" + dir.file("already.h5") + "' -o " + out, "is a 'hpvkit.leapvolume/1' artifact"},
      {"--no-such-flag " + vol + "-o " + out, "no-such-flag"},
  };
  for (const auto& c : cases) {
    auto r = run_tool("leapgen", c.args);
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.phrase), std::string::npos) << c.args << "\n" << r.output;
    EXPECT_FALSE(test::file_exists(out)) << c.args;
  }
  // A plain volume artifact is a fine input.
  auto r = run_tool("leapgen", "'" + dir.file("plain.h5") + "' -q -o " + out);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  auto h = run_tool("leapgen", "--help");
  EXPECT_EQ(h.exit_code, 0);
  EXPECT_NE(h.output.find("--leap-method"), std::string::npos);
}

}  // namespace
}  // namespace hpv
