// Macrocell empty-space skipping is exact: the skipped samples would all have been transparent,
// and the others sit on the same lattice, so the image equals the plain one.
#include <gtest/gtest.h>

#include "io/volume_io.h"
#include "render/macrocell.h"
#include "render/render.h"
#include "support/run_tool.h"
#include "support/scenes.h"

namespace hpv {
namespace {

// A TF transparent below 0.25 of the range: Shepp-Logan's background and soft tissue vanish.
TransferFunction window_tf() {
  TransferFunction tf;
  tf.points = {{0, 0, 0, 0, 0}, {0.25, 0.2, 0.3, 0.8, 0}, {0.5, 0.9, 0.5, 0.2, 0.15}, {1, 1, 1, 1, 0.6}};
  return tf;
}


void expect_equal_to_plain(const AnyVolume& vol, const TransferFunction& tf, bool shading, double ert,
                           const char* what) {
  const Grid& g = grid_of(vol);
  for (const Camera& cam : test::comparison_cameras(g, 48, 40, false)) {
    RenderOptions o;
    o.device = Device::Cpu;
    o.shading = shading;
    o.ert = ert;
    RenderStats s_none, s_mc;
    Image none = render_cpu(vol, tf, cam, o, &s_none);
    o.skip = Skip::Macrocell;
    Image mc = render_cpu(vol, tf, cam, o, &s_mc);
    ImageError e = compare_images(none, mc, true);
    EXPECT_LE(e.rmse, 1e-6) << what;
    EXPECT_LE(e.max_abs, 1e-5) << what;
    EXPECT_LE(s_mc.samples, s_none.samples) << what;
  }
}

TEST(SkipMacrocell, EqualsPlainOnSheppLogan) {
  AnyVolume vol = load_volume("synthetic:shepp-logan?n=64");
  expect_equal_to_plain(vol, window_tf(), false, 1.0, "shepp-logan");
  expect_equal_to_plain(vol, window_tf(), true, 0.99, "shepp-logan shaded ert");
}

TEST(SkipMacrocell, EqualsPlainOnRealVolume) {
  const std::string path = test::shared_data("volumes/bucky_32x32x32_uint8.raw");
  if (!test::file_exists(path)) GTEST_SKIP() << "shared data missing: " << path;
  ReaderOptions ro;
  ro.dims = {32, 32, 32};
  ro.dtype = "u8";
  AnyVolume vol = load_volume(path, ro);
  expect_equal_to_plain(vol, window_tf(), false, 1.0, "bucky");
}

TEST(SkipMacrocell, SkipsSamplesInEmptySpace) {
  AnyVolume vol = load_volume("synthetic:shepp-logan?n=64");
  const Grid& g = grid_of(vol);
  Camera cam = orbit_camera(g.box_min(), g.box_max(), 30, 20, 0, 64, 64);
  RenderOptions o;
  o.device = Device::Cpu;
  RenderStats s_none, s_mc;
  render_cpu(vol, window_tf(), cam, o, &s_none);
  o.skip = Skip::Macrocell;
  render_cpu(vol, window_tf(), cam, o, &s_mc);
  EXPECT_GT(s_mc.transparent_bricks, 0.2);
  EXPECT_LT(double(s_mc.samples), 0.8 * double(s_none.samples));
}

// A TF that leaves no brick transparent: the plain path runs instead (same image, same samples).
TEST(SkipMacrocell, NoTransparentBrickTakesThePlainPath) {
  AnyVolume vol = load_volume("synthetic:shepp-logan?n=48");
  const Grid& g = grid_of(vol);
  Camera cam = orbit_camera(g.box_min(), g.box_max(), 30, 20, 0, 48, 40);
  TransferFunction tf;
  tf.points = {{0, 0.2, 0.2, 0.2, 0.01}, {1, 1, 1, 1, 0.2}};  // alpha > 0 everywhere
  RenderOptions o;
  o.device = Device::Cpu;
  RenderStats s_none, s_mc;
  Image none = render_cpu(vol, tf, cam, o, &s_none);
  o.skip = Skip::Macrocell;
  Image mc = render_cpu(vol, tf, cam, o, &s_mc);
  EXPECT_EQ(s_mc.transparent_bricks, 0.0);
  EXPECT_EQ(s_mc.skip, kMacrocellPlainNote);
  EXPECT_EQ(s_mc.samples, s_none.samples);
  EXPECT_EQ(compare_images(none, mc, true).max_abs, 0.0);
}

// A brick is transparent only where the TF is zero over the brick's whole reachable range.
TEST(SkipMacrocell, ClassificationIsConservative) {
  Volume<float> v;
  v.grid.dims = {16, 8, 8};
  v.data.assign(v.grid.voxel_count(), 0.f);
  v.data[(std::size_t(4) * 8 + 4) * 16 + 8] = 1.f;  // one bright voxel at i = 8: bricks 0 and 1 both reach it
  finalize_volume(v, "test");
  TransferFunction tf;
  tf.points = {{0, 0, 0, 0, 0}, {0.999, 1, 1, 1, 0}, {1, 1, 1, 1, 1}};
  MacrocellGrid g = build_macrocells(v, 8);
  ASSERT_EQ(g.bx, 2);
  classify_macrocells(g, tf, tf.make_lut(kTFLutSize), 1.0, 0.0);
  EXPECT_EQ(g.opaque[0], 1) << "brick 0's apron holds voxel 8";
  EXPECT_EQ(g.opaque[1], 1);
  v.data.assign(v.grid.voxel_count(), 0.f);
  v.data[(std::size_t(4) * 8 + 4) * 16 + 12] = 1.f;  // i = 12: only brick 1
  v.data[0] = 0.5f;
  finalize_volume(v, "test");
  g = build_macrocells(v, 8);
  classify_macrocells(g, tf, tf.make_lut(kTFLutSize), 1.0, 0.0);
  EXPECT_EQ(g.opaque[0], 0);
  EXPECT_EQ(g.opaque[1], 1);
}

}  // namespace
}  // namespace hpv
