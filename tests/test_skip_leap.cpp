// Leaping through homogeneous regions: exact for leapgen --range 0 (constant regions give
// constant colour and opacity), and it must actually leap.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <variant>
#include <cstdio>

#include "io/volume_io.h"
#include "leap/leap_volume.h"
#include "render/render.h"
#include "support/run_tool.h"
#include "support/scenes.h"

namespace hpv {
namespace {

TransferFunction soft_tf() {
  // Background transparent; every material visible, so leaps cross non-empty regions too.
  TransferFunction tf;
  tf.points = {{0, 0, 0, 0, 0}, {0.1, 0.2, 0.3, 0.8, 0.02}, {0.3, 0.3, 0.8, 0.4, 0.05},
               {0.6, 0.9, 0.5, 0.2, 0.1}, {1, 1, 1, 1, 0.3}};
  return tf;
}


void expect_leap_matches_plain(const AnyVolume& vol, bool shading, double ert, const char* what) {
  LeapParams lp;  // --range 0
  LeapVolume lv = build_leap_volume(vol, lp);
  TransferFunction tf = soft_tf();
  std::uint64_t leaps = 0;
  for (const Camera& cam : test::comparison_cameras(grid_of(vol), 48, 40, true)) {
    RenderOptions o;
    o.device = Device::Cpu;
    o.shading = shading;
    o.ert = ert;
    RenderStats s_none, s_leap;
    Image none = render_cpu(vol, tf, cam, o, &s_none);
    o.skip = Skip::Leap;
    Image leap = render_leap_cpu(lv, tf, cam, o, &s_leap);
    ImageError e = compare_images(none, leap, true);
    EXPECT_LE(e.rmse, 1e-3) << what;
    EXPECT_LE(e.max_abs, 2e-2) << what;
    leaps += s_leap.leaps;
  }
  EXPECT_GT(leaps, 0u) << what << ": no leap was taken";
}

TEST(SkipLeap, RangeZeroEqualsPlainOnSheppLogan) {
  AnyVolume vol = load_volume("synthetic:shepp-logan?n=64");
  expect_leap_matches_plain(vol, false, 1.0, "shepp-logan");
  expect_leap_matches_plain(vol, true, 0.99, "shepp-logan shaded");
}

TEST(SkipLeap, RangeZeroEqualsPlainOnRealVolume) {
  // nucleon: 41^3 u8 whose zero background forms exactly constant regions (bucky has none).
  const std::string path = test::shared_data("volumes/nucleon.nrrd");
  if (!test::file_exists(path)) GTEST_SKIP() << "shared data missing: " << path;
  expect_leap_matches_plain(load_volume(path), false, 1.0, "nucleon");
}

// A leap volume without leap voxels (noise leaves no region wide enough) goes to the plain path:
// the same image as the leap integrator (which could not leap either) and as the source volume.
TEST(SkipLeap, NoLeapVoxelsRenderOnThePlainPath) {
  AnyVolume vol = load_volume("synthetic:shepp-logan?n=40&noise=0.05");
  LeapVolume lv = build_leap_volume(vol, LeapParams{});
  ASSERT_FALSE(has_leap_voxels(lv)) << "the scene must have no leap voxel";
  const Grid& g = grid_of(vol);
  Camera cam = orbit_camera(g.box_min(), g.box_max(), 30, 20, 0, 40, 36);
  RenderOptions o;
  o.device = Device::Cpu;
  o.skip = Skip::Leap;
  RenderStats s_leap, s_int;
  Image fallback = render_leap(lv, soft_tf(), cam, o, &s_leap);
  EXPECT_EQ(s_leap.skip, "leap (no leap voxels: plain path)");
  Image integrator = render_leap_cpu(lv, soft_tf(), cam, o, &s_int);
  EXPECT_EQ(s_int.leaps, 0u);
  ImageError e = compare_images(integrator, fallback, true);
  EXPECT_LE(e.rmse, 1e-6);
  EXPECT_LE(e.max_abs, 1e-5);
  o.skip = Skip::None;
  EXPECT_LE(compare_images(render_cpu(vol, soft_tf(), cam, o), fallback, true).rmse, 1e-3);  // 15-bit quantization
}

// The decoded density volume gives every leap voxel its region's value: for --range 0 the
// quantized source itself (to half a quantization step), for a range r within r of the source's
// value range (the region's mean lies inside its values' range), and no leap bit remains.
TEST(SkipLeap, DecodedVolumeHoldsEachRegionsValue) {
  for (double range : {0.0, 0.1}) {
    const AnyVolume vol = load_volume(range == 0 ? "synthetic:shepp-logan?n=48" : "synthetic:shepp-logan?n=48&noise=0.01");
    LeapParams lp;
    lp.range = range;
    const LeapVolume lv = build_leap_volume(vol, lp);
    ASSERT_GT(leap_voxel_fraction(lv), 0.3) << "the phantom has large regions";
    const Volume<std::uint16_t> d = density_volume(lv);
    const auto& src = std::get<Volume<float>>(vol);
    const double span = lv.max_value - lv.min_value;
    double worst = 0;
    std::size_t leap_bits = 0;
    for (std::size_t i = 0; i < d.data.size(); ++i) {
      leap_bits += (d.data[i] & kLeapBit) != 0;
      worst = std::max(worst, std::fabs(double(d.data[i]) * d.value_scale + d.value_offset - double(src.data[i])));
    }
    EXPECT_EQ(leap_bits, 0u);
    EXPECT_LE(worst, range * span + 0.5 * lv.quant_scale + 1e-9) << "range " << range;
  }
}

// Few leap voxels: leaping saves less than the integrator costs, so render_leap (auto) renders
// the decoded volume on the plain path, which gives the integrator's image (exact regions at
// --range 0); --leap always forces the integrator.
TEST(SkipLeap, FewLeapVoxelsTakeTheDecodedPlainPath) {
  Volume<float> v;
  v.grid.dims = {40, 40, 40};
  v.data.resize(v.grid.voxel_count());
  std::uint32_t h = 12345;
  for (float& x : v.data) {
    h = h * 1664525u + 1013904223u;
    x = float(h >> 8) / float(1u << 24);  // noise: no homogeneous region
  }
  for (int k = 14; k < 28; ++k)
    for (int j = 14; j < 28; ++j)
      for (int i = 14; i < 28; ++i) v.data[(std::size_t(k) * 40 + j) * 40 + i] = 0.45f;  // one 14^3 block
  finalize_volume(v, "noise with a block");
  const LeapVolume lv = build_leap_volume(AnyVolume(v), LeapParams{});
  const double f = leap_voxel_fraction(lv);
  ASSERT_GT(f, 0.0);
  ASSERT_LT(f, leap_min_fraction(false)) << "the scene must have few leap voxels";
  const Camera cam = orbit_camera(v.grid.box_min(), v.grid.box_max(), 30, 20, 0, 48, 40);
  RenderOptions o;
  o.device = Device::Cpu;
  o.skip = Skip::Leap;
  RenderStats s_auto, s_always;
  const Image plain = render_leap(lv, soft_tf(), cam, o, &s_auto);
  EXPECT_NE(s_auto.skip.find("plain path"), std::string::npos) << s_auto.skip;
  EXPECT_EQ(s_auto.leaps, 0u);
  o.leap = LeapPolicy::Always;
  const Image integrator = render_leap(lv, soft_tf(), cam, o, &s_always);
  EXPECT_EQ(s_always.skip, "leap");
  EXPECT_GT(s_always.leaps, 0u);
  const ImageError e = compare_images(integrator, plain, true);
  EXPECT_LE(e.rmse, 1e-4);
  EXPECT_LE(e.max_abs, 2e-3);
}

// A volume whose border region is a constant above the minimum: rays entering the box must meet
// guard voxels before the leap voxels (leapgen's default), or they would not know the value.
TEST(SkipLeap, ConstantBorderNeedsBoxFaceGuards) {
  Volume<float> v;
  v.grid.dims = {36, 36, 36};
  v.data.assign(v.grid.voxel_count(), 0.6f);
  for (int k = 0; k < 36; ++k)
    for (int j = 0; j < 36; ++j)
      for (int i = 0; i < 36; ++i) {
        const double r = std::sqrt((i - 17.5) * (i - 17.5) + (j - 17.5) * (j - 17.5) + (k - 17.5) * (k - 17.5));
        if (r < 9) v.data[(std::size_t(k) * 36 + j) * 36 + i] = float(r / 9.0);  // 0 at the centre
      }
  finalize_volume(v, "constant border");
  const AnyVolume vol(v);
  const Grid& g = grid_of(vol);
  RenderOptions o;
  o.device = Device::Cpu;
  o.ert = 1.0;
  std::vector<Camera> cams = {orbit_camera(g.box_min(), g.box_max(), 30, 20, 0, 40, 40),
                              orbit_camera(g.box_min(), g.box_max(), 0, 0, 0, 40, 40)};
  for (bool faces : {true, false}) {
    LeapParams lp;
    lp.guard_box_faces = faces;
    const LeapVolume lv = build_leap_volume(vol, lp);
    double worst = 0;
    for (const Camera& cam : cams) {
      o.skip = Skip::None;
      Image none = render_cpu(vol, soft_tf(), cam, o);
      o.skip = Skip::Leap;
      Image leap = render_leap_cpu(lv, soft_tf(), cam, o);
      worst = std::max(worst, compare_images(none, leap, true).rmse);
    }
    if (faces) EXPECT_LE(worst, 1e-3) << "with guards at the box faces (the default)";
    else std::printf("[ info     ] without guards at the box faces: worst RMSE %.3g\n", worst);
  }
  EXPECT_TRUE(LeapParams{}.guard_box_faces);
}

// Larger steps than the guards were designed for: the ray may step over the guard band, and
// must still find the region's value (by substitution or the look-ahead) instead of garbage.
TEST(SkipLeap, LargeStepsStayCorrect) {
  AnyVolume vol = load_volume("synthetic:shepp-logan?n=48");
  LeapVolume lv = build_leap_volume(vol, LeapParams{});
  const Grid& g = grid_of(vol);
  Camera cam = orbit_camera(g.box_min(), g.box_max(), 20, 10, 0, 40, 40);
  for (double step : {2.0, 4.0}) {
    RenderOptions o;
    o.device = Device::Cpu;
    o.step = step;
    o.ert = 1.0;
    Image none = render_cpu(vol, soft_tf(), cam, o);
    o.skip = Skip::Leap;
    Image leap = render_leap_cpu(lv, soft_tf(), cam, o);
    EXPECT_LE(compare_images(none, leap, true).rmse, 3e-3) << step;
  }
}

TEST(SkipLeap, LeapFileWithOtherSkipRefused) {
  test::TempDir d;
  auto gen = test::run_tool("leapgen", "synthetic:sphere?n=16 -q -o " + d.file("l.h5"));
  ASSERT_EQ(gen.exit_code, 0) << gen.output;
  auto r = test::run_tool("render", d.file("l.h5") + " --skip none -q -o " + d.file("x.pfm"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("leap volume"), std::string::npos) << r.output;
  r = test::run_tool("render", d.file("l.h5") + " -q --size 16x16 -o " + d.file("y.pfm") + " --stats " + d.file("s.json"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  r = test::run_tool("render", "synthetic:sphere?n=16 --skip leap -q --size 16x16 -o " + d.file("z.pfm"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
}

}  // namespace
}  // namespace hpv
