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
#include <string>

#include "lccvd/lccvd.h"
#include "lccvd/metrics.h"
#include "lccvd/particles.h"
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
