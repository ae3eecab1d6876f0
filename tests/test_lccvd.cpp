// lccvd: loose capacity-constrained Voronoi reduction (lib/lccvd, tools/lccvd). Capacities and
// energy are checked exactly, k-means against a reference Lloyd iteration from the same start,
// the metrics against a hexagonal lattice and random sampling, and the CLI on real files.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <fstream>
#include <random>

#include "core/error.h"
#include "lccvd/groups.h"
#include "lccvd/lccvd.h"
#include "lccvd/metrics.h"
#include "lccvd/particles.h"
#include "lccvd/sites_io.h"
#include "support/run_tool.h"

namespace hpv::lccvd {
namespace {

using test::run_tool;
using test::TempDir;

Particles generate(const std::string& spec) { return read_particles("synthetic:" + spec, ReadOptions{}); }

Params params(std::uint32_t m, double looseness, int threads = 0) {
  Params p;
  p.points_per_site = m;
  p.looseness = looseness;
  p.threads = threads;
  return p;
}

void expect_monotone(const std::vector<double>& e) {
  ASSERT_GE(e.size(), 2u);
  for (std::size_t k = 1; k < e.size(); ++k) EXPECT_LE(e[k], e[k - 1] * (1 + 1e-12)) << "iteration " << k;
}

// Writes points as a .npy [N, D] float32 file.
void write_npy(const std::string& path, const std::vector<float>& pts, int dim) {
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + std::to_string(pts.size() / dim) + ", " +
                       std::to_string(dim) + "), }";
  while ((10 + header.size() + 1) % 64) header += ' ';
  header += '\n';
  std::ofstream out(path, std::ios::binary);
  out.write("\x93NUMPY\x01\x00", 8);
  const std::uint16_t len = std::uint16_t(header.size());
  out.write(reinterpret_cast<const char*>(&len), 2);
  out << header;
  out.write(reinterpret_cast<const char*>(pts.data()), std::streamsize(pts.size() * 4));
}

TEST(LccvdCapacity, IntervalFromLooseness) {
  Params p = params(1024, 0.0);
  Capacity c = capacity_for(1024 * 1024, p);
  EXPECT_EQ(c.sites, 1024u);
  EXPECT_EQ(c.cmin, 1024u);
  EXPECT_EQ(c.cmax, 1024u);
  p.looseness = 0.2;
  c = capacity_for(1024 * 1024, p);
  EXPECT_EQ(c.cmin, 819u);  // floor(1024 * 0.8) = 819.2 -> 819
  EXPECT_EQ(c.cmax, 1229u);
  p.looseness = 5;
  c = capacity_for(1000, p);
  EXPECT_EQ(c.cmin, 1u);
  EXPECT_EQ(c.cmax, 1000u * 6 / c.sites);
  c = capacity_for(10, params(64, 0));  // fewer points than M: one site holds them all
  EXPECT_EQ(c.sites, 1u);
  EXPECT_EQ(c.cmin, 10u);
  EXPECT_EQ(c.cmax, 10u);
}

TEST(LccvdExchange, StrictCapacitiesAndMonotoneEnergy) {
  const Particles pts = generate("balzer-constant?n=16384&seed=3");
  Solver solver(pts, params(64, 0.0));
  const StepResult r = solver.step(0);
  ASSERT_EQ(r.capacity.size(), 256u);
  for (auto c : r.capacity) EXPECT_EQ(c, 64u);
  EXPECT_EQ(r.stats.stop_reason, "converged");
  expect_monotone(r.stats.energy_history);
  EXPECT_LT(r.stats.energy, r.stats.energy_initial);
  // The assignment agrees with the capacities and the sites are the means of their points.
  std::vector<std::uint32_t> count(256, 0);
  std::vector<double> mean(512, 0.0);
  for (std::size_t k = 0; k < r.assignment.size(); ++k) {
    ++count[r.assignment[k]];
    for (int a = 0; a < 2; ++a) mean[r.assignment[k] * 2 + a] += pts.frames[0].pos[k * 2 + a];
  }
  for (std::size_t s = 0; s < 256; ++s) {
    EXPECT_EQ(count[s], 64u);
    for (int a = 0; a < 2; ++a) EXPECT_NEAR(mean[s * 2 + a] / 64.0, r.sites[s * 2 + a], 1e-9);
  }
}

// Every capacity within [c_min, c_max] and all n points assigned.
void expect_capacities(const StepResult& r, const Capacity& cap, std::size_t n) {
  std::size_t total = 0;
  for (auto c : r.capacity) {
    EXPECT_GE(c, cap.cmin);
    EXPECT_LE(c, cap.cmax);
    total += c;
  }
  EXPECT_EQ(total, n);
}

// Balzer et al.'s initialization: every site gets exactly its share at L = 0 and at L > 0, and
// the exchange then runs as after the thesis's.
TEST(LccvdExchange, BalzerInitializationKeepsCapacities) {
  for (double L : {0.0, 0.3}) {
    const Particles pts = generate("balzer-rho?n=10075&seed=4");  // N/M not an integer
    Params p = params(50, L);
    p.init = Init::kBalzer;
    Solver solver(pts, p);
    const Capacity cap = solver.capacity();
    const StepResult r = solver.step(0);
    expect_capacities(r, cap, 10075);
    EXPECT_EQ(r.stats.stop_reason, "converged");
    expect_monotone(r.stats.energy_history);
    EXPECT_LT(r.stats.energy, r.stats.energy_initial);
  }
}

TEST(LccvdExchange, LooseCapacitiesWithinInterval) {
  const Particles pts = generate("balzer-rho?n=20000&seed=5");
  for (bool relax : {false, true}) {
    Params p = params(100, 0.2);
    p.relax = relax;
    Solver solver(pts, p);
    const Capacity cap = solver.capacity();
    EXPECT_EQ(cap.cmin, 80u);
    EXPECT_EQ(cap.cmax, 120u);
    const StepResult r = solver.step(0);
    expect_capacities(r, cap, 20000);
    if (!relax) expect_monotone(r.stats.energy_history);
  }
}

// random_points keeps only the positions the shuffle touches: it must give the points of the
// plain Fisher-Yates steps over a full array, all S of n (S = n included), for any seed.
TEST(LccvdInit, RandomPointsAreTheFirstStepsOfAShuffle) {
  for (const auto& [n, S, seed] : std::vector<std::array<std::size_t, 3>>{
           {1, 1, 1}, {10, 10, 1}, {1000, 7, 3}, {100000, 5000, 9}, {5, 1, 2}, {4096, 4095, 11}}) {
    std::vector<std::uint32_t> all(n);
    for (std::size_t i = 0; i < n; ++i) all[i] = std::uint32_t(i);
    std::mt19937_64 rng(seed);
    for (std::size_t k = 0; k < S; ++k) {
      std::uniform_int_distribution<std::size_t> pick(k, n - 1);
      std::swap(all[k], all[pick(rng)]);
    }
    all.resize(S);
    EXPECT_EQ(random_points(n, S, seed), all) << n << " points, " << S << " sites, seed " << seed;
  }
  EXPECT_THROW(random_points(5, 6, 1), Error);  // more sites than points: a clear error
}

// Lloyd's algorithm from the same initial sites as (A) in kmeans mode (which assigns every point
// to its nearest initial site), run to convergence.
double lloyd_energy(const std::vector<float>& pts, int dim, std::size_t S, std::uint64_t seed) {
  const std::size_t N = pts.size() / dim;
  const auto seeds = random_points(N, S, seed);
  std::vector<double> site(S * dim);
  for (std::size_t s = 0; s < S; ++s)
    for (int a = 0; a < dim; ++a) site[s * dim + a] = pts[seeds[s] * dim + a];
  double energy = 0;
  for (int it = 0; it < 500; ++it) {
    std::vector<double> sum(S * dim, 0.0);
    std::vector<std::size_t> cnt(S, 0);
    energy = 0;
    for (std::size_t k = 0; k < N; ++k) {
      double best = INFINITY;
      std::size_t bs = 0;
      for (std::size_t s = 0; s < S; ++s) {
        double d2 = 0;
        for (int a = 0; a < dim; ++a) d2 += (pts[k * dim + a] - site[s * dim + a]) * (pts[k * dim + a] - site[s * dim + a]);
        if (d2 < best) { best = d2; bs = s; }
      }
      energy += best;
      ++cnt[bs];
      for (int a = 0; a < dim; ++a) sum[bs * dim + a] += pts[k * dim + a];
    }
    double moved = 0;
    for (std::size_t s = 0; s < S; ++s)
      for (int a = 0; a < dim; ++a) {
        const double v = cnt[s] ? sum[s * dim + a] / cnt[s] : site[s * dim + a];
        moved = std::max(moved, std::fabs(v - site[s * dim + a]));
        site[s * dim + a] = v;
      }
    if (moved == 0) break;
  }
  return energy;
}

TEST(LccvdKmeans, MatchesLloydEnergyWithinOnePercent) {
  const Particles pts = generate("balzer-rho?n=8192&seed=11");
  Params p = params(128, 0.0);
  p.mode = Mode::kKmeans;
  p.seed = 4;
  Solver solver(pts, p);
  const StepResult r = solver.step(0);
  const double lloyd = lloyd_energy(pts.frames[0].pos, 2, 64, 4);
  EXPECT_NEAR(r.stats.energy / lloyd, 1.0, 0.01) << "kmeans " << r.stats.energy << " Lloyd " << lloyd;
}

TEST(LccvdDeterminism, SameSeedSameSitesForOneAndTwoThreads) {
  const Particles pts = generate("balzer-rho?n=30000&seed=2");
  std::vector<double> first;
  for (int threads : {1, 2, 1}) {
    Params p = params(50, 0.2, threads);
    p.group_size = 32;  // many groups: the parallel schedule really varies
    Solver solver(pts, p);
    const StepResult r = solver.step(0);
    if (first.empty()) first = r.sites;
    else EXPECT_EQ(first, r.sites) << threads << " threads";
  }
}

TEST(LccvdMetrics, HexagonalLatticeHasAlphaOne) {
  // 32 x 32 hexagonal lattice of spacing a in a periodic box that fits it exactly.
  const int nx = 32, ny = 32;
  const double a = 0.1, h = a * std::sqrt(3.0) / 2;
  std::vector<double> sites;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      sites.push_back((i + 0.5 * (j % 2)) * a);
      sites.push_back(j * h);
    }
  Box box;
  box.known = true;
  box.hi = {nx * a, ny * h, 0};
  box.periodic = {true, true, false};
  const double alpha = normalized_radius(sites, 2, box, {});
  EXPECT_NEAR(alpha, 1.0, 1e-9);
}

TEST(LccvdMetrics, RandomSamplingQualityAndLccvdHigher) {
  const Particles pts = generate("balzer-rho?n=65536&seed=9");
  const auto& P = pts.frames[0].pos;
  double q_random = 0;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) q_random += coverage_quality(random_sample_sites(P, 2, 512, seed), 2, P) / 4;
  EXPECT_GE(q_random, 0.60);
  EXPECT_LE(q_random, 0.66);
  Solver solver(pts, params(128, 0.2));
  const StepResult r = solver.step(0);
  const double q = coverage_quality(r.sites, 2, P);
  EXPECT_GT(q, q_random + 0.15) << "LCCVD q " << q << " random " << q_random;
}

// grid=1: Balzer et al.'s regular grid for constant density, cell centres row by row; a
// non-square count is a clear error.
TEST(LccvdGenerators, BalzerConstantRegularGrid) {
  const Particles p = generate("balzer-constant?n=16&grid=1&periodic=1");
  ASSERT_EQ(p.count(0), 16u);
  EXPECT_TRUE(p.box.periodic[0] && p.box.periodic[1]);
  const auto& x = p.frames[0].pos;
  EXPECT_FLOAT_EQ(x[0], -0.75f);
  EXPECT_FLOAT_EQ(x[1], -0.75f);
  EXPECT_FLOAT_EQ(x[2 * 1], -0.25f);   // next in the row
  EXPECT_FLOAT_EQ(x[2 * 4 + 1], -0.25f);  // next row
  EXPECT_FLOAT_EQ(x[2 * 15], 0.75f);
  EXPECT_FLOAT_EQ(x[2 * 15 + 1], 0.75f);
  // Not a square: the squarest grid, 4 rows of 6 (x spacing 1/3, y spacing 1/2).
  const Particles r = generate("balzer-constant?n=24&grid=1");
  const auto& y = r.frames[0].pos;
  EXPECT_FLOAT_EQ(y[0], -1 + 1.0f / 6);
  EXPECT_FLOAT_EQ(y[1], -0.75f);
  EXPECT_FLOAT_EQ(y[2 * 6 + 1], -0.25f);  // the seventh point starts the second row
  EXPECT_FLOAT_EQ(y[2 * 23], 1 - 1.0f / 6);
  for (const char* bad : {"balzer-constant?n=13&grid=1", "balzer-constant?n=14&grid=1"}) {
    try {
      generate(bad);
      FAIL() << bad << " accepted (13 = 1 x 13, 14 = 2 x 7: too elongated)";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("rows * cols"), std::string::npos) << e.what();
    }
  }
}

TEST(LccvdEdgeCases, DuplicateAndIdenticalPointsConverge) {
  Particles p;
  p.dim = 3;
  Frame f;
  f.pos.assign(3 * 1000, 0.5f);  // all identical
  p.frames.push_back(f);
  finalize_particles(p, "identical");
  Solver solver(p, params(10, 0.0));
  const StepResult r = solver.step(0);
  for (auto c : r.capacity) EXPECT_EQ(c, 10u);
  EXPECT_EQ(r.stats.stop_reason, "converged");
  EXPECT_EQ(r.stats.energy, 0.0);
  // Every point twice.
  const Particles q0 = generate("balzer-constant?n=2000&seed=1");
  Particles q = q0;
  q.frames[0].pos.insert(q.frames[0].pos.end(), q0.frames[0].pos.begin(), q0.frames[0].pos.end());
  Solver s2(q, params(40, 0.0));
  const StepResult r2 = s2.step(0);
  for (auto c : r2.capacity) EXPECT_EQ(c, 40u);
}

TEST(LccvdEdgeCases, FewerPointsThanMGiveOneSite) {
  const Particles pts = generate("balzer-constant?n=10");
  Solver solver(pts, params(64, 0.0));
  const StepResult r = solver.step(0);
  ASSERT_EQ(r.capacity.size(), 1u);
  EXPECT_EQ(r.capacity[0], 10u);
}

TEST(LccvdEdgeCases, NaNAndEmptyFramesAreClearErrors) {
  TempDir dir;
  std::vector<float> pts = {0, 0, 1, 1, NAN, 2, 3, 3};
  write_npy(dir.file("nan.npy"), pts, 2);
  auto r = run_tool("lccvd", dir.file("nan.npy") + " -o " + dir.file("o.h5") + " -m 2 -q");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("particle 2: non-finite coordinate"), std::string::npos) << r.output;
  EXPECT_FALSE(test::file_exists(dir.file("o.h5")));
  write_npy(dir.file("empty.npy"), {}, 3);
  r = run_tool("lccvd", dir.file("empty.npy") + " -o " + dir.file("o.h5") + " -m 2 -q");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("has no particles"), std::string::npos) << r.output;
  r = run_tool("lccvd", dir.file("nan.npy") + " -o " + dir.file("o.h5") + " -q");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("points-per-site"), std::string::npos) << r.output;
}

TEST(LccvdCli, WritesH5mdSitesAndMetrics) {
  TempDir dir;
  const std::string out = dir.file("s.h5");
  auto r = run_tool("lccvd", "'synthetic:balzer-rho?n=20000' -o " + out + " -m 100 -l 0.2 -q --assignment --stats " + dir.file("st.json"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const SitesFile sf = read_sites(out);
  EXPECT_EQ(sf.frames, 1u);
  EXPECT_EQ(sf.sites, 200u);
  EXPECT_EQ(sf.dim, 2);
  EXPECT_EQ(sf.info.tool, "lccvd");
  EXPECT_EQ(sf.info.parameters.at("looseness").get<double>(), 0.2);
  r = run_tool("lccvd", "metrics " + out + " --points 'synthetic:balzer-rho?n=20000' --random --json " + dir.file("m.json"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::ifstream in(dir.file("m.json"));
  const auto j = nlohmann::json::parse(in);
  const double q = j["frames"][0]["q"].get<double>(), qr = j["frames"][0]["random"]["q"].get<double>();
  EXPECT_GT(q, qr + 0.1);
  // The same run with one thread writes the same file: every dataset and attribute (h5diff),
  // the root's write time aside.
  const std::string one = dir.file("s1.h5");
  r = run_tool("lccvd", "'synthetic:balzer-rho?n=20000' -o " + one + " -m 100 -l 0.2 -q --assignment --threads 1");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(std::system(("h5diff --exclude-attribute / " + out + " " + one).c_str()), 0);
  const SitesFile s1 = read_sites(one);
  EXPECT_EQ(s1.info.parameters.dump(), sf.info.parameters.dump());
}

TEST(LccvdReaders, RealParticleFiles) {
  const std::string cu = test::shared_data("particles/cu.h5md");
  const std::string halo = test::shared_data("particles/halo_low_res.npy");
  const std::string spce = test::shared_data("particles/spce_all_coords.lammpstrj.bz2");
  if (!test::file_exists(cu) || !test::file_exists(halo) || !test::file_exists(spce))
    GTEST_SKIP() << "particle files missing under " << test::shared_data("particles");
  const Particles c = read_particles(cu, ReadOptions{});
  EXPECT_EQ(c.frames.size(), 20u);
  EXPECT_EQ(c.count(0), 108u);
  EXPECT_TRUE(c.box.known);
  EXPECT_TRUE(c.box.periodic[0] && c.box.periodic[1] && c.box.periodic[2]);
  EXPECT_NEAR(c.box.hi[0] - c.box.lo[0], 10.83, 1e-9);
  const Particles h = read_particles(halo, ReadOptions{});
  EXPECT_EQ(h.frames.size(), 1u);
  EXPECT_EQ(h.count(0), 32314u);
  ReadOptions two;
  parse_steps("9:11", &two);
  const Particles w = read_particles(spce, two);
  ASSERT_EQ(w.frames.size(), 2u);
  EXPECT_EQ(w.count(0), 4500u);
  EXPECT_EQ(w.frames[1].step, 1000);
  EXPECT_TRUE(w.box.periodic[2]);
  // A periodic time series through the CLI: 20 frames of 9 sites, 12 atoms each.
  TempDir dir;
  auto r = run_tool("lccvd", cu + " -o " + dir.file("cu.h5") + " -m 12 -q");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const SitesFile sf = read_sites(dir.file("cu.h5"));
  EXPECT_EQ(sf.frames, 20u);
  EXPECT_EQ(sf.sites, 9u);
  for (const auto& cap : sf.capacity)
    for (auto v : cap) EXPECT_EQ(v, 12u);
  for (const auto& pos : sf.position)
    for (std::size_t k = 0; k < pos.size(); ++k) {
      EXPECT_GE(pos[k], c.box.lo[k % 3]);
      EXPECT_LT(pos[k], c.box.hi[k % 3]);
    }
  r = run_tool("lccvd", halo + " -o " + dir.file("halo.h5") + " -m 64 -l 0.2 --relax -q");
  EXPECT_EQ(r.exit_code, 0) << r.output;
}

// The pair sweep of a group (candidate_pairs) against all n(n-1)/2 pairs, on plain and periodic
// axes: it must find exactly the pairs the criterion admits, also across the box's seam.
// Geometry::wrap returns points already inside the box without its division and floor; the
// result must be the general formula's bits everywhere, at the box's ends above all, where
// r / len rounds up to 1 (the general case then subtracts len).
TEST(LccvdGeometry, WrapShortcutGivesTheGeneralFormula) {
  for (const double lo : {-1.0, 0.0, 0.3, 1e6}) {
    for (const double len : {2.0, 1.0, 0.1, 3.0e-7, 12345.678}) {
      Geometry geo;
      geo.dim = 1;
      geo.lo[0] = lo;
      geo.len[0] = len;
      geo.periodic[0] = true;
      const auto general = [&](double x) {
        double r = x - lo;
        r -= len * std::floor(r / len);
        if (r >= len) r = 0;
        return lo + r;
      };
      std::vector<double> xs = {lo, lo + len, lo - len, lo + 0.5 * len, lo + 3.7 * len, lo - 2.2 * len};
      for (const double edge : {lo, lo + len})
        for (int k = 0; k < 40; ++k) {
          xs.push_back(edge - double(k) * std::nextafter(std::abs(edge) + len, 1e300) * 1e-17);
          xs.push_back(std::nextafter(edge, -1e300));
          xs.push_back(std::nextafter(edge, 1e300));
        }
      double x = lo + len;
      for (int k = 0; k < 64; ++k) xs.push_back(x = std::nextafter(x, -1e300));
      for (const double v : xs) {
        const double got = geo.wrap(0, v), want = general(v);
        EXPECT_EQ(std::memcmp(&got, &want, sizeof got), 0) << "lo " << lo << " len " << len << " x " << v;
      }
    }
  }
}

// Geometry::delta skips its division within half the box; the bits must be the general
// formula's, at half the box (rint's ties to even), around zero (-0 becomes +0) and beyond.
TEST(LccvdGeometry, DeltaShortcutGivesTheGeneralFormula) {
  for (const double len : {2.0, 1.0, 0.1, 3.0e-7, 12345.678}) {
    Geometry geo;
    geo.dim = 1;
    geo.len[0] = len;
    geo.periodic[0] = true;
    const auto general = [&](double from, double to) {
      double d = to - from;
      d -= len * std::rint(d / len);
      return d;
    };
    std::vector<double> ds = {0.0, -0.0, 0.5 * len, -0.5 * len, len, -len, 1.5 * len, -2.5 * len, 0.25 * len, 1e-300};
    for (const double h : {0.5 * len, -0.5 * len, 0.0})
      for (double x = h, y = h, k = 0; k < 40; ++k) {
        ds.push_back(x = std::nextafter(x, 1e300));
        ds.push_back(y = std::nextafter(y, -1e300));
      }
    std::vector<std::pair<double, double>> cases = {{0.0, -0.0}, {-0.0, 0.0}, {-0.0, -0.0}};  // -0 - +0 is -0
    for (const double from : {0.0, -0.0, 0.3, -7.25})
      for (const double d : ds) cases.push_back({from, from + d});
    for (const auto& [from, to] : cases) {
      const double got = geo.delta(0, from, to), want = general(from, to);
      EXPECT_EQ(std::memcmp(&got, &want, sizeof got), 0) << "len " << len << " from " << from << " to " << to;
    }
  }
}

TEST(LccvdGroups, PairSweepMatchesAllPairsOnPlainAndPeriodicAxes) {
  for (int periodic = 0; periodic < 3; ++periodic) {  // none, x only, both axes
    Diagram<2> g;
    g.geo.dim = 2;
    for (int a = 0; a < 2; ++a) {
      g.geo.lo[a] = -1;
      g.geo.len[a] = 2;
      g.geo.periodic[a] = periodic == 2 || (periodic == 1 && a == 0);
    }
    g.geo.any_periodic = periodic > 0;
    const std::uint32_t S = 200;
    g.resize(S);
    std::mt19937 rng(7 + periodic);
    std::uniform_real_distribution<double> pos(-1, 1), rad(0.01, 0.12);
    std::vector<std::uint32_t> sites;
    for (std::uint32_t s = 0; s < S; ++s) {
      // Sites on both sides of the seam at x = +-1, so that pairs across it exist.
      g.site[s] = {s % 2 ? pos(rng) : (s % 4 ? 0.95 : -0.95) + 0.04 * pos(rng), pos(rng)};
      // A few sites with far points (large radii): seen from their own end, and on the torus
      // reaching half the box (checked against every site).
      g.radius[s] = s % 50 == 7 ? 0.3 + 0.3 * (s % 3) : rad(rng);
      sites.push_back(s);
    }
    const auto near = [&](std::uint32_t i, std::uint32_t j) {
      double d2 = 0;
      for (int a = 0; a < 2; ++a) {
        const double d = g.geo.delta(a, g.site[i][a], g.site[j][a]);
        d2 += d * d;
      }
      return std::sqrt(d2) < g.radius[i] + g.radius[j];
    };
    std::vector<SitePair> brute;
    for (std::uint32_t a = 0; a < S; ++a)
      for (std::uint32_t b = a + 1; b < S; ++b)
        if (near(a, b)) brute.push_back({a, b});
    std::uint64_t pruned = 0, calls = 0;
    const auto swept = candidate_pairs(
        g, sites, [&](std::uint32_t i, std::uint32_t j) { return ++calls, near(i, j); }, &pruned);
    EXPECT_EQ(swept, brute) << "periodic axes " << periodic;
    EXPECT_EQ(pruned, std::uint64_t(S) * (S - 1) / 2 - brute.size());
    EXPECT_LT(calls, std::uint64_t(S) * (S - 1) / 4) << "the sweep should skip most pairs";
    if (periodic > 0) {
      bool across = false;
      for (const auto& [a, b] : brute) across |= std::abs(g.site[a][0] - g.site[b][0]) > 1;
      EXPECT_TRUE(across) << "the case must have pairs across the seam";
    }
  }
}

// Sites in a band narrower than their reach, with tied coordinates on the periodic sweep axis:
// the walks up and down the circle can both reach a tied site, and each pair must still come
// once (a repeated pair would run twice in the swap network).
TEST(LccvdGroups, PairSweepListsEachPairOnceWithTiesInANarrowBand) {
  Diagram<2> g;
  g.geo.dim = 2;
  for (int a = 0; a < 2; ++a) {
    g.geo.lo[a] = -1;
    g.geo.len[a] = 2;
    g.geo.periodic[a] = true;
  }
  g.geo.any_periodic = true;
  const std::uint32_t S = 24;
  g.resize(S);
  std::vector<std::uint32_t> sites;
  for (std::uint32_t s = 0; s < S; ++s) {
    g.site[s] = {s % 3 == 0 ? 0.0 : 0.01 * double(s % 3), 0.02 * double(s)};  // x in {0, 0.01, 0.02}
    g.radius[s] = 0.06;
    sites.push_back(s);
  }
  std::vector<SitePair> brute;
  const auto near = [&](std::uint32_t i, std::uint32_t j) {
    const double dx = g.geo.delta(0, g.site[i][0], g.site[j][0]), dy = g.geo.delta(1, g.site[i][1], g.site[j][1]);
    return std::sqrt(dx * dx + dy * dy) < g.radius[i] + g.radius[j];
  };
  for (std::uint32_t a = 0; a < S; ++a)
    for (std::uint32_t b = a + 1; b < S; ++b)
      if (near(a, b)) brute.push_back({a, b});
  std::uint64_t pruned = 0;
  EXPECT_EQ(candidate_pairs(g, sites, near, &pruned), brute);
  EXPECT_EQ(pruned, std::uint64_t(S) * (S - 1) / 2 - brute.size());
}

// --device host-slots runs the GPU path's algorithm on the host and says so in its statistics;
// its capacities obey the interval like every device's.
TEST(LccvdCli, HostSlotsDeviceRunsTheGpuAlgorithm) {
  TempDir dir;
  const std::string out = dir.file("s.h5");
  auto r = run_tool("lccvd", "'synthetic:balzer-constant?n=16384&periodic=1' -o " + out +
                                 " -m 64 -l 0.1 -q --device host-slots --stats " + dir.file("st.json"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::ifstream in(dir.file("st.json"));
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["device"].get<std::string>(), "host-slots");
  const auto& sec = j["frame_stats"][0]["seconds"];
  EXPECT_GT(sec["exchange_plan"].get<double>(), 0.0);
  EXPECT_LE(sec["exchange_plan"].get<double>() + sec["exchange_store"].get<double>(), sec["exchange"].get<double>());
  const SitesFile sf = read_sites(out);
  ASSERT_EQ(sf.sites, 256u);
  ASSERT_EQ(sf.capacity.size(), 1u);
  for (std::uint32_t c : sf.capacity[0]) {  // floor(64 * 0.9) and ceil(64 * 1.1): capacity_for
    EXPECT_GE(c, 57u);
    EXPECT_LE(c, 71u);
  }
}

}  // namespace
}  // namespace hpv::lccvd
