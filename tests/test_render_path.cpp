// render --path PATH.json --frame K/N: one frame of a camera path per call, as the render-path
// pipeline of Makefile.jobs runs it (one cluster task per frame).
#include <gtest/gtest.h>

#include <fstream>

#include "core/camera.h"
#include "core/camera_path.h"
#include "io/image_io.h"
#include "support/run_tool.h"

namespace hpv {
namespace {

using test::file_exists;
using test::run_tool;
using test::TempDir;

const char* kVolume = "synthetic:marschner-lobb?n=32";

// A lookat path over t in [2, 6] (not [0, 1], so that the time mapping is visible): the eye
// moves linearly from (0, -4, 0) to (4, -4, 0); centre, up and field of view stay fixed.
const char* kPath = R"({"mode": "lookat", "width": 40, "height": 30,
  "keyframes": [{"t": 2, "eye": [0, -4, 0], "center": [0, 0, 0]},
                {"t": 6, "eye": [4, -4, 0], "center": [0, 0, 0]}]})";

void write_file(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
}

Image render_to_pfm(const TempDir& d, const std::string& camera_args, const std::string& name) {
  auto r = run_tool("render", std::string("-q ") + kVolume + " " + camera_args + " -o " + d.file(name));
  EXPECT_EQ(r.exit_code, 0) << camera_args << "\n" << r.output;
  return file_exists(d.file(name)) ? read_pfm(d.file(name)) : Image();
}

bool same_pixels(const Image& a, const Image& b) {
  return a.width == b.width && a.height == b.height && a.rgba == b.rgba;
}

TEST(RenderPath, FrameKOfNIsTheCameraAtItsTime) {
  TempDir d;
  write_file(d.file("path.json"), kPath);
  // Frame 2 of 5 lies at t = 2 + (2-1)(6-2)/(5-1) = 3, a quarter of the way: eye (1, -4, 0).
  write_file(d.file("cam.json"), R"({"eye": [1, -4, 0], "center": [0, 0, 0], "up": [0, 0, 1],
                                     "fovy_deg": 30, "width": 40, "height": 30})");
  Image frame = render_to_pfm(d, "--path " + d.file("path.json") + " --frame 2/5", "f2.pfm");
  Image by_hand = render_to_pfm(d, "--camera " + d.file("cam.json"), "cam.pfm");
  ASSERT_EQ(frame.width, 40);
  ASSERT_EQ(frame.height, 30);
  EXPECT_TRUE(same_pixels(frame, by_hand)) << "frame 2/5 is not the camera at t = 3";
}

TEST(RenderPath, FramesMatchCameraPathSample) {
  TempDir d;
  write_file(d.file("path.json"), kPath);
  const int n = 4;
  const std::vector<Camera> cams = CameraPath::parse(kPath, "path").sample(n);
  Image previous;
  for (int k = 1; k <= n; ++k) {
    write_file(d.file("cam.json"), camera_to_json(cams[k - 1]));
    const std::string kn = std::to_string(k) + "/" + std::to_string(n);
    Image frame = render_to_pfm(d, "--path " + d.file("path.json") + " --frame " + kn, "f.pfm");
    Image sampled = render_to_pfm(d, "--camera " + d.file("cam.json"), "s.pfm");
    EXPECT_TRUE(same_pixels(frame, sampled)) << "frame " << kn;
    // The frames really move: consecutive ones differ.
    if (k > 1) {
      EXPECT_FALSE(same_pixels(frame, previous)) << "frame " << kn << " equals frame " << k - 1;
    }
    previous = frame;
  }
  // N = 1: the path's first keyframe.
  write_file(d.file("cam.json"), camera_to_json(cams.front()));
  EXPECT_TRUE(same_pixels(render_to_pfm(d, "--path " + d.file("path.json") + " --frame 1/1", "one.pfm"),
                          render_to_pfm(d, "--camera " + d.file("cam.json"), "first.pfm")));
}

TEST(RenderPath, SizeOverridesThePathsSize) {
  TempDir d;
  write_file(d.file("path.json"), kPath);
  Image img = render_to_pfm(d, "--path " + d.file("path.json") + " --frame 3/3 --size 12x8", "s.pfm");
  EXPECT_EQ(img.width, 12);
  EXPECT_EQ(img.height, 8);
}

TEST(RenderPath, BadFrameOrPathExitsTwoWithMessage) {
  TempDir d;
  write_file(d.file("path.json"), kPath);
  const std::string path = " --path " + d.file("path.json");
  const std::string out = d.file("x.pfm");
  struct Case {
    std::string args, phrase;
  } cases[] = {
      {path + " --frame 0/3", "--frame"},
      {path + " --frame 4/3", "--frame"},
      {path + " --frame 1/0", "--frame"},
      {path + " --frame -1/3", "--frame"},
      {path + " --frame 3", "--frame"},
      {path + " --frame a/b", "--frame"},
      {path + " --frame 1.5/3", "--frame"},
      {path, "--path needs --frame"},
      {" --frame 1/2", "--frame needs --path"},
      {path + " --frame 1/2 --orbit 30,20", "--path excludes"},
      {" --path /nonexistent/path.json --frame 1/2", "/nonexistent/path.json"},
  };
  for (const Case& c : cases) {
    auto r = run_tool("render", std::string("-q ") + kVolume + c.args + " -o " + out);
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.phrase), std::string::npos) << c.args << "\n" << r.output;
  }
  EXPECT_FALSE(file_exists(out)) << "a failed run must leave no output file";
}

}  // namespace
}  // namespace hpv
