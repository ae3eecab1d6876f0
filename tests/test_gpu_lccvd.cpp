// The GPU path of lccvd (slot arrays, consolidated task items one per warp lane) against the CPU
// path on the same points and seed. Both end in a local optimum of pair exchanges; the orders of
// the slots inside a site differ, so the results agree in distribution, not bitwise: the same
// capacity constraints exactly, q within 0.01, energy within kEnergyTol (relative).
//   LccvdSlots.* run the GPU path's algorithm on the host (Device::kHostSlots), in every build.
//   GpuLccvd.*   run it on the GPU; they skip visibly ("no GPU: <reason>") without one. The CLI
//                on the GPU is exercised by bench/gpu_lccvd.sh (the bundle has no build tree).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <string>

#include "lccvd/diagram.h"
#include "lccvd/exchange_slots.h"
#include "lccvd/lccvd.h"
#include "lccvd/metrics.h"
#include "lccvd/particles.h"
#include "lccvd/slot_arrays.h"
#include "render/render.h"
#include "support/run_tool.h"

namespace hpv::lccvd {
namespace {

// The host slots give the CPU's diagram up to rounding (energies equal to 8 digits on these
// cases), and so does the GPU, built without contraction. A run that ends in another local
// optimum (as another seed does) differs by up to 0.05 in q and 4% in energy on these cases, so
// these tolerances also catch a path that diverges from the CPU's trajectory.
constexpr double kEnergyTol = 0.01;
constexpr double kQualityTol = 0.01;

struct Case {
  const char* spec;
  std::uint32_t m;
  double looseness;
};

// Strict 2-D constant density (Table 3.2), loose 2-D rho, loose periodic 3-D.
const Case kCases[] = {{"balzer-constant?n=32768&seed=11", 128, 0.0},
                       {"balzer-rho?n=32768&seed=12", 128, 0.2},
                       {"argon?n=16384&seed=13", 64, 0.2}};

StepResult solve(const Particles& pts, const Case& c, Device device) {
  Params p;
  p.points_per_site = c.m;
  p.looseness = c.looseness;
  p.device = device;
  Solver solver(pts, p);
  return solver.step(0);
}

void expect_monotone(const std::vector<double>& e) {
  ASSERT_GE(e.size(), 2u);
  for (std::size_t k = 1; k < e.size(); ++k) EXPECT_LE(e[k], e[k - 1] * (1 + 1e-12)) << "iteration " << k;
}

// `other` keeps the capacities, converges with a monotone energy, and matches `cpu` in q and
// energy; the assignment agrees with the capacities.
void expect_same_distribution(const Particles& pts, const Case& c, const StepResult& cpu, const StepResult& other) {
  Params p;
  p.points_per_site = c.m;
  p.looseness = c.looseness;
  const Capacity cap = capacity_for(pts.count(0), p);
  ASSERT_EQ(other.capacity.size(), cap.sites);
  std::vector<std::uint32_t> count(cap.sites, 0);
  for (std::uint32_t s : other.assignment) ++count.at(s);
  for (std::size_t s = 0; s < cap.sites; ++s) {
    EXPECT_GE(other.capacity[s], cap.cmin) << "site " << s;
    EXPECT_LE(other.capacity[s], cap.cmax) << "site " << s;
    EXPECT_EQ(count[s], other.capacity[s]) << "site " << s;
  }
  EXPECT_EQ(other.stats.stop_reason, "converged");
  expect_monotone(other.stats.energy_history);
  const auto& P = pts.frames[0].pos;
  const double q_cpu = coverage_quality(cpu.sites, pts.dim, P), q = coverage_quality(other.sites, pts.dim, P);
  EXPECT_NEAR(q, q_cpu, kQualityTol) << c.spec;
  EXPECT_NEAR(other.stats.energy / cpu.stats.energy, 1.0, kEnergyTol)
      << c.spec << ": energy " << other.stats.energy << " against the CPU's " << cpu.stats.energy;
}

// The serial part of a pair exchange takes the candidates largest first from heaps (any order
// in) or from arrays sorted ascending (what the kernel does for up to 32 a side): both must make
// the same swaps and moves and leave the same slots, sums and taken candidates, bit for bit.
TEST(LccvdSlots, SortedCandidatesGiveTheHeapsResult) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> unit(0, 1);
  for (int trial = 0; trial < 200; ++trial) {
    const std::uint32_t cmin = trial % 2 ? 24 : 32, cmax = trial % 2 ? 40 : 32, n = 32;
    std::vector<Slot<2>> slots(2 * cmax);
    std::vector<std::uint32_t> count = {n, n}, version = {0, 0};
    std::vector<double> sum(4, 0), site(4), radius(2, 0), energy(2, 0);
    // Two overlapping clouds, points on a coarse grid so that equal projections (ties) occur.
    const double off = 0.2 + 0.6 * unit(rng);
    for (std::uint32_t s = 0; s < 2; ++s)
      for (std::uint32_t k = 0; k < n; ++k) {
        Slot<2>& x = slots[s * cmax + k];
        x.x[0] = float(std::floor((unit(rng) + s * off) * 16) / 16);
        x.x[1] = float(std::floor(unit(rng) * 16) / 16);
        x.id = s * n + k;
      }
    SlotArrays<2> v;
    v.slots = slots.data();
    v.count = count.data();
    v.version = version.data();
    v.sum = sum.data();
    v.site = site.data();
    v.radius = radius.data();
    v.energy = energy.data();
    v.cap = cmax;
    v.cmin = cmin;
    v.cmax = cmax;
    v.geo.dim = 2;
    refresh_slot_site(v, 0);
    refresh_slot_site(v, 1);
    const PairFrame<2> f = pair_frame(v, 0, 1);
    std::vector<SlotCandidate> ci(cmax), cj(cmax);
    const std::uint32_t hi = collect_slot_candidates(v, 0, f.u, 1.0, -1e300, ci.data());
    const std::uint32_t hj = collect_slot_candidates(v, 1, f.u, -1.0, -1e300, cj.data());
    // Run on copies: heaps on shuffled candidates, and ascending arrays.
    const auto run = [&](bool sorted, std::vector<Slot<2>>* out_slots, std::vector<double>* out_sum,
                         std::vector<SlotCandidate>* out_ci, std::vector<SlotCandidate>* out_cj) {
      *out_slots = slots;
      *out_sum = sum;
      std::vector<std::uint32_t> cnt = count;
      SlotArrays<2> w = v;
      w.slots = out_slots->data();
      w.sum = out_sum->data();
      w.count = cnt.data();
      *out_ci = ci;
      *out_cj = cj;
      const auto asc = [](const SlotCandidate& a, const SlotCandidate& b) { return before(b, a); };
      if (sorted) {
        std::sort(out_ci->begin(), out_ci->begin() + hi, asc);
        std::sort(out_cj->begin(), out_cj->begin() + hj, asc);
      } else {
        std::shuffle(out_ci->begin(), out_ci->begin() + hi, rng);
        std::shuffle(out_cj->begin(), out_cj->begin() + hj, rng);
      }
      return pair_swaps_and_moves(w, 0, 1, f, n, n, out_ci->data(), hi, out_cj->data(), hj, sorted);
    };
    std::vector<Slot<2>> s_heap, s_sorted;
    std::vector<double> m_heap, m_sorted;
    std::vector<SlotCandidate> i_heap, j_heap, i_sorted, j_sorted;
    const PairMoves<2> a = run(false, &s_heap, &m_heap, &i_heap, &j_heap);
    const PairMoves<2> b = run(true, &s_sorted, &m_sorted, &i_sorted, &j_sorted);
    ASSERT_EQ(a.changed, b.changed) << "trial " << trial;
    EXPECT_EQ(a.mi, b.mi);
    EXPECT_EQ(a.mj, b.mj);
    EXPECT_EQ(a.in_i, b.in_i);
    EXPECT_EQ(a.in_j, b.in_j);
    EXPECT_EQ(m_heap, m_sorted) << "trial " << trial;
    for (std::size_t k = 0; k < slots.size(); ++k) {
      EXPECT_EQ(s_heap[k].id, s_sorted[k].id) << "trial " << trial << " slot " << k;
      EXPECT_EQ(s_heap[k].x[0], s_sorted[k].x[0]);
      EXPECT_EQ(s_heap[k].x[1], s_sorted[k].x[1]);
    }
    if (trial == 0) {
      EXPECT_GT(a.changed, 0u) << "the clouds overlap: some points must change site";
    }
  }
}

// The kernel's team sort of larger candidate sets: the bitonic network over the next power of
// two, with the positions past h virtual, against std::sort, for every h up to 300 and a few
// large ones, with ties in the projections.
TEST(LccvdSlots, BitonicNetworkSortsAnyLength) {
  std::mt19937 rng(9);
  std::uniform_int_distribution<int> coarse(0, 40);
  const auto asc = [](const SlotCandidate& a, const SlotCandidate& b) { return before(b, a); };
  std::vector<std::uint32_t> lengths;
  for (std::uint32_t h = 0; h <= 300; ++h) lengths.push_back(h);
  for (std::uint32_t h : {1000u, 1024u, 1025u, 4095u, 8192u}) lengths.push_back(h);
  for (std::uint32_t h : lengths) {
    std::vector<SlotCandidate> c(h + 3);
    for (std::uint32_t k = 0; k < h; ++k) c[k] = SlotCandidate{coarse(rng) * 0.25 - 3, std::uint32_t(rng() % 100000)};
    for (std::uint32_t k = h; k < h + 3; ++k) c[k] = SlotCandidate{-7.0, 7u};  // must stay untouched
    std::vector<SlotCandidate> want(c.begin(), c.begin() + h);
    std::sort(want.begin(), want.end(), asc);
    bitonic_sort_ascending(c.data(), h);
    for (std::uint32_t k = 0; k < h; ++k) {
      ASSERT_EQ(c[k].p, want[k].p) << "h " << h << " at " << k;
      ASSERT_EQ(c[k].slot, want[k].slot) << "h " << h << " at " << k;
    }
    for (std::uint32_t k = h; k < h + 3; ++k) EXPECT_EQ(c[k].slot, 7u) << "h " << h << ": wrote past the end";
  }
}

TEST(LccvdSlots, HostSlotsMatchCpuInDistribution) {
  for (const Case& c : kCases) {
    const Particles pts = read_particles(std::string("synthetic:") + c.spec, ReadOptions{});
    const StepResult cpu = solve(pts, c, Device::kCpu);
    const StepResult slots = solve(pts, c, Device::kHostSlots);
    expect_same_distribution(pts, c, cpu, slots);
    // On the host the decisions are the CPU's (same pair order, same candidate order; only the
    // slot order inside a site and so the summation order differ): the same diagram up to rounding.
    ASSERT_EQ(slots.sites.size(), cpu.sites.size());
    double max_diff = 0;
    for (std::size_t k = 0; k < cpu.sites.size(); ++k) max_diff = std::max(max_diff, std::abs(slots.sites[k] - cpu.sites[k]));
    EXPECT_LT(max_diff, 1e-9) << c.spec;
    EXPECT_EQ(slots.capacity, cpu.capacity) << c.spec;
    const auto& P = pts.frames[0].pos;
    std::printf("[ LccvdSlots ] %s: energy cpu %.8g slots %.8g, q cpu %.4f slots %.4f, iterations cpu %u slots %u\n",
                c.spec, cpu.stats.energy, slots.stats.energy, coverage_quality(cpu.sites, pts.dim, P),
                coverage_quality(slots.sites, pts.dim, P), cpu.stats.iterations, slots.stats.iterations);
  }
}

// A store that checks every summary of the host store against a full refresh of a fresh store
// holding the same points: the refresh's skipping of sites whose version did not change must
// not change a bit of it (positions, radii, energies; counts and versions as well).
template <int D>
class FullRefreshCheck final : public SlotStore<D> {
 public:
  FullRefreshCheck(std::uint32_t S, std::uint32_t cap, std::uint32_t cmin, std::uint32_t cmax, const Geometry& geo)
      : S_(S), cap_(cap), cmin_(cmin), cmax_(cmax), geo_(geo),
        inner_(make_host_slot_store<D>(S, cap, cmin, cmax, geo)) {}
  void upload(const Slot<D>* slots, const SiteSummary& s, const std::vector<double>& sum) override {
    inner_->upload(slots, s, sum);
  }
  void download_slots(Slot<D>* slots, std::vector<std::uint32_t>* count) override {
    inner_->download_slots(slots, count);
  }
  void refresh(SiteSummary* out) override {
    inner_->refresh(out);
    check(*out);
  }
  void step(const std::vector<Task>& tasks, const std::vector<GroupSteps>& groups, std::vector<TaskResult>* results,
            SiteSummary* out) override {
    inner_->step(tasks, groups, results, out);
    check(*out);
  }
  std::uint64_t peak_bytes() const override { return 0; }

  int checks = 0;
  std::uint64_t unchanged = 0;  // sites whose version a step left as it was (the skipped ones)

 private:
  void check(const SiteSummary& got) {
    std::vector<Slot<D>> slots(std::size_t(S_) * cap_);
    std::vector<std::uint32_t> count;
    inner_->download_slots(slots.data(), &count);
    auto fresh = make_host_slot_store<D>(S_, cap_, cmin_, cmax_, geo_);
    fresh->upload(slots.data(), got, std::vector<double>(std::size_t(S_) * D, 0.0));
    SiteSummary full;
    fresh->refresh(&full);  // a fresh store has refreshed no site: all of them now
    EXPECT_EQ(full.site, got.site) << "check " << checks;
    EXPECT_EQ(full.radius, got.radius) << "check " << checks;
    EXPECT_EQ(full.energy, got.energy) << "check " << checks;
    EXPECT_EQ(full.count, got.count) << "check " << checks;
    if (!last_version_.empty())
      for (std::uint32_t k = 0; k < S_; ++k) unchanged += got.version[k] == last_version_[k];
    last_version_ = got.version;
    ++checks;
  }
  std::uint32_t S_, cap_, cmin_, cmax_;
  Geometry geo_;
  std::unique_ptr<SlotStore<D>> inner_;
  std::vector<std::uint32_t> last_version_;
};

TEST(LccvdSlots, RefreshOfChangedSitesEqualsAFullRefresh) {
  for (const double looseness : {0.0, 0.3}) {
    const Particles pts = read_particles("synthetic:balzer-rho?n=6144&seed=5", ReadOptions{});
    Params p;
    p.points_per_site = 96;
    p.looseness = looseness;
    p.group_size = 16;
    const std::size_t n = pts.count(0);
    const Capacity cap = capacity_for(n, p);
    Diagram<2> g;
    g.geo = Geometry::from(pts);
    g.cmin = cap.cmin;
    g.cmax = cap.cmax;
    g.resize(cap.sites);
    initialize(g, pts.frames[0].pos.data(), n, p.seed);
    FullRefreshCheck<2> store(cap.sites, cap.cmax, cap.cmin, cap.cmax, g.geo);
    StepStats st;
    exchange_slots(g, p, &st, store);
    EXPECT_GT(store.checks, 5) << looseness;
    EXPECT_GT(store.unchanged, 0u) << looseness << ": no step left a site unchanged, nothing was skipped";
    std::printf("[ LccvdSlots ] L %.1f: %d summaries checked, %llu site refreshes skipped, %u iterations\n", looseness,
                store.checks, static_cast<unsigned long long>(store.unchanged), st.iterations);
  }
}

// Groups not planned again (plan_cache.h) change nothing: the same points per site, the same
// sites and the same statistics as planning every group in every iteration, strict and loose,
// on a torus and in a box; and some groups were reused.
TEST(LccvdSlots, KeptCleanPlansChangeNothing) {
  struct Run {
    const char* spec;
    std::uint32_t m;
    double looseness;
  };
  for (const Run& run : {Run{"balzer-constant?n=16384&seed=4&grid=1&periodic=1", 64, 0.0},
                         Run{"balzer-rho?n=12288&seed=6", 48, 0.2}}) {
    const Particles pts = read_particles(std::string("synthetic:") + run.spec, ReadOptions{});
    Params p;
    p.points_per_site = run.m;
    p.looseness = run.looseness;
    p.group_size = 16;
    const std::size_t n = pts.count(0);
    const Capacity cap = capacity_for(n, p);
    std::vector<Diagram<2>> g(2);
    std::vector<StepStats> st(2);
    for (int keep = 0; keep < 2; ++keep) {
      g[keep].geo = Geometry::from(pts);
      g[keep].cmin = cap.cmin;
      g[keep].cmax = cap.cmax;
      g[keep].resize(cap.sites);
      initialize(g[keep], pts.frames[0].pos.data(), n, p.seed);
      auto store = make_host_slot_store<2>(cap.sites, cap.cmax, cap.cmin, cap.cmax, g[keep].geo);
      SlotExchangeOptions o;
      o.keep_clean_plans = keep == 1;
      exchange_slots(g[keep], p, &st[keep], *store, o);
    }
    EXPECT_EQ(st[0].plans_reused, 0u) << run.spec;
    EXPECT_GT(st[1].plans_reused, 0u) << run.spec << ": no group plan was reused";
    EXPECT_EQ(st[0].iterations, st[1].iterations) << run.spec;
    EXPECT_EQ(st[0].exchanged, st[1].exchanged) << run.spec;
    EXPECT_EQ(st[0].pairs_checked, st[1].pairs_checked) << run.spec;
    EXPECT_EQ(st[0].pairs_pruned, st[1].pairs_pruned) << run.spec;
    EXPECT_EQ(st[0].pairs_stable, st[1].pairs_stable) << run.spec;
    EXPECT_EQ(st[0].energy_history, st[1].energy_history) << run.spec;
    EXPECT_EQ(g[0].site, g[1].site) << run.spec;
    bool same_points = true;
    for (std::size_t s = 0; s < cap.sites && same_points; ++s) {
      same_points = g[0].pts[s].size() == g[1].pts[s].size();
      for (std::size_t k = 0; k < g[0].pts[s].size() && same_points; ++k)
        same_points = g[0].pts[s][k].id == g[1].pts[s][k].id;
    }
    EXPECT_TRUE(same_points) << run.spec;
    std::printf("[ LccvdSlots ] %s: %u iterations, %llu group plans reused\n", run.spec, st[1].iterations,
                static_cast<unsigned long long>(st[1].plans_reused));
  }
}

// Without a usable GPU --device cuda is a clear error, not a silent CPU run; auto takes the CPU.
TEST(LccvdSlots, DeviceCudaWithoutGpuIsAClearError) {
  std::string why;
  Capacity cap;
  cap.sites = 1;
  cap.cmin = cap.cmax = 100;
  if (cuda_usable(2, cap, 128, &why)) GTEST_SKIP() << "a GPU is usable here: " << why;
  test::TempDir dir;
  auto r = test::run_tool("lccvd", "'synthetic:balzer-constant?n=2000' -o " + dir.file("s.h5") + " -m 100 -q --device cuda");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--device cuda: "), std::string::npos) << r.output;
  r = test::run_tool("lccvd", "'synthetic:balzer-constant?n=2000' -o " + dir.file("s.h5") + " -m 100 -q --device auto");
  EXPECT_EQ(r.exit_code, 0) << r.output;
}

#define HPV_REQUIRE_GPU()                                          \
  do {                                                             \
    std::string why_;                                              \
    if (!gpu_available(&why_)) GTEST_SKIP() << "no GPU: " << why_; \
  } while (0)

TEST(GpuLccvd, MatchesCpuInDistribution) {
  HPV_REQUIRE_GPU();
  for (const Case& c : kCases) {
    const Particles pts = read_particles(std::string("synthetic:") + c.spec, ReadOptions{});
    const StepResult cpu = solve(pts, c, Device::kCpu);
    const StepResult gpu = solve(pts, c, Device::kCuda);
    expect_same_distribution(pts, c, cpu, gpu);
    // The kernel is built without multiply-add contraction (lib/CMakeLists.txt), so it runs the
    // host-slot twin's arithmetic: the same diagram (a race or a lost update would not be).
    const StepResult twin = solve(pts, c, Device::kHostSlots);
    double max_diff = 0;
    for (std::size_t k = 0; k < twin.sites.size() && k < gpu.sites.size(); ++k)
      max_diff = std::max(max_diff, std::abs(gpu.sites[k] - twin.sites[k]));
    EXPECT_LT(max_diff, 1e-9) << c.spec << ": GPU against its host twin";
    EXPECT_EQ(gpu.capacity, twin.capacity) << c.spec;
    EXPECT_EQ(gpu.stats.iterations, twin.stats.iterations) << c.spec;
    EXPECT_GT(gpu.stats.device_bytes, 0u);
    std::printf("[ GpuLccvd ] %s: energy cpu %.6g gpu %.6g, iterations cpu %u gpu %u, exchange s cpu %.3f gpu %.3f\n",
                c.spec, cpu.stats.energy, gpu.stats.energy, cpu.stats.iterations, gpu.stats.iterations,
                cpu.stats.seconds_exchange, gpu.stats.seconds_exchange);
  }
}

// Time series and (C): frames after the first start from the carried-over assignment, and the
// relaxation rounds interleave with GPU exchanges; capacities stay within c_max (the relaxation
// may leave sites below c_min), and every frame equals the host twin's.
TEST(GpuLccvd, FramesAndRelaxationKeepCapacities) {
  HPV_REQUIRE_GPU();
  const Particles pts = read_particles("synthetic:argon?n=8192&frames=3&seed=14", ReadOptions{});
  Params p;
  p.points_per_site = 32;
  p.looseness = 0.3;
  p.relax = true;
  p.device = Device::kCuda;
  Solver solver(pts, p);
  Params twin_params = p;
  twin_params.device = Device::kHostSlots;
  Solver twin(pts, twin_params);
  const Capacity cap = solver.capacity();
  for (std::size_t t = 0; t < pts.frames.size(); ++t) {
    const StepResult r = solver.step(t);
    const StepResult w = twin.step(t);
    EXPECT_EQ(r.capacity, w.capacity) << "frame " << t << ": GPU against its host twin";
    EXPECT_NEAR(r.stats.energy / w.stats.energy, 1.0, 1e-9) << "frame " << t;
    std::size_t total = 0;
    for (auto c : r.capacity) {
      EXPECT_LE(c, cap.cmax);
      total += c;
    }
    EXPECT_EQ(total, pts.count(t));
    EXPECT_LT(r.stats.energy, r.stats.energy_initial * (1 + 1e-12)) << "frame " << t;
  }
}

}  // namespace
}  // namespace hpv::lccvd
