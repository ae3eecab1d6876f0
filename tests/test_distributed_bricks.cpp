// The distributed renderer's bricks without MPI: partition, ownership, footprints, fragments
// and sort-last compositing against the single-process image.
#include <gtest/gtest.h>

#include <random>

#include "core/error.h"
#include "distributed/brick_gpu.h"
#include "distributed/brick_render.h"
#include "distributed/footprint.h"
#include "distributed/visibility_order.h"
#include "render/render.h"
#include "support/scenes.h"
#include "synthetic/synthetic.h"

namespace hpv {
namespace {

RenderOptions cpu_options(double ert = 1.0) {
  RenderOptions o;
  o.device = Device::Cpu;
  o.ert = ert;
  return o;
}

TEST(BrickGrid, FactorsTheCountIntoNearCubes) {
  Grid g;
  g.dims = {64, 64, 32};
  EXPECT_EQ(make_brick_grid(g, 1, 1).count, (std::array<int, 3>{1, 1, 1}));
  EXPECT_EQ(make_brick_grid(g, 8, 1).count, (std::array<int, 3>{2, 2, 2}));
  EXPECT_EQ(make_brick_grid(g, 32, 1).count, (std::array<int, 3>{4, 4, 2}));
  const BrickGrid prime = make_brick_grid(g, 7, 1);
  EXPECT_EQ(prime.brick_count(), 7);
  EXPECT_THROW(make_brick_grid(g, 0, 1), InputError);
  EXPECT_THROW(make_brick_grid(g, 64 * 64 * 32, 1), InputError);  // 1-voxel bricks
}

TEST(BrickGrid, OwnedVoxelsPartitionTheVolume) {
  Grid g;
  g.dims = {37, 23, 19};
  for (int n : {1, 6, 12, 27, 30}) {
    const BrickGrid bg = make_brick_grid(g, n, 2);
    std::vector<int> owner(g.voxel_count(), 0);
    for (int id = 0; id < bg.brick_count(); ++id) {
      const auto lo = bg.owned_lo(id), hi = bg.owned_hi(id);
      for (int a = 0; a < 3; ++a) EXPECT_LE(hi[a] - lo[a] - (g.dims[a] / bg.count[a]), 1);
      for (int k = lo[2]; k < hi[2]; ++k)
        for (int j = lo[1]; j < hi[1]; ++j)
          for (int i = lo[0]; i < hi[0]; ++i) ++owner[(std::size_t(k) * 23 + j) * 37 + i];
    }
    for (int c : owner) ASSERT_EQ(c, 1) << n << " bricks";
  }
}

// Random points, also just outside the box: exactly one brick owns each.
TEST(BrickGrid, EveryPositionHasExactlyOneOwner) {
  Grid g;
  g.dims = {30, 20, 10};
  g.spacing = {0.1, 0.2, 0.3};
  g.origin = {-1, 2, 0.5};
  const BrickGrid bg = make_brick_grid(g, 24, 1);
  std::vector<BrickOwnership<float>> own;
  for (int id = 0; id < bg.brick_count(); ++id) own.push_back(brick_ownership<float>(bg, id));
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.05, 1.05);
  const Vec3d lo = g.box_min(), e = g.extent();
  for (int t = 0; t < 20000; ++t) {
    Vec3f p(float(lo.x + u(rng) * e.x), float(lo.y + u(rng) * e.y), float(lo.z + u(rng) * e.z));
    if (t % 7 == 0) p.x = float(lo.x + (t % 30) * g.spacing.x);  // exactly on voxel faces
    int owners = 0;
    for (const auto& o : own) owners += o.owns(p);
    ASSERT_EQ(owners, 1) << p.x << " " << p.y << " " << p.z;
  }
}

// A job over the whole image finds samples only inside the brick's footprint.
TEST(BrickFootprint, CoversEveryPixelWithOwnedSamples) {
  AnyVolume v = make_synthetic("marschner-lobb?n=24");
  const Grid& g = grid_of(v);
  const BrickGrid bg = make_brick_grid(g, 8, 1);
  const TransferFunction tf = test::constant_tf(1, 1, 1, 0.05);
  for (const Camera& cam : test::comparison_cameras(g, 33, 27, true)) {
    for (int id = 0; id < bg.brick_count(); ++id) {
      const PixelRect fp = box_footprint(cam, bg.box_min(id), bg.box_max(id));
      const Fragment f = render_brick_cpu(extract_brick(v, bg, id), bg, mapping_of(v), tf, cam, cpu_options(),
                                          PixelRect{0, 0, cam.width, cam.height});
      for (int y = 0; y < cam.height; ++y)
        for (int x = 0; x < cam.width; ++x) {
          if (f.first[f.index(x, y)] < 0) continue;
          ASSERT_TRUE(x >= fp.x0 && x < fp.x1 && y >= fp.y0 && y < fp.y1) << "brick " << id << " pixel " << x << "," << y;
        }
    }
  }
}

// The tolerance of the issue: RMSE 1e-4. Bricks sample bit-identically (the brick sampler takes
// the whole volume's indices); only the over operator's association differs (about 1e-7).
void expect_matches_single_process(const AnyVolume& v, const TransferFunction& tf, const Camera& cam,
                                   const RenderOptions& o, int bricks) {
  const Image want = render_cpu(v, tf, cam, o);
  const Image got = render_bricks_local(v, tf, cam, o, bricks);
  const ImageError e = compare_images(want, got, true);
  const ImageError black = compare_images(want, Image(cam.width, cam.height), true);
  ASSERT_GT(black.max_abs, 0.05) << "the scene must not be empty";
  EXPECT_LT(e.rmse, 1e-4) << bricks << " bricks";
  EXPECT_LT(e.max_abs, 1e-4) << bricks << " bricks";
}

TEST(BrickCompositing, EqualsSingleProcessForAnyBrickCount) {
  AnyVolume v = make_synthetic("marschner-lobb?n=32");
  const TransferFunction tf = transfer_function_preset("band");
  const Grid& g = grid_of(v);
  for (const Camera& cam : test::comparison_cameras(g, 40, 32, true))
    for (int n : {1, 2, 7, 8, 12, 27, 64}) expect_matches_single_process(v, tf, cam, cpu_options(), n);
}

TEST(BrickCompositing, EqualsSingleProcessWithShadingReferenceAndBackground) {
  AnyVolume v = make_synthetic("marschner-lobb?n=24");
  const TransferFunction tf = transfer_function_preset("band");
  const Camera cam = orbit_camera(grid_of(v).box_min(), grid_of(v).box_max(), 35, 25, 0, 32, 24);
  RenderOptions o = cpu_options();
  o.shading = true;
  o.background = Vec3f(0.2f, 0.3f, 0.4f);
  for (int n : {8, 27}) expect_matches_single_process(v, tf, cam, o, n);
  o.reference = true;
  expect_matches_single_process(v, tf, cam, o, 12);
}

TEST(BrickCompositing, TinyAndHugeStepsAndUnevenSpacing) {
  Volume<float> vol = test::ramp_z_volume(20, 12, 30, Vec3d(0.5, 1.0, 0.25));
  AnyVolume v = vol;
  const TransferFunction tf = test::constant_tf(0.8, 0.4, 0.2, 0.2);
  const Camera cam = orbit_camera(grid_of(v).box_min(), grid_of(v).box_max(), 60, -20, 0, 24, 24);
  for (double step : {kMinStep * 8, 0.37, 3.0, 40.0}) {
    RenderOptions o = cpu_options();
    o.step = step;
    for (int n : {6, 24}) expect_matches_single_process(v, tf, cam, o, n);
  }
}

// With early termination each brick stops at its own opacity: the distributed pixel then has
// at most (1 - ert) of the colour the single ray skipped (colours <= 1 here), never more.
TEST(BrickCompositing, EarlyTerminationDiffersAtMostByTheRemainder) {
  AnyVolume v = make_synthetic("marschner-lobb?n=32");
  const TransferFunction tf = test::constant_tf(1, 1, 1, 0.3);
  const Camera cam = orbit_camera(grid_of(v).box_min(), grid_of(v).box_max(), 20, 10, 0, 32, 32);
  const RenderOptions o = cpu_options(0.99);
  const ImageError e = compare_images(render_cpu(v, tf, cam, o), render_bricks_local(v, tf, cam, o, 27), true);
  EXPECT_LE(e.max_abs, 0.01 + 1e-5);
  EXPECT_GT(e.max_abs, 0);  // the bound is exercised: some rays did terminate early
}

TEST(BrickCompositing, ConstantVolumeAndSingleVoxelThickBricksStayExact) {
  AnyVolume v = test::constant_volume(8, 8, 8, Vec3d(1, 1, 1), 0.5f);
  const TransferFunction tf = test::constant_tf(0.3, 0.6, 0.9, 0.1);
  const Camera cam = orbit_camera(grid_of(v).box_min(), grid_of(v).box_max(), 10, 45, 0, 16, 16);
  for (int n : {1, 64}) expect_matches_single_process(v, tf, cam, cpu_options(), n);
}

TEST(Fragments, SerializationRoundTripsAndRejectsTruncation) {
  Fragment f(5, PixelRect{2, 3, 6, 5});
  for (std::size_t i = 0; i < f.rgba.size(); ++i) f.rgba[i] = float(i) * 0.25f;
  for (std::size_t i = 0; i < f.first.size(); ++i) f.first[i] = std::int32_t(i) - 2;
  std::vector<char> bytes;
  append_fragment(f, &bytes);
  append_fragment(crop(f, PixelRect{0, 4, 4, 10}), &bytes);
  const std::vector<Fragment> back = read_fragments(bytes.data(), bytes.size());
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].rect, f.rect);
  EXPECT_EQ(back[0].rgba, f.rgba);
  EXPECT_EQ(back[0].first, f.first);
  EXPECT_EQ(back[1].rect, (PixelRect{2, 4, 4, 5}));
  EXPECT_EQ(back[1].first[0], f.first[f.index(2, 4)]);
  EXPECT_THROW(read_fragments(bytes.data(), bytes.size() - 3), Error);
}

}  // namespace
}  // namespace hpv

namespace hpv {
namespace {

// The CUDA twin: the same fragments as render_brick_cpu, the same owned segments exactly (the
// kernel is compiled without FMA contraction) and colours within 1e-5 (CUDA's and glibc's
// expm1/log1p differ in the last bits), for every voxel type and the reference path.
TEST(GpuBricks, FragmentsMatchTheCpuTwin) {
  std::string why;
  if (!gpu_available(&why)) GTEST_SKIP() << "no GPU: " << why;
  for (const char* spec : {"marschner-lobb?n=40", "shepp-logan?n=48"}) {
    AnyVolume v = make_synthetic(spec);
    const TransferFunction tf = transfer_function_preset("band");
    const Camera cam = orbit_camera(grid_of(v).box_min(), grid_of(v).box_max(), 30, 20, 0, 64, 48);
    for (bool reference : {false, true})
      for (bool shading : {false, true}) {
        RenderOptions o = cpu_options();
        o.reference = reference;
        o.shading = shading;
        const BrickGrid bg = make_brick_grid(grid_of(v), 12, ghost_for(o));
        std::map<int, AnyBrick> held;
        for (int id = 0; id < bg.brick_count(); ++id) held.emplace(id, extract_brick(v, bg, id));
        GpuBrickRenderer gpu(held, mapping_of(v), tf, o, 0);
        for (int id = 0; id < bg.brick_count(); ++id) {
          const PixelRect fp = box_footprint(cam, bg.box_min(id), bg.box_max(id));
          const Fragment c = render_brick_cpu(held.at(id), bg, mapping_of(v), tf, cam, o, fp);
          const Fragment g = gpu.render(id, bg, cam, fp);
          ASSERT_EQ(c.first, g.first) << spec << " brick " << id;
          double worst = 0;
          for (std::size_t i = 0; i < c.rgba.size(); ++i) worst = std::max(worst, double(std::abs(c.rgba[i] - g.rgba[i])));
          EXPECT_LT(worst, 1e-5) << spec << " brick " << id << " reference " << reference << " shading " << shading;
        }
      }
  }
}

}  // namespace
}  // namespace hpv

namespace hpv {
namespace {

// The proof of visibility_order.h, checked per pixel: wherever two bricks' rays own segments,
// the brick earlier in the order owns the earlier segments. Perspective and orthographic
// cameras, the eye inside the volume and on brick boundaries, grazing views.
TEST(BrickVisibility, AgreesWithEveryRaysFirstSegments) {
  AnyVolume v = make_synthetic("marschner-lobb?n=24");
  const Grid& g = grid_of(v);
  const TransferFunction tf = test::constant_tf(1, 1, 1, 0.05);
  std::vector<Camera> cams = test::comparison_cameras(g, 29, 23, true);
  Camera on_boundary = cams.back();
  on_boundary.eye = (g.box_min() + g.box_max()) * 0.5;  // a brick corner of the 2x2x2 and 4x4x4 grids
  on_boundary.center = on_boundary.eye + Vec3d(0.3, 0.2, -0.1);
  cams.push_back(on_boundary);
  for (int n : {8, 27, 12, 64}) {
    const BrickGrid bg = make_brick_grid(g, n, 1);
    for (const Camera& cam : cams) {
      const std::vector<int> order = brick_visibility_order(bg, cam);
      std::vector<Fragment> frags;
      for (int id = 0; id < bg.brick_count(); ++id)
        frags.push_back(render_brick_cpu(extract_brick(v, bg, id), bg, mapping_of(v), tf, cam, cpu_options(),
                                         PixelRect{0, 0, cam.width, cam.height}));
      for (int y = 0; y < cam.height; ++y)
        for (int x = 0; x < cam.width; ++x) {
          std::vector<std::pair<int, int>> seen;  // (order, first)
          for (const Fragment& f : frags)
            if (f.first[f.index(x, y)] >= 0) seen.push_back({order[f.brick], f.first[f.index(x, y)]});
          std::sort(seen.begin(), seen.end());
          for (std::size_t k = 1; k < seen.size(); ++k)
            ASSERT_LT(seen[k - 1].second, seen[k].second) << n << " bricks, pixel " << x << "," << y;
        }
    }
  }
}

}  // namespace
}  // namespace hpv

namespace hpv {
namespace {

TEST(Fragments, CoveredRectIsTheBoundingBoxOfOpacity) {
  Fragment f(0, PixelRect{10, 20, 30, 40});
  EXPECT_TRUE(covered_rect(f).empty());
  f.rgba[f.index(12, 25) * 4 + 3] = 0.5f;
  f.rgba[f.index(27, 22) * 4 + 3] = 1e-30f;
  EXPECT_EQ(covered_rect(f), (PixelRect{12, 22, 28, 26}));
}

}  // namespace
}  // namespace hpv

namespace hpv {
namespace {

TEST(BrickFootprint, BehindTheCameraIsEmptyAndStraddlingIsWhole) {
  Camera cam;
  cam.eye = Vec3d(0, -4, 0);
  cam.center = Vec3d(0, 0, 0);
  cam.width = 40;
  cam.height = 30;
  EXPECT_TRUE(box_footprint(cam, Vec3d(-1, -9, -1), Vec3d(1, -5, 1)).empty());
  EXPECT_EQ(box_footprint(cam, Vec3d(-1, -5, -1), Vec3d(1, -3, 1)), (PixelRect{0, 0, 40, 30}));
  const PixelRect in_front = box_footprint(cam, Vec3d(-0.1, -0.1, -0.1), Vec3d(0.1, 0.1, 0.1));
  EXPECT_FALSE(in_front.empty());
  EXPECT_LT(in_front.area(), 40 * 30 / 4);
}

}  // namespace
}  // namespace hpv
