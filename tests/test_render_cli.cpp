// The render tool as users run it: exit codes, messages, no partial artifacts.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "io/image_io.h"
#include "support/run_tool.h"

namespace hpv {
namespace {

using test::file_exists;
using test::run_tool;
using test::TempDir;

TEST(RenderCli, HelpAndVersionExitZero) {
  auto h = run_tool("render", "--help");
  EXPECT_EQ(h.exit_code, 0) << h.output;
  EXPECT_NE(h.output.find("--step"), std::string::npos);
  auto v = run_tool("render", "--version");
  EXPECT_EQ(v.exit_code, 0) << v.output;
  EXPECT_NE(v.output.find("features:"), std::string::npos);
}

TEST(RenderCli, DefaultSceneWritesImageAndStats) {
  TempDir d;
  auto r = run_tool("render", "-q --size 40x30 -o " + d.file("a.pfm") + " --stats " + d.file("s.json"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  Image img = read_pfm(d.file("a.pfm"));
  EXPECT_EQ(img.width, 40);
  EXPECT_EQ(img.height, 30);
  std::ifstream in(d.file("s.json"));
  nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_EQ(s["rays"], 1200);
  EXPECT_GT(s["samples"].get<double>(), 0);
  EXPECT_GT(s["peak_rss_bytes"].get<double>(), 0);
  EXPECT_TRUE(s["seconds"].contains("render"));
}

TEST(RenderCli, BadInputExitsTwoWithMessage) {
  TempDir d;
  const std::string out = d.file("x.pfm");
  struct Case {
    std::string args, phrase;
  } cases[] = {
      {"/nonexistent/volume.h5 -o " + out, "/nonexistent/volume.h5"},
      {"--step 0 -o " + out, "--step"},
      {"--step nan -o " + out, "--step"},
      {"--ert 2 -o " + out, "--ert"},
      {"--size 0x10 -o " + out, "--size"},
      {"--size banana -o " + out, "--size"},
      {"--orbit 1 -o " + out, "--orbit"},
      {"--device gpu -o " + out, "--device"},
      {"--tf-preset nope -o " + out, "tf-preset"},
      {"--tf /nonexistent.json -o " + out, "/nonexistent.json"},
      {"-o " + d.file("x.bmp"), "unsupported image format"},
      {"synthetic:nope -o " + out, "synthetic:nope"},
      {"--no-such-flag", "no-such-flag"},
  };
  for (const Case& c : cases) {
    auto r = run_tool("render", "-q " + c.args);
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.phrase), std::string::npos) << c.args << "\n" << r.output;
    EXPECT_EQ(r.output.find("terminate"), std::string::npos) << "crashed: " << c.args;
  }
  EXPECT_FALSE(file_exists(out)) << "a failed run must leave no output file";
}

TEST(RenderCli, DegenerateCameraFileRefused) {
  TempDir d;
  {
    std::ofstream c(d.file("cam.json"));
    c << R"({"eye": [0,0,5], "center": [0,0,0], "up": [0,0,1], "width": 8, "height": 8})";
  }
  auto r = run_tool("render", "-q --camera " + d.file("cam.json") + " -o " + d.file("x.pfm"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("parallel"), std::string::npos) << r.output;
  {
    std::ofstream c(d.file("bad.json"));
    c << "{ this is not json";
  }
  r = run_tool("render", "-q --camera " + d.file("bad.json") + " -o " + d.file("x.pfm"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("not valid JSON"), std::string::npos) << r.output;
}

TEST(RenderCli, CudaRequestWithoutGpuIsClear) {
  auto v = run_tool("render", "--version");
  if (v.output.find("cuda") != std::string::npos) GTEST_SKIP() << "CUDA build: covered by Gpu* tests";
  TempDir d;
  auto r = run_tool("render", "-q --device cuda --size 8x8 -o " + d.file("x.pfm"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("CUDA"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace hpv
