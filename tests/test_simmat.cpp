// simmat (Sec. 3.1): inputs, Tasks 1-7, shards and merge, CLI errors.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <fstream>

#include "simmat/cluster.h"
#include "simmat/extract.h"
#include "simmat/field.h"
#include "simmat/lines.h"
#include "simmat/preprocess.h"
#include "simmat/simfile.h"
#include "support/run_tool.h"

using namespace hpv::simmat;
using hpv::test::run_tool;
using hpv::test::TempDir;

namespace {

std::vector<float> normalized(const Field& f, std::uint64_t s, const ExtractParams& p) {
  std::vector<float> v(f.T);
  preprocess_signal(f, s, p, v.data());
  return v;
}

int long_lines(const std::vector<Polyline>& lines, double min_duration) {
  return int(std::count_if(lines.begin(), lines.end(), [&](const Polyline& l) { return l.duration() >= min_duration; }));
}

}  // namespace

// The lines of sin(x) against sin(0.01x^2 + 0.1x) follow x1 = phi(x2) + 2 pi k, so their local
// slope is dx1/dx2 = 0.02 x2 + 0.1 (Fig. 3.4).
TEST(SimmatLines, ChirpPairSlopeFollowsPhaseRelation) {
  Field f = load_field("synthetic:chirp-pair");
  ExtractParams p;
  p.lines.slope_min = 0.05;
  p.lines.slope_max = 100;
  p.lines.min_length = 100;
  auto a = normalized(f, 0, p), b = normalized(f, 1, p);
  auto lines = similarity_lines(a.data(), b.data(), f.T, false, p.lines);
  ASSERT_GE(lines.size(), 5u);
  std::vector<double> rel;
  const double dx = 0.1;
  for (const auto& l : lines)
    for (std::size_t k = 0; k + 8 < l.pts.size(); k += 4) {
      const auto &p0 = l.pts[k], &p1 = l.pts[k + 8];
      if (std::abs(p1[1] - p0[1]) < 2) continue;
      // |slope|: the value-only distance also has the mirrored branch x1 = pi - phi(x2) + 2 pi k
      const double slope = std::abs((p1[0] - p0[0]) / (p1[1] - p0[1]));
      const double x2 = 0.5 * (p0[1] + p1[1]) * dx;
      rel.push_back(std::abs(slope - (0.02 * x2 + 0.1)) / (0.02 * x2 + 0.1));
    }
  ASSERT_GE(rel.size(), 100u);
  std::sort(rel.begin(), rel.end());
  // Tolerance: median relative slope error below 10 %, 80th percentile below 25 %.
  EXPECT_LT(rel[rel.size() / 2], 0.10);
  EXPECT_LT(rel[rel.size() * 8 / 10], 0.25);
}

TEST(SimmatLines, TransitionNodesKeepCrossingLinesLong) {
  Field f = load_field("synthetic:chirp-pair");
  ExtractParams p;
  auto a = normalized(f, 0, p), b = normalized(f, 1, p);
  p.lines.transition_nodes = true;
  auto with = similarity_lines(a.data(), b.data(), f.T, false, p.lines, false);
  p.lines.transition_nodes = false;
  auto plain = similarity_lines(a.data(), b.data(), f.T, false, p.lines, false);
  const int lw = long_lines(with, 200), lp = long_lines(plain, 200);
  EXPECT_GE(lw, 2 * lp + 5) << "with transition nodes " << lw << ", plain Marching Squares " << lp;
}

// Skipping blocks by their lower bound must not change the lines: the same pairs with one block
// covering the whole matrix (nothing can be skipped) give identical coverage.
TEST(SimmatLines, BlockSkippingChangesNothing) {
  // Slow oscillations (periods of a few hundred steps), so that 32-step blocks cover only part
  // of the value range and many blocks are skipped.
  Field f = load_field("synthetic:chirp-pair?t=900&dx=0.02");
  ExtractParams p;
  std::uint64_t computed_skipping = 0, computed_dense = 0;
  for (int m : {1, 2}) {
    p.lines.embed_m = m;
    p.lines.embed_tau = 5;
    p.lines.min_length = 10;
    p.lines.slope_min = 0.05;
    p.lines.slope_max = 100;
    LineParams whole = p.lines;
    whole.block = 1 << 20;
    auto a = normalized(f, 0, p), b = normalized(f, 1, p);
    for (bool self : {true, false}) {
      PairStats skipped, dense;
      auto x = similarity_lines(a.data(), b.data(), f.T, self, p.lines, true, &skipped);
      auto y = similarity_lines(a.data(), b.data(), f.T, self, whole, true, &dense);
      std::vector<std::uint16_t> cx(f.T, 0), cy(f.T, 0);
      add_coverage(x, cx);
      add_coverage(y, cy);
      EXPECT_EQ(cx, cy) << "m " << m << (self ? " self" : " cross");
      EXPECT_EQ(x.size(), y.size());
      EXPECT_GT(y.size(), 0u);
      computed_skipping += skipped.cells_computed;
      computed_dense += dense.cells_computed;
    }
  }
  EXPECT_LT(computed_skipping, computed_dense * 0.8) << "the test must exercise skipped blocks";
}

// The scan evaluates the transition rule for whole rows with bit operations; it must agree with
// the scalar rule node by node. Persistence-normalized signals hit 0 and 1 exactly at their kept
// extrema, so zero saddles occur as well as ordinary candidates.
TEST(SimmatLines, WordParallelTransitionRuleEqualsScalarRule) {
  Field f = load_field("synthetic:regions?w=6&h=6&t=150");
  Field c = load_field("synthetic:chirp-pair?t=300");
  ExtractParams p;
  int pairs = 0;
  for (std::uint64_t s = 0; s + 1 < f.signals(); s += 4) {
    auto a = normalized(f, s, p), b = normalized(f, s + 1, p);
    EXPECT_EQ(transition_rule_mismatches(a.data(), b.data(), f.T, p.lines), 0) << "regions signal " << s;
    EXPECT_EQ(transition_rule_mismatches(a.data(), a.data(), f.T, p.lines), 0) << "regions self " << s;
    pairs += 2;
  }
  auto a = normalized(c, 0, p), b = normalized(c, 1, p);
  EXPECT_EQ(transition_rule_mismatches(a.data(), b.data(), c.T, p.lines), 0) << "chirp pair";
  p.lines.embed_m = 3;
  EXPECT_EQ(transition_rule_mismatches(a.data(), b.data(), c.T, p.lines), 0) << "chirp pair, embedding";
  EXPECT_GT(pairs, 10);
}

TEST(SimmatNormalize, OffsetAndAmplitudeInvariant) {
  Field f = load_field("synthetic:chirp-pair");
  Field g = f;
  for (float& v : g.data) v = 3.7f * v - 120.f;
  ExtractParams p;
  for (std::uint64_t s = 0; s < 2; ++s) {
    auto a = normalized(f, s, p), b = normalized(g, s, p);
    for (int t = 0; t < f.T; ++t) ASSERT_NEAR(a[t], b[t], 1e-4) << "signal " << s << " t " << t;
  }
  auto a0 = normalized(f, 0, p), a1 = normalized(f, 1, p), b0 = normalized(g, 0, p), b1 = normalized(g, 1, p);
  for (int i = 0; i < f.T; i += 7)
    for (int j = 0; j < f.T; j += 5)
      ASSERT_NEAR(state_distance(a0.data(), a1.data(), i, j, p.lines), state_distance(b0.data(), b1.data(), i, j, p.lines), 2e-4);
  EXPECT_EQ(similarity_lines(a0.data(), a1.data(), f.T, false, p.lines).size(),
            similarity_lines(b0.data(), b1.data(), f.T, false, p.lines).size());
}

TEST(SimmatNormalize, FlatAndMaskedSignalsGiveNoLinesNoNaN) {
  Field f = load_field("synthetic:regions?w=4&h=2&t=64");
  std::fill(f.signal(1), f.signal(1) + f.T, 5.f);  // flat
  f.masked[2] = 1;                                  // masked (e.g. land)
  std::fill(f.signal(2), f.signal(2) + f.T, 0.f);
  ExtractParams p;
  SimData d = extract(f, p, 0, f.signals(), false);
  EXPECT_EQ(d.flags[1], kFlat);
  EXPECT_EQ(d.flags[2], kMasked);
  for (std::uint64_t s : {1, 2}) {
    EXPECT_EQ(d.self_lines[s], 0u);
    for (int t = 0; t < f.T; ++t) {
      EXPECT_EQ(d.self_count[s * f.T + t], 0);
      EXPECT_FALSE(std::isnan(d.normalized[s * f.T + t]));
      for (int dir = 0; dir < d.ndir; ++dir) EXPECT_EQ(d.cross_count[(s * d.ndir + dir) * f.T + t], 0);
    }
  }
  // the cross matrix of signal 0 with its flat +x neighbour holds no lines either
  for (int t = 0; t < f.T; ++t) EXPECT_EQ(d.cross_count[(0 * d.ndir + 0) * f.T + t], 0);
}

// Four quadrants oscillating at different periods in different time windows (measured ARI
// 0.955: the clusters are pure; voxels are missed only within a few steps of each onset).
TEST(SimmatCluster, RegionsRecoverGroundTruth) {
  const int w = 24, h = 24, T = 192;
  Field f = load_field("synthetic:regions?w=24&h=24&t=192");
  ExtractParams p;
  SimData d = extract(f, p, 0, f.signals(), false);
  Clusters c = cluster(d, p, ClusterParams{});
  std::vector<int> truth = regions_truth(w, h, T), got(c.labels.begin(), c.labels.end());
  const double ari = adjusted_rand_index(truth, got);
  EXPECT_GE(ari, 0.9) << c.size.size() << " clusters";
  EXPECT_EQ(c.size.size(), 4u);
  EXPECT_EQ(c.link_weight.size(), 6u);
  // Links among the two largest clusters only: one pair, with the weight of the all-pairs run.
  ClusterParams two;
  two.link_clusters = 2;
  Clusters c2 = cluster(d, p, two);
  ASSERT_EQ(c2.link_pairs.size(), 1u);
  std::vector<std::uint32_t> by_size = {1, 2, 3, 4};
  std::stable_sort(by_size.begin(), by_size.end(), [&](std::uint32_t x, std::uint32_t y) { return c.size[x - 1] > c.size[y - 1]; });
  const std::array<std::uint32_t, 2> want = {std::min(by_size[0], by_size[1]), std::max(by_size[0], by_size[1])};
  EXPECT_EQ(c2.link_pairs[0], want);
  for (std::size_t k = 0; k < c.link_pairs.size(); ++k)
    if (c.link_pairs[k] == want) EXPECT_EQ(c2.link_weight[0], c.link_weight[k]);
}

TEST(SimmatCluster, AdjustedRandIndexBasics) {
  EXPECT_DOUBLE_EQ(adjusted_rand_index({0, 0, 1, 1}, {5, 5, 7, 7}), 1.0);
  EXPECT_LT(adjusted_rand_index({0, 0, 1, 1}, {0, 1, 0, 1}), 0.1);
}

TEST(SimmatExtract, SameResultForAnyThreadCount) {
  Field f = load_field("synthetic:regions?w=8&h=8&t=96");
  ExtractParams p;
  omp_set_num_threads(1);
  SimData a = extract(f, p, 0, f.signals(), false);
  omp_set_num_threads(2);
  SimData b = extract(f, p, 0, f.signals(), false);
  EXPECT_EQ(a.self_count, b.self_count);
  EXPECT_EQ(a.cross_count, b.cross_count);
  EXPECT_EQ(a.normalized, b.normalized);
}

namespace {

// Byte-compares every dataset of two similarity artifacts.
void expect_same_datasets(const std::string& x, const std::string& y) {
  SimHeader hx, hy;
  SimData a = read_simdata(x, kSimilarityFormat, &hx), b = read_simdata(y, kSimilarityFormat, &hy);
  EXPECT_EQ(a.normalized, b.normalized);
  EXPECT_EQ(a.flags, b.flags);
  EXPECT_EQ(a.self_count, b.self_count);
  EXPECT_EQ(a.cross_count, b.cross_count);
  EXPECT_EQ(a.self_lines, b.self_lines);
  EXPECT_EQ(a.self_longest, b.self_longest);
}

}  // namespace

TEST(SimmatShards, MergeOfShardsEqualsOneRunAndRefusesBadParts) {
  TempDir dir;
  const std::string field = "'synthetic:regions?w=12&h=10&t=96'";
  for (int i = 1; i <= 3; ++i) {
    auto r = run_tool("simmat", "extract " + field + " -q --shard " + std::to_string(i) + "/3 -o " + dir.file("p" + std::to_string(i) + ".h5"));
    ASSERT_EQ(r.exit_code, 0) << r.output;
  }
  ASSERT_EQ(run_tool("simmat", "extract " + field + " -q -o " + dir.file("one.h5")).exit_code, 0);
  auto r = run_tool("simmat", "merge " + dir.file("p1.h5") + " " + dir.file("p3.h5") + " " + dir.file("p2.h5") + " -o " + dir.file("sim3.h5"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  ASSERT_EQ(run_tool("simmat", "merge " + dir.file("one.h5") + " -o " + dir.file("sim1.h5")).exit_code, 0);
  expect_same_datasets(dir.file("sim3.h5"), dir.file("sim1.h5"));
  // h5diff compares the data and the attributes of each dataset.
  for (const char* ds : {"/normalized", "/self_count", "/cross_count", "/flags"}) {
    int rc = std::system(("h5diff " + dir.file("sim3.h5") + " " + dir.file("sim1.h5") + " " + ds + " " + ds).c_str());
    EXPECT_EQ(rc, 0) << ds;
  }
  // A missing shard.
  r = run_tool("simmat", "merge " + dir.file("p1.h5") + " " + dir.file("p3.h5") + " -o " + dir.file("bad.h5"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("shard 2/3 is missing"), std::string::npos) << r.output;
  EXPECT_FALSE(hpv::test::file_exists(dir.file("bad.h5")));
  // A truncated shard.
  {
    std::ifstream in(dir.file("p2.h5"), std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream out(dir.file("t2.h5"), std::ios::binary);
    out.write(bytes.data(), std::streamsize(bytes.size() / 2));
  }
  r = run_tool("simmat", "merge " + dir.file("p1.h5") + " " + dir.file("t2.h5") + " " + dir.file("p3.h5") + " -o " + dir.file("bad.h5"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("t2.h5"), std::string::npos) << r.output;
  // A part of another extraction.
  ASSERT_EQ(run_tool("simmat", "extract " + field + " -q --smooth 7 --shard 2/3 -o " + dir.file("o2.h5")).exit_code, 0);
  r = run_tool("simmat", "merge " + dir.file("p1.h5") + " " + dir.file("o2.h5") + " " + dir.file("p3.h5") + " -o " + dir.file("bad.h5"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
}

TEST(SimmatCli, ClusterWritesVolumesRenderCanRead) {
  TempDir dir;
  auto r = run_tool("simmat", "run 'synthetic:regions?w=12&h=12&t=96' -q -o " + dir.file("c.h5") + " --labels-volume " +
                                  dir.file("labels.h5") + " --field-volume " + dir.file("field.h5") + " --labels-tf " + dir.file("tf.json"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run_tool("render", dir.file("labels.h5") + " --tf " + dir.file("tf.json") + " --size 32x32 -q -o " + dir.file("l.ppm"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  r = run_tool("simmat", "matrix synthetic:chirp-pair --at 0,0 --with 1,0 -o " + dir.file("m.ppm"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(hpv::test::file_exists(dir.file("m.ppm")));
}

TEST(SimmatInput, RealNetcdfAndNpyFields) {
  const std::string nc = hpv::test::shared_data("fields/A1B_north_america.nc");
  if (!hpv::test::file_exists(nc)) GTEST_SKIP() << "shared data missing: " << nc;
  Field f = load_field(nc);
  EXPECT_EQ(f.T, 240);
  EXPECT_EQ(f.H, 37);
  EXPECT_EQ(f.W, 49);
  EXPECT_EQ(f.variable, "air_temperature");
  EXPECT_GT(f.signal(0)[0], 200.f);
  FieldOptions o;
  o.grid = {21, 21};
  Field g = load_field(hpv::test::shared_data("fields/heat_90.npy"), o);
  EXPECT_EQ(g.T, 100);
  EXPECT_EQ(g.W, 21);
  EXPECT_EQ(g.H, 21);
}

TEST(SimmatInput, BadInputsGiveClearErrors) {
  TempDir dir;
  const std::string nc = hpv::test::shared_data("fields/A1B_north_america.nc");
  if (hpv::test::file_exists(nc)) {
    auto r = run_tool("simmat", "extract " + nc + " --var nope -o " + dir.file("x.h5"));
    EXPECT_EQ(r.exit_code, 2);
    EXPECT_NE(r.output.find("no variable 'nope'"), std::string::npos) << r.output;
  }
  auto r = run_tool("simmat", "extract 'synthetic:chirp-pair?t=16' --smooth 21 -o " + dir.file("x.h5"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("fewer than the smoothing window"), std::string::npos) << r.output;
  // .npy: all samples NaN (missing) and a malformed header.
  auto write_npy = [&](const std::string& name, const std::string& header, const std::vector<double>& v) {
    std::string h = header;
    while ((10 + h.size() + 1) % 64) h += ' ';
    h += '\n';
    std::ofstream out(dir.file(name), std::ios::binary);
    out.write("\x93NUMPY\x01\x00", 8);
    const char len[2] = {char(h.size() & 255), char(h.size() >> 8)};
    out.write(len, 2);
    out << h;
    out.write(reinterpret_cast<const char*>(v.data()), std::streamsize(v.size() * 8));
  };
  write_npy("nan.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (8, 2, 2), }", std::vector<double>(32, NAN));
  r = run_tool("simmat", "extract " + dir.file("nan.npy") + " --smooth 1 -o " + dir.file("x.h5"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("every signal is missing"), std::string::npos) << r.output;
  write_npy("short.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (9, 2, 2), }", std::vector<double>(32, 1.0));
  r = run_tool("simmat", "extract " + dir.file("short.npy") + " -o " + dir.file("x.h5"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("does not match the shape"), std::string::npos) << r.output;
  write_npy("obj.npy", "{'descr': '|O', 'fortran_order': False, 'shape': (8, 2, 2), }", std::vector<double>(32, 1.0));
  EXPECT_EQ(run_tool("simmat", "extract " + dir.file("obj.npy") + " -o " + dir.file("x.h5")).exit_code, 2);
  EXPECT_EQ(run_tool("simmat", "extract synthetic:nope -o " + dir.file("x.h5")).exit_code, 2);
  EXPECT_EQ(run_tool("simmat", "extract synthetic:chirp-pair --shard 4/3 -o " + dir.file("x.h5")).exit_code, 2);
}
