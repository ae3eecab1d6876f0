// render --distributed as users run it: mpirun with P = 1..4 ranks on this machine
// (oversubscribed), compared with the single-process renderer, and its failures.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "core/camera_path.h"
#include "io/image_io.h"
#include "support/run_tool.h"
#include "synthetic/synthetic.h"

namespace hpv {
namespace {

using test::file_exists;
using test::run_tool;
using test::TempDir;

#ifdef HPV_TEST_MPIEXEC
#define SKIP_WITHOUT_MPI()
// mpirun as CI runs it (root, 2 cores): root allowed, more ranks than cores allowed, and a
// time limit so that a hang fails the test instead of the suite.
test::ToolResult run_mpi(const std::string& ranks_and_args) {
  const std::string cmd = std::string("OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 timeout 120 ") +
                          HPV_TEST_MPIEXEC + " --oversubscribe " + ranks_and_args;
  return test::run_shell(cmd);
}
#else
#define SKIP_WITHOUT_MPI() GTEST_SKIP() << "this build has no MPI: render --distributed is not tested"
test::ToolResult run_mpi(const std::string&) { return {}; }
#endif

std::string render_bin() { return std::string(HPV_BIN_DIR) + "/render"; }

constexpr const char* kVolume = "'synthetic:marschner-lobb?n=40'";
constexpr int kFrames = 3;

// A path that zooms and orbits, written where the single-process renderer can read it too.
std::string write_path(const TempDir& d) {
  AnyVolume v = make_synthetic("marschner-lobb?n=40");
  const Grid& g = grid_of(v);
  const CameraPath p = orbit_path(g.box_min(), g.box_max(), 10, 250, 25, 2.5, 1.2, 48, 40);
  std::ofstream(d.file("path.json")) << p.to_json();
  return d.file("path.json");
}

// The single-process frames of the same path: render --path P --frame K/N gives the times of
// CameraPath::sample(N), the frames the distributed run renders.
std::vector<Image> single_process_frames(const TempDir& d, const std::string& path, const std::string& extra) {
  std::vector<Image> out;
  for (int k = 1; k <= kFrames; ++k) {
    const std::string file = d.file("single" + std::to_string(k) + ".pfm");
    auto r = run_tool("render", std::string(kVolume) + " -q --device cpu --path " + path + " --frame " +
                                    std::to_string(k) + "/" + std::to_string(kFrames) + " " + extra + " -o " + file);
    EXPECT_EQ(r.exit_code, 0) << r.output;
    out.push_back(read_pfm(file));
  }
  return out;
}

std::vector<Image> distributed_frames(const TempDir& d, int ranks, const std::string& path, const std::string& extra,
                                      const std::string& tag) {
  const std::string pattern = d.file(tag + "_%02d.pfm");
  auto r = run_mpi("-np " + std::to_string(ranks) + " " + render_bin() + " " + kVolume + " -q --distributed --device cpu" +
                   " --camera-path " + path + " --frames " + std::to_string(kFrames) + " " + extra + " -o " + pattern);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  std::vector<Image> out;
  for (int k = 0; k < kFrames; ++k) {
    char name[64];
    std::snprintf(name, sizeof name, "%s_%02d.pfm", tag.c_str(), k);
    if (!file_exists(d.file(name))) return out;
    out.push_back(read_pfm(d.file(name)));
  }
  return out;
}

// The tolerance: RMSE 1e-4 against the single-process image, for P = 1..4, any brick
// count and every variant of Table 7.2 (early termination off: with it each brick stops at its
// own opacity, see BrickCompositing.EarlyTerminationDiffersAtMostByTheRemainder).
TEST(DistributedCli, MatchesSingleProcessForEveryRankCountBrickCountAndVariant) {
  SKIP_WITHOUT_MPI();
  TempDir d;
  const std::string path = write_path(d);
  const std::vector<Image> want = single_process_frames(d, path, "--ert 1");
  const char* variants[] = {"", "--no-redundancy", "--clustered", "--no-split", "--clustered --no-redundancy"};
  const int bricks[] = {8, 27, 12, 5, 64};
  int run = 0;
  for (int ranks = 1; ranks <= 4; ++ranks)
    for (const char* v : variants) {
      const int n = bricks[run % 5];
      const std::string extra = std::string(v) + " --ert 1 --bricks " + std::to_string(n);
      const std::vector<Image> got = distributed_frames(d, ranks, path, extra, "r" + std::to_string(run++));
      ASSERT_EQ(got.size(), want.size()) << ranks << " ranks " << extra;
      for (int k = 0; k < kFrames; ++k) {
        const ImageError e = compare_images(want[k], got[k], true);
        EXPECT_LT(e.rmse, 1e-4) << ranks << " ranks, " << extra << ", frame " << k;
      }
    }
}

TEST(DistributedCli, ShadingAndBackgroundMatchToo) {
  SKIP_WITHOUT_MPI();
  TempDir d;
  const std::string path = write_path(d);
  const std::string extra = "--ert 1 --shading on --background 0.1,0.2,0.3";
  const std::vector<Image> want = single_process_frames(d, path, extra);
  const std::vector<Image> got = distributed_frames(d, 3, path, extra + " --bricks 27", "s");
  ASSERT_EQ(got.size(), want.size());
  for (int k = 0; k < kFrames; ++k) EXPECT_LT(compare_images(want[k], got[k], true).rmse, 1e-4) << k;
}

// The image depends only on the bricks, not on which rank rendered what: golden tests can
// compare runs with any rank count bit for bit.
TEST(DistributedCli, SameBricksGiveIdenticalFramesWhateverTheRankCount) {
  SKIP_WITHOUT_MPI();
  TempDir d;
  const std::string path = write_path(d);
  const std::vector<Image> a = distributed_frames(d, 1, path, "--bricks 27", "a");
  const std::vector<Image> b = distributed_frames(d, 4, path, "--bricks 27 --clustered", "b");
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) EXPECT_EQ(a[k].rgba, b[k].rgba) << k;
}

TEST(DistributedCli, StatsRecordRanksJobsAndTimings) {
  SKIP_WITHOUT_MPI();
  TempDir d;
  const std::string path = write_path(d);
  auto r = run_mpi("-np 3 " + render_bin() + " " + kVolume + " -q --distributed --device cpu --camera-path " + path +
                   " --frames 4 --bricks 27 --no-redundancy -o " + d.file("f%d.pfm") + " --stats " + d.file("s.json"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  nlohmann::json s = nlohmann::json::parse(std::ifstream(d.file("s.json")));
  EXPECT_EQ(s["tool"], "render");
  EXPECT_EQ(s["ranks"], 3);
  EXPECT_EQ(s["bricks"]["count"], 27);
  EXPECT_DOUBLE_EQ(s["redundancy"].get<double>(), 1.0);
  ASSERT_EQ(s["frames"].size(), 4u);
  for (const auto& f : s["frames"]) {
    EXPECT_EQ(f["rank_seconds"].size(), 3u);
    EXPECT_GE(f["max_rank_seconds"].get<double>(), f["min_rank_seconds"].get<double>());
    EXPECT_GT(f["jobs"].get<int>(), 0);
    EXPECT_GE(f["composite_seconds"].get<double>(), 0);
  }
  for (int k = 0; k < 4; ++k) EXPECT_TRUE(file_exists(d.file("f" + std::to_string(k) + ".pfm")));
}

// A rank that cannot read the volume (here: its working directory lacks the file, as a node
// without the shared mount would) fails the whole run, with rank 0 naming it; nothing is written.
TEST(DistributedCli, ARankThatCannotReadTheVolumeFailsTheRunClearly) {
  SKIP_WITHOUT_MPI();
  TempDir d;
  const std::string good = d.file("good"), bad = d.file("bad");
  std::filesystem::create_directories(good);
  std::filesystem::create_directories(bad);
  // A small raw volume only in good/.
  std::vector<float> vox(16 * 16 * 16, 0.5f);
  std::ofstream(good + "/v.raw", std::ios::binary).write(reinterpret_cast<const char*>(vox.data()), vox.size() * 4);
  const std::string args = " -q --distributed --device cpu --dims 16x16x16 --dtype f32 -o " + d.file("out.pfm");
  auto r = run_mpi("-np 1 -wdir " + good + " " + render_bin() + " v.raw" + args + " : -np 2 -wdir " + bad + " " +
                   render_bin() + " v.raw" + args);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("rank 1: v.raw"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("rank 2: v.raw"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("rank 0:"), std::string::npos) << r.output;
  EXPECT_FALSE(file_exists(d.file("out.pfm")));
}

TEST(DistributedCli, ARankWithoutMemoryForABrickFailsTheRunClearly) {
  SKIP_WITHOUT_MPI();
  TempDir d;
  const std::string args = std::string(kVolume) + " -q --distributed --device cpu -o " + d.file("out.pfm");
  auto r = run_mpi("-np 2 " + render_bin() + " " + args + " : -np 1 " + render_bin() + " " + args + " --brick-memory 1K");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("rank 2: --brick-memory"), std::string::npos) << r.output;
  EXPECT_FALSE(file_exists(d.file("out.pfm")));
  // Too little memory overall for one copy of every brick.
  auto t = run_mpi("-np 2 " + render_bin() + " " + args + " --bricks 8 --brick-memory 100K");
  EXPECT_EQ(t.exit_code, 2) << t.output;
  EXPECT_NE(t.output.find("bricks"), std::string::npos) << t.output;
}

TEST(DistributedCli, BadOptionsAreRefused) {
  SKIP_WITHOUT_MPI();
  TempDir d;
  const std::string base = render_bin() + " " + kVolume + " -q --distributed --device cpu ";
  struct Case {
    std::string args, phrase;
  } cases[] = {
      {"-np 2 " + base + "--simulate-speed 1 -o " + d.file("a.pfm"), "--simulate-speed"},
      {"-np 2 " + base + "--simulate-speed 1,0 -o " + d.file("a.pfm"), "--simulate-speed"},
      {"-np 2 " + base + "--redundancy 3 -o " + d.file("a.pfm"), "redundancy"},
      {"-np 1 " + base + "--redundancy 0 -o " + d.file("a.pfm"), "--redundancy"},
      {"-np 1 " + base + "--camera-path zoom-orbit --frames 2 -o " + d.file("a.pfm"), "%d"},
      {"-np 1 " + base + "--camera-path /nonexistent.json -o " + d.file("a%d.pfm"), "/nonexistent.json"},
      {"-np 1 " + base + "--bricks 9973 -o " + d.file("a.pfm"), "--bricks"},  // a prime: bricks 1 voxel thin
  };
  for (const Case& c : cases) {
    auto r = run_mpi(c.args);
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.phrase), std::string::npos) << c.args << "\n" << r.output;
  }
  auto r = run_tool("render", std::string(kVolume) + " --bricks 8 -o " + d.file("b.pfm"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("only with --distributed"), std::string::npos) << r.output;
}

// Without mpirun the process is a single rank (MPI singleton): the same image as P = 1.
TEST(DistributedCli, RunsWithoutMpirunAsOneRank) {
  SKIP_WITHOUT_MPI();
  TempDir d;
  auto r = run_tool("render", std::string(kVolume) + " -q --distributed --device cpu --ert 1 --size 32x24 -o " + d.file("a.pfm"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  auto s = run_tool("render", std::string(kVolume) + " -q --device cpu --ert 1 --size 32x24 -o " + d.file("b.pfm"));
  ASSERT_EQ(s.exit_code, 0) << s.output;
  EXPECT_LT(compare_images(read_pfm(d.file("a.pfm")), read_pfm(d.file("b.pfm")), true).rmse, 1e-4);
}

}  // namespace
}  // namespace hpv
