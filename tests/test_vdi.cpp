// Volumetric depth images (thesis Sec. 5.1): binary16 storage, supersegment generation, rendering
// from the generating and from new views, files and the command line. GPU tests (VdiGpu.*) skip
// visibly when this build or machine has no GPU.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <algorithm>
#include <optional>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "core/error.h"
#include "io/image_io.h"
#include "io/volume_io.h"
#include "render/render.h"
#include "support/run_tool.h"
#include "support/scenes.h"
#include "support/scoped_env.h"
#include "vdi/half.h"
#include "vdi/vdi.h"
#include "vdi/vdi_io.h"
#include "vdi/vdi_march.h"
#include "vdi/vdi_splat.h"

namespace hpv {
namespace {

// ------------------------------------------------------------------ helpers

RenderOptions cpu_options(double ert = 0.99, bool shading = false) {
  RenderOptions o;
  o.device = Device::Cpu;
  o.ert = ert;
  o.shading = shading;
  return o;
}

VdiOptions vdi_options(double gamma, std::optional<int> k = std::nullopt) {
  VdiOptions v;
  v.gamma = gamma;
  v.max_supersegments = k;
  return v;
}

double rmse(const Image& a, const Image& b) { return compare_images(a, b, true).rmse; }

// Orbit camera az degrees further round the volume than `az0`.
Camera orbit(const Grid& g, double az, double el, int w, int h) {
  return orbit_camera(g.box_min(), g.box_max(), az, el, 0, w, h);
}

// The benchmark scenes, small: Marschner-Lobb with the default TF and Shepp-Logan with a soft
// window (bench/vdi_bench.py's): the skull faint, the inner ellipsoids semi-transparent.
struct Scene {
  std::string name;
  AnyVolume vol;
  TransferFunction tf;
};

TransferFunction window_tf() {
  TransferFunction tf;
  tf.points = {{0, 0, 0, 0, 0},          {0.15, 0.2, 0.3, 0.8, 0},   {0.22, 0.3, 0.5, 0.9, 0.03},
               {0.32, 0.95, 0.6, 0.2, 0.15}, {0.5, 0.9, 0.8, 0.6, 0.06}, {1, 1, 1, 1, 0.04}};
  return tf;
}

std::vector<Scene> bench_scenes(int n) {
  std::vector<Scene> s;
  s.push_back({"marschner-lobb", load_volume("synthetic:marschner-lobb?n=" + std::to_string(n)),
               transfer_function_preset("default")});
  s.push_back({"shepp-logan", load_volume("synthetic:shepp-logan?n=" + std::to_string(n)), window_tf()});
  return s;
}

bool same_segments(const Vdi& a, const Vdi& b) {
  if (a.counts != b.counts || a.offsets != b.offsets || a.segments.size() != b.segments.size()) return false;
  return a.segments.empty() ||
         std::memcmp(a.segments.data(), b.segments.data(), a.segments.size() * sizeof(Supersegment)) == 0;
}

// ------------------------------------------------------------------ binary16

bool half_is_nan(std::uint16_t h) { return (h & 0x7c00u) == 0x7c00u && (h & 0x3ffu) != 0; }

TEST(VdiHalf, EveryHalfRoundTrips) {
  for (std::uint32_t h = 0; h <= 0xffffu; ++h) {
    const float f = half_to_float(std::uint16_t(h));
    if (half_is_nan(std::uint16_t(h))) {
      EXPECT_TRUE(std::isnan(f)) << h;
      EXPECT_TRUE(half_is_nan(float_to_half(f))) << h;
    } else {
      ASSERT_EQ(float_to_half(f), h) << "half " << h << " -> " << f;
    }
  }
  EXPECT_EQ(half_to_float(0x3c00), 1.0f);
  EXPECT_EQ(half_to_float(0x7bff), 65504.0f);
  EXPECT_EQ(half_to_float(0x0001), std::ldexp(1.0f, -24));
  EXPECT_EQ(half_to_float(0xc000), -2.0f);
}

TEST(VdiHalf, RoundsToNearestEven) {
  EXPECT_EQ(float_to_half(1.0f + std::ldexp(1.0f, -11)), 0x3c00);      // tie: down to even
  EXPECT_EQ(float_to_half(1.0f + 3 * std::ldexp(1.0f, -11)), 0x3c02);  // tie: up to even
  EXPECT_EQ(float_to_half(65519.99f), 0x7bff);
  EXPECT_EQ(float_to_half(65520.0f), 0x7c00);  // the tie above the largest finite half
  EXPECT_EQ(float_to_half(std::ldexp(1.0f, -25)), 0x0000);
  EXPECT_EQ(float_to_half(std::ldexp(1.0f, -25) * 1.0001f), 0x0001);
  EXPECT_EQ(float_to_half(std::ldexp(3.0f, -25)), 0x0002);  // 1.5 subnormal units: tie to even 2
  EXPECT_EQ(float_to_half(-0.0f), 0x8000);
  EXPECT_EQ(float_to_half(std::numeric_limits<float>::infinity()), 0x7c00);
  EXPECT_TRUE(half_is_nan(float_to_half(std::numeric_limits<float>::quiet_NaN())));
  // Against a brute-force nearest neighbour among all finite halves, over a sweep of floats.
  std::vector<float> halves;
  for (std::uint32_t h = 0; h < 0x7c00u; ++h) halves.push_back(half_to_float(std::uint16_t(h)));
  std::mt19937 rng(7);
  std::uniform_int_distribution<std::uint32_t> bits(0, 0x477fe000u);  // up to the largest half
  for (int trial = 0; trial < 200000; ++trial) {
    std::uint32_t x = bits(rng);
    float f;
    std::memcpy(&f, &x, sizeof f);
    auto it = std::lower_bound(halves.begin(), halves.end(), f);
    std::size_t hi = std::size_t(it - halves.begin()), lo = hi ? hi - 1 : 0;
    if (hi >= halves.size()) hi = halves.size() - 1;
    double dlo = std::fabs(double(f) - halves[lo]), dhi = std::fabs(double(halves[hi]) - f);
    std::size_t want = dlo < dhi ? lo : (dhi < dlo ? hi : (lo % 2 == 0 ? lo : hi));
    if (halves[hi] == f) want = hi;
    ASSERT_EQ(float_to_half(f), std::uint16_t(want)) << "float bits " << x;
    ASSERT_EQ(float_to_half(-f), std::uint16_t(want | 0x8000u)) << "float bits " << x;
  }
}

TEST(VdiHalf, PositiveOpacityNeverRoundsToZero) {
  EXPECT_EQ(opacity_to_half(1e-12f), 1);
  EXPECT_EQ(opacity_to_half(0.0f), 0);
  EXPECT_EQ(opacity_to_half(1.0f), 0x3c00);
}

// ------------------------------------------------------------------ parameters

TEST(VdiGenerate, RefusesBadParameters) {
  EXPECT_THROW(validate_vdi_options(vdi_options(-0.1)), InputError);
  EXPECT_THROW(validate_vdi_options(vdi_options(std::nan(""))), InputError);
  EXPECT_THROW(validate_vdi_options(vdi_options(0.5, 0)), InputError);
  EXPECT_THROW(validate_vdi_options(vdi_options(0.5, -3)), InputError);
  EXPECT_NO_THROW(validate_vdi_options(vdi_options(0.0, 1)));
  AnyVolume vol = load_volume("synthetic:marschner-lobb?n=16");
  Camera cam = orbit(grid_of(vol), 30, 20, 8, 8);
  EXPECT_THROW(generate_vdi_cpu(vol, transfer_function_preset("default"), cam, cpu_options(), vdi_options(-1)),
               InputError);
  RenderOptions ref = cpu_options();
  ref.reference = true;
  EXPECT_THROW(generate_vdi_cpu(vol, transfer_function_preset("default"), cam, ref, vdi_options(0.5)), InputError);
}

// ------------------------------------------------------------------ generation

// The generator marches the plain integrator's rays: its by-product image is the raycast, bit
// for bit, and skipping transparent macrocells changes nothing.
TEST(VdiGenerate, RaysAreThePlainIntegrators) {
  for (const Scene& s : bench_scenes(48)) {
    const Camera cam = orbit(grid_of(s.vol), 30, 20, 40, 36);
    for (bool shading : {false, true}) {
      const RenderOptions o = cpu_options(0.99, shading);
      Image direct;
      const Vdi plain = generate_vdi_cpu(s.vol, s.tf, cam, o, vdi_options(0.5), nullptr, &direct);
      const Image ray = render_cpu(s.vol, s.tf, cam, o);
      EXPECT_EQ(compare_images(direct, ray, true).max_abs, 0.0) << s.name;
      RenderOptions mo = o;
      mo.skip = Skip::Macrocell;
      VdiStats st;
      const Vdi mc = generate_vdi_cpu(s.vol, s.tf, cam, mo, vdi_options(0.5), &st);
      EXPECT_TRUE(same_segments(plain, mc)) << s.name << ": macrocell skipping changed the VDI";
      EXPECT_NO_THROW(validate_vdi(plain, s.name));
    }
  }
}

// At the generating camera, the VDI image equals the raycast for every gamma (compositing is
// associative), with and without early termination and shading.
TEST(VdiRender, GeneratingViewEqualsRaycast) {
  for (const Scene& s : bench_scenes(48)) {
    const Grid& g = grid_of(s.vol);
    Camera ortho = orbit(g, -50, 35, 36, 40);
    ortho.projection = Projection::Orthographic;
    for (const Camera& cam : {orbit(g, 30, 20, 40, 36), ortho}) {
      for (double ert : {0.99, 0.9, 1.0}) {
        for (bool shading : {false, true}) {
          const RenderOptions o = cpu_options(ert, shading);
          const Image ray = render_cpu(s.vol, s.tf, cam, o);
          for (double gamma : {0.0, 0.15, 0.5, 1.0, 1.5}) {
            const Vdi vdi = generate_vdi_cpu(s.vol, s.tf, cam, o, vdi_options(gamma));
            const double e = rmse(render_vdi_cpu(vdi, cam, o), ray);
            EXPECT_LE(e, 1e-4) << s.name << " gamma " << gamma << " ert " << ert << " shading " << shading;
          }
        }
      }
    }
  }
}

TEST(VdiGenerate, SmallerGammaNeverGivesFewerSupersegments) {
  for (const Scene& s : bench_scenes(48)) {
    const Camera cam = orbit(grid_of(s.vol), 30, 20, 48, 48);
    std::size_t prev = 0;
    for (double gamma : {1.5, 1.0, 0.5, 0.15, 0.05, 0.0}) {
      const Vdi vdi = generate_vdi_cpu(s.vol, s.tf, cam, cpu_options(), vdi_options(gamma));
      EXPECT_GE(vdi.segments.size(), prev) << s.name << " gamma " << gamma;
      prev = vdi.segments.size();
    }
    EXPECT_GT(prev, 0u);
  }
}

// The cheap exponential Gamma is decided with stays within its stated absolute error on every
// float exponent class, including -inf and the underflow range.
TEST(VdiGenerate, FastExponentialKeepsItsErrorBound) {
  double worst = 0;
  for (double x = -130; x <= 0; x += 1.0 / 4096) {
    const double e = std::fabs(double(exp_nonpositive_fast(float(x))) - std::exp(double(float(x))));
    worst = std::max(worst, e);
  }
  EXPECT_LE(worst, double(kFastExpError) / 5) << "the bound keeps a margin over the measured error";
  EXPECT_EQ(exp_nonpositive_fast(-std::numeric_limits<float>::infinity()), 0.f);
  EXPECT_EQ(exp_nonpositive_fast(0.f), 1.0000036f);
}

// The cheap Gamma test must decide exactly as the exact one, also where the difference sits at
// gamma (the fallback zone): random states and, for each, gammas at the exact difference and a
// few ulps around it.
TEST(VdiGenerate, FastGammaDecidesAsTheExactRule) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  SupersegmentParams sp;
  std::size_t checked = 0, disagreements = 0;
  for (int trial = 0; trial < 200000; ++trial) {
    SupersegmentBuilder<float> b(sp, 1.f / (0.1f + 4 * u(rng)));
    b.mu = std::pow(10.f, -3.f + 6.f * u(rng));
    b.trans = u(rng);
    const float filled = 1.f - b.trans;
    b.c = Vec3f(filled * u(rng), filled * u(rng), filled * 2 * u(rng));
    const Vec3f col(u(rng), 2 * u(rng), u(rng));
    const float alpha = trial % 50 == 0 ? 1.f : std::pow(u(rng), 1.f + 6 * u(rng));
    const float log_keep = alpha >= 1.f ? -std::numeric_limits<float>::infinity() : std::log1p(-alpha);
    const float exact = b.difference(col, -std::expm1(b.mu * b.inv_ref * log_keep));
    for (float g : {0.f, 0.15f, 0.5f, 1.f, 1.5f, exact, std::nextafter(exact, 0.f), std::nextafter(exact, 9.f),
                    exact * (1 + 3e-5f), exact * (1 - 3e-5f)}) {
      b.gamma = g;
      disagreements += b.splits(col, log_keep) != b.splits_exact(col, log_keep);
      ++checked;
    }
  }
  EXPECT_EQ(disagreements, 0u) << "of " << checked << " decisions";
}

// Smaller gamma: more homogeneous supersegments, so less error when the view moves. Measured at a
// 30 degree rotation against a raycast from the new view, at 128^2 for 64^3 volumes (at 64^2 the
// lists are so coarse laterally that resampling dominates and gamma hardly matters).
TEST(VdiRender, SmallerGammaGivesLowerErrorAt30Degrees) {
  std::vector<Scene> scenes = bench_scenes(64);
  const std::string head = test::shared_data("volumes/headsq_64x64x93_int16le.raw.gz");
  if (test::file_exists(head)) {
    ReaderOptions ro;
    ro.dims = {64, 64, 93};
    ro.dtype = "i16";
    ro.spacing = Vec3d(3.2, 3.2, 1.5);
    scenes.push_back({"ct-head", load_volume(head, ro), transfer_function_preset("ct-bone")});
  }
  for (const Scene& s : scenes) {
    const Grid& g = grid_of(s.vol);
    const Camera gen = orbit(g, 30, 20, 128, 128), moved = orbit(g, 60, 20, 128, 128);
    const RenderOptions o = cpu_options();
    const Image truth = render_cpu(s.vol, s.tf, moved, o);
    double prev = 1e9;
    std::vector<double> errs;
    for (double gamma : {1.5, 1.0, 0.5, 0.15}) {
      const Vdi vdi = generate_vdi_cpu(s.vol, s.tf, gen, o, vdi_options(gamma));
      const double e = rmse(render_vdi_cpu(vdi, moved, o), truth);
      errs.push_back(e);
      EXPECT_LE(e, prev * 1.001) << s.name << " gamma " << gamma;
      prev = e;
    }
    EXPECT_LT(errs.back(), 0.95 * errs.front()) << s.name << ": gamma 0.15 should clearly beat 1.5";
    EXPECT_LT(errs.back(), 0.05) << s.name;
  }
}

TEST(VdiGenerate, MaxSupersegmentsCapsListsAndKeepsTheComposite) {
  for (const Scene& s : bench_scenes(48)) {
    const Camera cam = orbit(grid_of(s.vol), 30, 20, 40, 40);
    const RenderOptions o = cpu_options();
    const Image ray = render_cpu(s.vol, s.tf, cam, o);
    const Vdi full = generate_vdi_cpu(s.vol, s.tf, cam, o, vdi_options(0.0));
    ASSERT_GT(full.longest_list(), 3u);
    for (int k : {1, 2, 3}) {
      const Vdi capped = generate_vdi_cpu(s.vol, s.tf, cam, o, vdi_options(0.0, k));
      EXPECT_EQ(capped.longest_list(), std::uint32_t(k)) << s.name;
      EXPECT_EQ(capped.nonempty_lists(), full.nonempty_lists()) << s.name;
      EXPECT_LE(rmse(render_vdi_cpu(capped, cam, o), ray), 1e-4) << s.name << " K " << k;
      // The merged tail spans to the end of the list.
      for (std::size_t p = 0; p < capped.pixels(); ++p) {
        if (capped.counts[p] == 0) continue;
        EXPECT_EQ(capped.segments[capped.offsets[p] + capped.counts[p] - 1].t_back,
                  full.segments[full.offsets[p] + full.counts[p] - 1].t_back);
      }
    }
  }
}

// ------------------------------------------------------------------ new views

// A constant box seen by an orthographic camera along -z whose image covers exactly the box's
// xy extent: each list is one supersegment spanning the box's depth. From any new view the
// frustums tile the box, so the opacity must be 1 - (1 - alpha)^(L / l) with the chord L of the
// new ray through the box, and the colour c times that. Exercises the length correction, the cell
// walk and (from below) the reversed lists. Both renderers (march and splat).
TEST(VdiRender, ConstantBoxMatchesTheAnalyticChord) {
  const Vec3d spacing(1.0, 1.25, 0.75);
  const Volume<float> box = test::constant_volume(32, 24, 16, spacing, 0.5f);
  const AnyVolume vol = box;
  const Grid& g = box.grid;
  const double alpha = 0.2, l = g.reference_length();
  const TransferFunction tf = test::constant_tf(0.9, 0.5, 0.2, alpha);
  Camera gen = test::ortho_z_camera(g, 64, 60, true);
  gen.ortho_height = g.extent().y;  // the whole box, not just its interior
  ASSERT_NEAR(double(gen.width) / gen.height, g.extent().x / g.extent().y, 1e-12);
  RenderOptions o = cpu_options(1.0);
  for (double gamma : {0.15, 1.0}) {
    const Vdi vdi = generate_vdi_cpu(vol, tf, gen, o, vdi_options(gamma));
    ASSERT_EQ(vdi.nonempty_lists(), vdi.pixels());
    for (auto ae : {std::pair{35.0, 40.0}, {-120.0, 25.0}, {70.0, -50.0}, {10.0, 80.0}}) {
      const Camera cam = orbit(g, ae.first, ae.second, 48, 40);
      for (VdiMethod method : {VdiMethod::March, VdiMethod::Splat}) {
      const Image img = render_vdi(vdi, cam, o, nullptr, method);
      const RayGen<double> rg = make_raygen<double>(cam);
      double worst = 0;
      int hit = 0;
      for (int y = 0; y < cam.height; ++y)
        for (int x = 0; x < cam.width; ++x) {
          Vec3d ro, rd;
          rg.ray(x, y, &ro, &rd);
          double t0 = 0, t1 = 0, L = 0;
          if (intersect_box(ro, rd, g.box_min(), g.box_max(), &t0, &t1)) L = t1 - t0;
          hit += L > 0;
          const double a = 1 - std::pow(1 - alpha, L / l);
          const float* px = img.pixel(x, y);
          worst = std::max({worst, std::fabs(px[3] - a), std::fabs(px[0] - 0.9 * a), std::fabs(px[2] - 0.2 * a)});
        }
      EXPECT_GT(hit, cam.width * cam.height / 4);
      EXPECT_LE(worst, 2e-4) << "view " << ae.first << "," << ae.second << " gamma " << gamma << " "
                             << vdi_method_name(method);
      }
    }
  }
}

// A ball of constant density through a perspective generating camera: the frustums' planar caps
// only approximate the curved surface and the lists' lateral resolution limits the rest, so the
// error at a 20 degree rotation must shrink about linearly as the generating resolution grows
// (measured: 0.0168, 0.0087, 0.0041 at 48^2, 96^2, 192^2). Catches any systematic error of the
// perspective cell walk, which would not go away with resolution.
TEST(VdiRender, PerspectiveViewsConvergeWithResolution) {
  const AnyVolume vol = load_volume("synthetic:sphere?n=64");
  const Grid& g = grid_of(vol);
  TransferFunction tf;  // a ball of radius 0.6: value 1 - |p| > 0.4, i.e. x > 0.654 over the range
  tf.points = {{0, 1, 1, 1, 0}, {0.64, 1, 1, 1, 0}, {0.66, 0.9, 0.6, 0.3, 0.1}, {1, 0.9, 0.6, 0.3, 0.1}};
  const RenderOptions o = cpu_options(1.0);
  const Camera moved = orbit(g, 50, 20, 96, 96);
  const Image truth = render_cpu(vol, tf, moved, o);
  std::vector<double> errs;
  for (int res : {48, 96, 192}) {
    const Vdi vdi = generate_vdi_cpu(vol, tf, orbit(g, 30, 20, res, res), o, vdi_options(0.05));
    errs.push_back(rmse(render_vdi_cpu(vdi, moved, o), truth));
  }
  EXPECT_LT(errs[1], 0.65 * errs[0]);
  EXPECT_LT(errs[2], 0.65 * errs[1]);
  EXPECT_LT(errs[2], 0.006);
}

// Two layers of different colours, the VDI made from above: seen from below, the lists must be
// composited in reverse, giving the bottom layer's colour in front. gamma 0.05 splits at both
// samples of the interface (at 0.15 the fainter one merges into the next layer's supersegment,
// whose colour is then a little off when seen from behind: the criterion compares premultiplied
// values, so faint samples merge easily).
TEST(VdiRender, ListsSeenFromBehindAreReversed) {
  Volume<float> v;
  v.grid.dims = {24, 24, 24};
  v.data.resize(v.grid.voxel_count());
  for (int k = 0; k < 24; ++k)
    for (int p = 0; p < 24 * 24; ++p) v.data[std::size_t(k) * 576 + p] = k < 12 ? 0.f : 1.f;
  finalize_volume(v, "layers");
  const AnyVolume vol = v;
  TransferFunction tf;
  tf.points = {{0, 0.1, 0.2, 1.0, 0.4}, {1, 1.0, 0.2, 0.1, 0.4}};  // bottom blue, top red
  const Camera top = test::ortho_z_camera(v.grid, 32, 32, true), below = test::ortho_z_camera(v.grid, 32, 32, false);
  const RenderOptions o = cpu_options(1.0);
  const Vdi vdi = generate_vdi_cpu(vol, tf, top, o, vdi_options(0.05));
  EXPECT_GE(vdi.longest_list(), 2u);
  const Image from_top = render_cpu(vol, tf, top, o), from_below = render_cpu(vol, tf, below, o);
  ASSERT_GT(rmse(from_top, from_below), 0.1) << "the test must tell the two orders apart";
  EXPECT_LE(rmse(render_vdi_cpu(vdi, below, o), from_below), 0.01);
  // And obliquely from below, against a raycast from there.
  const Camera oblique = orbit(v.grid, 20, -60, 32, 32);
  Camera gen = orbit(v.grid, 20, 60, 48, 48);
  const Vdi vdi2 = generate_vdi_cpu(vol, tf, gen, o, vdi_options(0.05));
  const Image truth = render_cpu(vol, tf, oblique, o);
  EXPECT_LE(rmse(render_vdi_cpu(vdi2, oblique, o), truth), 0.03);
}

// A generating camera inside the volume: rays start at the eye; the VDI still reproduces the
// raycast there, and renders from other views (inside or outside) without trouble.
TEST(VdiRender, CameraInsideTheVolume) {
  const AnyVolume vol = load_volume("synthetic:marschner-lobb?n=48");
  const Grid& g = grid_of(vol);
  const TransferFunction tf = transfer_function_preset("default");
  Camera inside;
  inside.eye = (g.box_min() + g.box_max()) * 0.5 + Vec3d(0.1, -0.2, 0.05) * length(g.extent());
  inside.center = inside.eye + Vec3d(0.3, 1, 0.2);
  inside.fovy_deg = 70;
  inside.width = 40;
  inside.height = 32;
  const RenderOptions o = cpu_options();
  const Vdi vdi = generate_vdi_cpu(vol, tf, inside, o, vdi_options(0.5));
  EXPECT_GT(vdi.segments.size(), 0u);
  EXPECT_LE(rmse(render_vdi_cpu(vdi, inside, o), render_cpu(vol, tf, inside, o)), 1e-4);
  Camera turned = inside;
  turned.center = inside.eye + Vec3d(-0.5, 1, -0.1);
  EXPECT_LE(rmse(render_vdi_splat_cpu(vdi, inside, o), render_cpu(vol, tf, inside, o)), 1e-4);
  for (const Camera& cam : {turned, orbit(g, 0, 10, 40, 32)}) {
    const Image img = render_vdi_cpu(vdi, cam, o);
    for (float x : img.rgba) ASSERT_TRUE(std::isfinite(x) && x >= 0 && x <= 1.0001f);
    // The splat's footprints of frustums around the new eye fall back to the whole screen.
    const ImageError e = compare_images(render_vdi_splat_cpu(vdi, cam, o), img, true);
    EXPECT_LE(e.rmse, 1e-5);
    EXPECT_LE(e.max_abs, 1e-3);
  }
}

// ------------------------------------------------------------------ skipping (VdiSkip)

// The march of every pixel of `cam` through `vdi`, as render_vdi_cpu runs it, but with the
// skipping pyramid on or off (off: every cell the ray crosses is visited, the brute force).
Image march_image(const Vdi& vdi, const Camera& cam, const RenderOptions& o, bool skip, VdiRayStats* st) {
  const std::vector<float> sigma = vdi_extinction(vdi);
  const VdiSkipPyramid pyramid = vdi_skip_pyramid(vdi);
  VdiView<MarchReal> view;
  const std::vector<VdiCellHead> heads = vdi_cell_heads(vdi);
  view.heads = heads.data();
  view.segs = vdi.segments.data();
  view.sigma = sigma.data();
  if (skip) view.skip = skip_view(pyramid);
  view.gen = make_raygen<MarchReal>(vdi.camera);
  const RayGen<MarchReal> rg = make_raygen<MarchReal>(cam);
  const RayParams p = vdi_ray_params(vdi, o);
  Image img(cam.width, cam.height);
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      Vec3<MarchReal> ro, rd;
      rg.ray(x, y, &ro, &rd);
      const Vec4<MarchReal> c = march_vdi_ray<MarchReal>(view, ro, rd, p, st);
      float* px = img.pixel(x, y);
      px[0] = float(c.x);
      px[1] = float(c.y);
      px[2] = float(c.z);
      px[3] = float(c.w);
    }
  return img;
}

// Each pixel's head holds where its list starts, how long it is, and its smallest front and
// largest back depth (an empty list: +inf, -inf, which no depth range reaches).
TEST(VdiSkip, HeadsHoldEachListsRange) {
  const AnyVolume vol = load_volume("synthetic:shepp-logan?n=48");
  const Vdi vdi = generate_vdi_cpu(vol, window_tf(), orbit(grid_of(vol), 30, 20, 61, 47), cpu_options(), vdi_options(0.5));
  const std::vector<VdiCellHead> heads = vdi_cell_heads(vdi);
  ASSERT_EQ(heads.size(), vdi.pixels());
  std::size_t empty = 0;
  for (std::size_t i = 0; i < heads.size(); ++i) {
    ASSERT_EQ(heads[i].first, vdi.offsets[i]);
    ASSERT_EQ(heads[i].count, vdi.counts[i]);
    if (vdi.counts[i] == 0) {
      ++empty;
      EXPECT_FALSE(heads[i].front <= heads[i].back);
      continue;
    }
    EXPECT_EQ(heads[i].front, vdi.segments[vdi.offsets[i]].t_front);  // lists are sorted
    EXPECT_EQ(heads[i].back, vdi.segments[vdi.offsets[i] + vdi.counts[i] - 1].t_back);
  }
  EXPECT_GT(empty, 0u);  // the corners miss the volume
  EXPECT_LT(empty, heads.size());
}

// Each level's range is the smallest front and largest back depth over its block's lists, and
// its bins those its supersegments reach, blocks cut at the edges of a grid that is no multiple
// of 8 or 64; empty blocks are empty. The 64 bins span the VDI's depths.
TEST(VdiSkip, PyramidHoldsEachBlocksDepthRange) {
  const AnyVolume vol = load_volume("synthetic:shepp-logan?n=48");
  const Grid& g = grid_of(vol);
  const Vdi vdi = generate_vdi_cpu(vol, window_tf(), orbit(g, 30, 20, 150, 77), cpu_options(), vdi_options(0.5));
  const VdiSkipPyramid p = vdi_skip_pyramid(vdi);
  const VdiSkip sk = skip_view(p);
  float first = HUGE_VALF, last = -HUGE_VALF;
  for (const Supersegment& sg : vdi.segments) {
    first = std::min(first, sg.t_front);
    last = std::max(last, sg.t_back);
  }
  EXPECT_EQ(sk.bin(first), 0);
  EXPECT_EQ(sk.bin(last), 63);
  EXPECT_EQ(sk.bin(first + (32.5 / 64) * (double(last) - first)), 32);
  std::size_t empty_blocks = 0, gapped_blocks = 0;
  for (int l = 0; l < kVdiSkipLevels; ++l) {
    const int b = 1 << (l * kVdiBlockShift);
    ASSERT_EQ(p.blocks_x[l], (150 + b - 1) / b);
    ASSERT_EQ(p.blocks_y[l], (77 + b - 1) / b);
    ASSERT_EQ(p.level[l].size(), std::size_t(p.blocks_x[l]) * std::size_t(p.blocks_y[l]));
    for (int by = 0; by < p.blocks_y[l]; ++by)
      for (int bx = 0; bx < p.blocks_x[l]; ++bx) {
        float front = HUGE_VALF, back = -HUGE_VALF;
        std::uint64_t bins = 0;
        for (int y = by * b; y < std::min((by + 1) * b, 77); ++y)
          for (int x = bx * b; x < std::min((bx + 1) * b, 150); ++x) {
            const std::size_t i = std::size_t(y) * 150 + std::size_t(x);
            for (std::uint32_t k = 0; k < vdi.counts[i]; ++k) {
              const Supersegment& sg = vdi.segments[vdi.offsets[i] + k];
              front = std::min(front, sg.t_front);
              back = std::max(back, sg.t_back);
              for (int bin = sk.bin(sg.t_front); bin <= sk.bin(sg.t_back); ++bin) bins |= std::uint64_t(1) << bin;
            }
          }
        const VdiDepthRange r = p.level[l][std::size_t(by) * std::size_t(p.blocks_x[l]) + std::size_t(bx)];
        EXPECT_EQ(r.front, front) << "level " << l << " block " << bx << "," << by;
        EXPECT_EQ(r.back, back) << "level " << l << " block " << bx << "," << by;
        EXPECT_EQ(r.bins, bins) << "level " << l << " block " << bx << "," << by;
        EXPECT_EQ(r.empty(), front == HUGE_VALF);
        empty_blocks += r.empty();
        // Bins left out between the first and the last: a gap the march skips.
        if (!r.empty() && r.bins != sk.bins_between(r.front, r.back)) ++gapped_blocks;
        // The view addresses the same block from any of its pixels.
        const VdiDepthRange v = skip_view(p).at(l, std::min(bx * b + b - 1, 149), by * b);
        EXPECT_EQ(v.front, r.front);
      }
  }
  EXPECT_GT(empty_blocks, 0u) << "the scene must have empty blocks";
  EXPECT_GT(gapped_blocks, 0u) << "the scene must have lists with gaps";
}

// The views both VDI renderers are checked from: for each benchmark scene (volumes of n^3), a
// perspective and an orthographic generating camera (gw x gh) and a VDI at gamma, then new views
// (nw x nh) at the generating view, small and large rotations, from behind and from below, and
// orthographic; each with and without early termination (ert 0.99 and 1).
template <class Check>
void for_each_rotation(int n, int gw, int gh, int nw, int nh, double gamma, Check check) {
  for (const Scene& s : bench_scenes(n)) {
    const Grid& g = grid_of(s.vol);
    Camera ortho_gen = orbit(g, 30, 20, gw, gh);
    ortho_gen.projection = Projection::Orthographic;
    for (const Camera& gen : {orbit(g, 30, 20, gw, gh), ortho_gen}) {
      const Vdi vdi = generate_vdi_cpu(s.vol, s.tf, gen, cpu_options(), vdi_options(gamma));
      Camera ortho_new = orbit(g, 120, 25, nw, nh);
      ortho_new.projection = Projection::Orthographic;
      for (const Camera& cam : {gen, orbit(g, 35, 20, nw, nh), orbit(g, 75, 20, nw, nh), orbit(g, 120, 20, nw, nh),
                                orbit(g, 210, 20, nw, nh), orbit(g, 30, -70, nw, nh), ortho_new})
        for (double ert : {0.99, 1.0}) check(s, vdi, gen, cam, ert);
    }
  }
}

// Skipping changes no pixel: the march with the pyramid (render_vdi_cpu) gives the brute-force
// march's image bit for bit, composites the same pieces and takes no more steps, on scenes with
// empty regions and lists that end early (ert), at rotations 0-180 degrees, from below, for
// perspective and orthographic VDIs and new views, with and without early termination.
TEST(VdiSkip, SameImageAsVisitingEveryCell) {
  for_each_rotation(48, 100, 76, 60, 50, 1.0, [](const Scene& s, const Vdi& vdi, const Camera& gen, const Camera& cam,
                                                double ert) {
    const RenderOptions o = cpu_options(ert);
    VdiRayStats all;
    VdiRenderStats skipped;
    const Image ref = march_image(vdi, cam, o, false, &all);
    const Image img = render_vdi_cpu(vdi, cam, o, &skipped);
    const std::string what = s.name + (gen.projection == Projection::Orthographic ? " ortho" : " persp") + " eye " +
                             std::to_string(cam.eye.x) + "," + std::to_string(cam.eye.y) + " ert " + std::to_string(ert);
    EXPECT_EQ(compare_images(img, ref, true).max_abs, 0.0) << what;
    EXPECT_EQ(skipped.composited, all.composited) << what;
    EXPECT_LE(skipped.cells, all.cells) << what;
    EXPECT_LE(skipped.steps, all.steps) << what;
  });
}

// The 90-degree case of the march checks: Marschner-Lobb 96^3, its VDI from orbit 30/20 at
// 128^2 (gamma 1), and the new view at orbit 120/20.
struct NinetyDegrees {
  AnyVolume vol = load_volume("synthetic:marschner-lobb?n=96");
  RenderOptions o = cpu_options(0.99);
  Vdi vdi = generate_vdi_cpu(vol, transfer_function_preset("default"), orbit(grid_of(vol), 30, 20, 128, 128), o,
                             vdi_options(1.0));
  Camera cam = orbit(grid_of(vol), 120, 20, 128, 128);
};

// The work skipping saves where it is meant to: at 90 degrees many cells a ray crosses are
// empty or hold lists away from the ray's depth (Marschner-Lobb 96^3, 128^2, the VDI of
// VdiMarch.NinetyDegreeRotationMatchesTheSplat). The list heads alone keep the march from
// searching most lists it crosses (measured: 45 % of the steps search one), and the pyramid
// leaps over a third of the steps (measured: 66 % taken).
TEST(VdiSkip, NinetyDegreesTakesAFractionOfTheSteps) {
  const NinetyDegrees c;
  const RenderOptions& o = c.o;
  const Vdi& vdi = c.vdi;
  const Camera& cam = c.cam;
  VdiRayStats all;
  VdiRenderStats skipped;
  const Image ref = march_image(vdi, cam, o, false, &all);
  EXPECT_EQ(compare_images(render_vdi_cpu(vdi, cam, o, &skipped), ref, true).max_abs, 0.0);
  EXPECT_EQ(skipped.composited, all.composited);
  EXPECT_LT(double(all.cells), 0.55 * double(all.steps));
  EXPECT_LT(double(skipped.steps), 0.75 * double(all.steps));
  EXPECT_LE(skipped.cells, all.cells);
}

// Edge cases: a VDI without a single supersegment renders the background in a few leaps per
// ray; a VDI of one pixel (one list, one cell) renders as without skipping from any side.
TEST(VdiSkip, EmptyAndOnePixelVdis) {
  const AnyVolume vol = load_volume("synthetic:marschner-lobb?n=32");
  const Grid& g = grid_of(vol);
  RenderOptions o = cpu_options();
  o.background = Vec3f(0.25f, 0.5f, 0.75f);
  Vdi empty;
  empty.camera = orbit(g, 30, 20, 130, 70);
  empty.box_min = g.box_min();
  empty.box_max = g.box_max();
  empty.offsets.assign(empty.pixels(), 0);
  empty.counts.assign(empty.pixels(), 0);
  const Camera cam = orbit(g, 100, 20, 40, 30);
  VdiRenderStats st;
  const Image img = render_vdi_cpu(empty, cam, o, &st);
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      const float* px = img.pixel(x, y);
      ASSERT_EQ(px[0], 0.25f);
      ASSERT_EQ(px[1], 0.5f);
      ASSERT_EQ(px[2], 0.75f);
      ASSERT_EQ(px[3], 0.f);
    }
  EXPECT_EQ(st.cells, 0u);
  // 130 x 70 pixels are 3 x 2 blocks of 64: each ray leaps over at most 4 of them.
  EXPECT_LE(st.steps, 4 * st.rays);

  const Vdi one = generate_vdi_cpu(vol, transfer_function_preset("default"), orbit(g, 30, 20, 1, 1), cpu_options(),
                                   vdi_options(0.2));
  ASSERT_GE(one.longest_list(), 1u);
  for (const Camera& c : {orbit(g, 30, 20, 24, 20), orbit(g, 80, 20, 24, 20), orbit(g, 200, -40, 24, 20)}) {
    VdiRayStats all;
    VdiRenderStats skipped;
    const Image ref = march_image(one, c, o, false, &all);
    EXPECT_EQ(compare_images(render_vdi_cpu(one, c, o, &skipped), ref, true).max_abs, 0.0);
    EXPECT_EQ(skipped.composited, all.composited);
    EXPECT_GT(all.composited, 0u);
  }
}

// ------------------------------------------------------------------ splatting

// The splat renderer computes the march's function by another route (per frustum instead of per
// ray): the images must agree up to rounding, from the generating view, small and large
// rotations, from behind and from below, for perspective and orthographic VDIs and new views, with
// and without early termination. Both run their geometry in double (MarchReal, SplatReal).
TEST(VdiSplat, MatchesTheMarch) {
  for_each_rotation(40, 44, 40, 40, 36, 0.5, [](const Scene& s, const Vdi& vdi, const Camera&, const Camera& cam,
                                               double ert) {
    const RenderOptions o = cpu_options(ert);
    VdiRenderStats ss;
    const Image march = render_vdi_cpu(vdi, cam, o), splat = render_vdi_splat_cpu(vdi, cam, o, &ss);
    const ImageError e = compare_images(splat, march, true);
    EXPECT_LE(e.rmse, 1e-5) << s.name << " ert " << ert << " eye " << cam.eye.x << "," << cam.eye.y;
    // Without termination the two integrate the same pieces: they differ in the last bits of
    // the lengths only. With it, a ray whose opacity lands within rounding of ert stops a
    // piece earlier in one of them, changing that pixel by up to its remaining transmittance
    // 1 - ert (Marschner-Lobb 128^3 at 512^2: 4.1e-3 in one pixel at ert 0.99, 4.1e-6 at ert 1).
    const double bound = ert < 1.0 ? 1e-3 : 2e-5;
    EXPECT_LE(e.max_abs, bound) << s.name << " ert " << ert << " eye " << cam.eye.x << "," << cam.eye.y;
    EXPECT_EQ(ss.method, "splat");
    EXPECT_GT(ss.fragments, 0u);
    if (ert == 1.0) {
      EXPECT_EQ(ss.composited, ss.fragments);  // no termination: every fragment composited
    }
  });
}

// Images wider than the CPU splat's 16-bit columns: splat is a clear error, auto marches.
TEST(VdiSplat, TooWideForTheCpuSplatIsRefusedAndAutoMarches) {
  const AnyVolume vol = load_volume("synthetic:marschner-lobb?n=24");
  const Grid& g = grid_of(vol);
  const RenderOptions o = cpu_options();
  const Vdi vdi = generate_vdi_cpu(vol, transfer_function_preset("default"), orbit(g, 30, 20, 16, 16), o,
                                   vdi_options(1.0));
  const Camera wide = orbit(g, 40, 20, kMaxCpuSplatWidth + 1, 1);
  EXPECT_THROW(render_vdi_splat_cpu(vdi, wide, o), InputError);
  VdiRenderStats st;
  const Image img = render_vdi(vdi, wide, o, &st, VdiMethod::Auto);
  EXPECT_EQ(st.method, "march");
  EXPECT_EQ(img.width, kMaxCpuSplatWidth + 1);
}

// Rotated by 90 degrees, new rays cross the generating pyramid's cells almost edge-on. The march
// in float lost whole cells there (Marschner-Lobb 96^3 at 128^2: max 0.075 against the splat;
// 512^3 at 512^2: 0.83); in double (MarchReal) it is within 5e-7 of the splat.
TEST(VdiMarch, NinetyDegreeRotationMatchesTheSplat) {
  const NinetyDegrees c;
  const RenderOptions& o = c.o;
  const Vdi& vdi = c.vdi;
  const Camera& cam = c.cam;
  const ImageError e = compare_images(render_vdi_cpu(vdi, cam, o), render_vdi_splat_cpu(vdi, cam, o), true);
  EXPECT_LE(e.rmse, 1e-6);
  EXPECT_LE(e.max_abs, 1e-5);
}

// Bins list their supersegments in index order and every pixel sorts its fragments by a total
// order, so the image is the same bit for bit whatever the thread count or tile size.
TEST(VdiSplat, SameImageForAnyThreadsAndTiles) {
  const AnyVolume vol = load_volume("synthetic:marschner-lobb?n=40");
  const Grid& g = grid_of(vol);
  const Vdi vdi = generate_vdi_cpu(vol, transfer_function_preset("default"), orbit(g, 30, 20, 40, 40), cpu_options(),
                                   vdi_options(0.5));
  const Camera cam = orbit(g, 70, 25, 45, 37);
  RenderOptions o = cpu_options();
  o.threads = 1;
  const Image ref = render_vdi_splat_cpu(vdi, cam, o);
  for (int threads : {2, 3})
    for (int tile : {16, 7}) {
      o.threads = threads;
      o.tile = tile;
      EXPECT_EQ(compare_images(render_vdi_splat_cpu(vdi, cam, o), ref, true).max_abs, 0.0)
          << threads << " threads, tile " << tile;
    }
  omp_set_num_threads(omp_get_num_procs());  // --threads is process-wide: restore the default
}

// CellOrder's claim (vdi_splat.h): along every new ray the generating cells it meets have
// strictly increasing keys, for perspective and orthographic cameras on either side of the
// generating eye's plane (rotations, from behind, from below, a new eye in the generating eye's
// plane, one inside the generating frustum looking back). Checked by brute force: each ray is
// sampled densely where it lies in front of the generating eye and within its image, and the cell
// of every sample is found by projecting it.
// Returns the number of cell changes checked.
int expect_cell_keys_increase_along_rays(const Camera& gen_cam, const Camera& new_cam, const std::string& what) {
  const RayGen<double> g = make_raygen<double>(gen_cam), rg = make_raygen<double>(new_cam);
  const CellOrder order = cell_order(g, rg);
  int changes = 0;
  for (int py = 0; py < new_cam.height; py += 3)
    for (int px = 0; px < new_cam.width; px += 3) {
      Vec3d o, d;
      rg.ray(px, py, &o, &d);
      int last_x = -10, last_y = -10;
      std::uint32_t last_key = 0;
      const double reach = 3.0 * length(gen_cam.eye - gen_cam.center) + length(new_cam.eye - new_cam.center);
      for (int i = 0; i < 20000; ++i) {
        const Vec3d x = o + d * (reach * i / 20000.0);
        const Vec3d rel = x - g.eye;
        double u = dot(rel, g.right), v = dot(rel, g.up);
        if (!g.ortho) {
          const double z = dot(rel, g.forward);
          if (!(z > 1e-6)) continue;
          u /= z;
          v /= z;
        }
        const double cx = (u + g.half_w) * g.width / (2 * g.half_w), cy = (g.half_h - v) * g.height / (2 * g.half_h);
        if (!(cx >= 0 && cx < g.width && cy >= 0 && cy < g.height)) continue;
        const int cxi = int(cx), cyi = int(cy);
        if (cxi == last_x && cyi == last_y) continue;
        const std::uint32_t key = order.key(cxi, cyi);
        if (last_x != -10) {
          EXPECT_GT(key, last_key) << what << ": pixel " << px << "," << py << " cell " << cxi << "," << cyi
                                   << " after " << last_x << "," << last_y;
          if (key <= last_key) return changes;
          ++changes;
        }
        last_x = cxi;
        last_y = cyi;
        last_key = key;
      }
    }
  return changes;
}

TEST(VdiSplat, CellOrderIncreasesAlongEveryRay) {
  const AnyVolume vol = load_volume("synthetic:marschner-lobb?n=16");
  const Grid& g = grid_of(vol);
  int changes = 0;
  for (bool ortho_gen : {false, true})
    for (bool ortho_new : {false, true}) {
      Camera gen = orbit(g, 30, 20, 23, 17);
      if (ortho_gen) gen.projection = Projection::Orthographic;
      for (double az : {30.0, 35.0, 75.0, 120.0, 210.0, 300.0})
        for (double el : {-60.0, 20.0, 85.0}) {
          Camera c = orbit(g, az, el, 19, 21);
          if (ortho_new) c.projection = Projection::Orthographic;
          changes += expect_cell_keys_increase_along_rays(gen, c, "az " + std::to_string(az) + " el " + std::to_string(el) +
                                                           (ortho_gen ? " ortho VDI" : "") + (ortho_new ? " ortho view" : ""));
        }
      // A new eye in the generating eye's plane (the epipole at infinity), and one inside the
      // generating frustum behind the volume, looking back at the generating eye.
      Camera side = gen, back = gen;
      const Vec3d fwd = normalize(gen.center - gen.eye);
      side.eye = gen.eye + normalize(cross(fwd, gen.up)) * length(gen.center - gen.eye);
      back.eye = gen.eye + fwd * (2.0 * length(gen.center - gen.eye));
      back.center = gen.eye;
      changes += expect_cell_keys_increase_along_rays(gen, side, std::string("side") + (ortho_gen ? " ortho VDI" : ""));
      changes += expect_cell_keys_increase_along_rays(gen, back, std::string("back") + (ortho_gen ? " ortho VDI" : ""));
    }
  EXPECT_GT(changes, 20000);  // the rays do cross cells: the check is not vacuous
}

// auto runs one of the two and says which; its estimates are positive for a non-empty VDI.
TEST(VdiSplat, AutoPicksAMethodAndRecordsIt) {
  const AnyVolume vol = load_volume("synthetic:marschner-lobb?n=32");
  const Grid& g = grid_of(vol);
  const Vdi vdi = generate_vdi_cpu(vol, transfer_function_preset("default"), orbit(g, 30, 20, 32, 32), cpu_options(),
                                   vdi_options(0.5));
  for (double az : {30.0, 75.0, 120.0}) {
    const Camera cam = orbit(g, az, 20, 32, 32);
    VdiRenderStats st;
    const Image img = render_vdi(vdi, cam, cpu_options(), &st, VdiMethod::Auto);
    EXPECT_TRUE(st.method == "march" || st.method == "splat") << st.method;
    EXPECT_GT(st.estimated_march, 0);
    EXPECT_GT(st.estimated_splat, 0);
    // The features it was computed from, recorded for refits (bench/vdi_auto_fit.py).
    EXPECT_EQ(st.estimate_features.rays, 32.0 * 32.0);
    EXPECT_GT(st.estimate_features.cells, 0);
    EXPECT_GT(st.estimate_features.F, 0);
    EXPECT_GT(st.estimate_features.runs, 0);
    EXPECT_LE(compare_images(img, render_vdi_cpu(vdi, cam, cpu_options()), true).rmse, 1e-5);
  }
  EXPECT_EQ(parse_vdi_method("splat"), VdiMethod::Splat);
  EXPECT_THROW(parse_vdi_method("raster"), InputError);
}

// ------------------------------------------------------------------ files

TEST(VdiIo, RoundTripsFloatAndHalf) {
  test::TempDir dir;
  const AnyVolume vol = load_volume("synthetic:shepp-logan?n=48");
  const Camera cam = orbit(grid_of(vol), 30, 20, 40, 36);
  const RenderOptions o = cpu_options();
  Vdi vdi = generate_vdi_cpu(vol, window_tf(), cam, o, vdi_options(0.5));
  ArtifactInfo info;
  info.tool = "test";
  info.inputs = {"synthetic:shepp-logan?n=48"};
  write_vdi(vdi, dir.file("a.vdi.h5"), info);
  const Vdi back = read_vdi(dir.file("a.vdi.h5"));
  EXPECT_TRUE(same_segments(vdi, back));
  EXPECT_EQ(camera_to_json(back.camera), camera_to_json(vdi.camera));
  EXPECT_EQ(back.parameters.at("gamma").get<double>(), 0.5);
  EXPECT_TRUE(back.parameters.contains("transfer_function"));
  EXPECT_EQ(read_artifact_attributes(dir.file("a.vdi.h5")).format, kVdiFormat);

  const std::size_t float_bytes = vdi.payload_bytes();
  vdi.half = true;
  write_vdi(vdi, dir.file("h.vdi.h5"), info);
  const Vdi half = read_vdi(dir.file("h.vdi.h5"));
  ASSERT_EQ(half.segments.size(), vdi.segments.size());
  EXPECT_TRUE(half.half);
  for (std::size_t i = 0; i < vdi.segments.size(); ++i) {
    EXPECT_EQ(half.segments[i].t_front, vdi.segments[i].t_front);  // depths stay float32
    EXPECT_NEAR(half.segments[i].a, vdi.segments[i].a, vdi.segments[i].a * std::ldexp(1.0, -11) + 6e-8);
    EXPECT_NEAR(half.segments[i].r, vdi.segments[i].r, vdi.segments[i].r * std::ldexp(1.0, -11) + 6e-8);
  }
  EXPECT_LT(half.payload_bytes(), float_bytes);
  // Stated bound for --half at the generating view: RMSE <= 1e-3 (binary16 keeps 11 significant
  // bits, a relative error of at most 2^-11 = 4.9e-4 per stored value).
  const Image ray = render_cpu(vol, window_tf(), cam, o);
  EXPECT_LE(rmse(render_vdi_cpu(half, cam, o), ray), 1e-3);
}

void expect_refused(const std::string& path, const std::string& needle) {
  try {
    read_vdi(path);
    ADD_FAILURE() << path << " was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(VdiIo, RefusesForeignAndDamagedFiles) {
  test::TempDir dir;
  const AnyVolume vol = load_volume("synthetic:marschner-lobb?n=24");
  save_volume(vol, dir.file("vol.h5"), ArtifactInfo());
  expect_refused(dir.file("vol.h5"), "expected 'hpvkit.vdi/1'");
  std::ofstream(dir.file("text.vdi.h5")) << "not hdf5 at all\n";
  expect_refused(dir.file("text.vdi.h5"), "not an HDF5 file");
  expect_refused(dir.file("missing.vdi.h5"), "cannot open");

  const Vdi vdi = generate_vdi_cpu(vol, transfer_function_preset("default"), orbit(grid_of(vol), 30, 20, 24, 24),
                                   cpu_options(), vdi_options(0.15));
  write_vdi(vdi, dir.file("good.vdi.h5"), ArtifactInfo());
  // Truncated copies.
  std::ifstream in(dir.file("good.vdi.h5"), std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  for (double frac : {0.3, 0.9}) {
    const std::string p = dir.file("cut" + std::to_string(int(frac * 10)) + ".vdi.h5");
    std::ofstream(p, std::ios::binary) << bytes.substr(0, std::size_t(double(bytes.size()) * frac));
    EXPECT_THROW(read_vdi(p), InputError) << p;
  }
  // Inconsistent lists: overwrite /counts with a list running past the supersegments.
  {
    const std::string p = dir.file("bad_counts.vdi.h5");
    std::ofstream(p, std::ios::binary) << bytes;
    hid_t f = H5Fopen(p.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    hid_t ds = H5Dopen2(f, "counts", H5P_DEFAULT);
    std::vector<std::uint32_t> counts = vdi.counts;
    counts.back() += 1000;
    ASSERT_GE(H5Dwrite(ds, H5T_NATIVE_UINT32, H5S_ALL, H5S_ALL, H5P_DEFAULT, counts.data()), 0);
    H5Dclose(ds);
    H5Fclose(f);
    expect_refused(p, "runs past");
  }
  // A depth list out of order.
  {
    const std::string p = dir.file("bad_depth.vdi.h5");
    std::ofstream(p, std::ios::binary) << bytes;
    hid_t f = H5Fopen(p.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    hid_t ds = H5Dopen2(f, "depth", H5P_DEFAULT);
    std::vector<float> depth(vdi.segments.size() * 2);
    for (std::size_t i = 0; i < vdi.segments.size(); ++i) {
      depth[2 * i] = vdi.segments[i].t_front;
      depth[2 * i + 1] = vdi.segments[i].t_back;
    }
    std::size_t p0 = 0;
    while (vdi.counts[p0] < 2) ++p0;
    std::swap(depth[2 * vdi.offsets[p0]], depth[2 * vdi.offsets[p0] + 2]);
    std::swap(depth[2 * vdi.offsets[p0] + 1], depth[2 * vdi.offsets[p0] + 3]);
    ASSERT_GE(H5Dwrite(ds, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, depth.data()), 0);
    H5Dclose(ds);
    H5Fclose(f);
    expect_refused(p, "sorted");
  }
}

// ------------------------------------------------------------------ command line

TEST(VdiCli, GenerateAndRender) {
  test::TempDir dir;
  const std::string vdi = dir.file("ml.vdi.h5"), stats = dir.file("gen.json");
  auto r = test::run_tool("vdigen", "'synthetic:marschner-lobb?n=32' -o " + vdi +
                                        " --orbit 30,20 --size 32x24 --gamma 0.5 --half --device cpu -q --stats " + stats);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::ifstream in(stats);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_GT(j.at("supersegments").get<double>(), 0);
  EXPECT_EQ(j.at("volume_bytes").get<double>(), 32.0 * 32 * 32 * 4);
  EXPECT_GT(j.at("vdi_bytes").get<double>(), 32.0 * 24 * 12);
  EXPECT_GT(j.at("peak_rss_bytes").get<double>(), 0);
  r = test::run_tool("render", "--vdi " + vdi + " -o " + dir.file("same.pfm") + " --device cpu -q");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  r = test::run_tool("render", "--vdi " + vdi + " --orbit 50,20 --size 40x40 -o " + dir.file("moved.pfm") +
                                   " --device cpu -q --stats " + dir.file("render.json"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(test::file_exists(dir.file("render.json")));
  const Image moved = read_pfm(dir.file("moved.pfm"));
  EXPECT_EQ(moved.width, 40);
  {
    std::ifstream rin(dir.file("render.json"));
    const std::string method = nlohmann::json::parse(rin).at("method").get<std::string>();
    EXPECT_TRUE(method == "march" || method == "splat") << method;  // auto, the default
  }
  for (const char* method : {"march", "splat"}) {
    const std::string js = dir.file(std::string(method) + ".json"), img = dir.file(std::string(method) + ".pfm");
    r = test::run_tool("render", "--vdi " + vdi + " --orbit 50,20 --size 40x40 -o " + img + " --vdi-method " + method +
                                     " --device cpu -q --stats " + js);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    std::ifstream rin(js);
    EXPECT_EQ(nlohmann::json::parse(rin).at("method").get<std::string>(), method);
    EXPECT_LE(compare_images(read_pfm(img), moved, true).rmse, 1e-5) << method;
  }
  // The rendering from the generating view equals render's own raycast.
  r = test::run_tool("render", "'synthetic:marschner-lobb?n=32' --tf-preset default --orbit 30,20 --size 32x24 -o " +
                                   dir.file("ray.pfm") + " --device cpu -q");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_LE(compare_images(read_pfm(dir.file("same.pfm")), read_pfm(dir.file("ray.pfm"))).rmse, 1e-3);
}

// vdigen restarts itself with glibc's huge-page malloc where the kernel gives huge pages on
// request (tools/common/memory.h); HPV_HUGE_PAGES=0 keeps ordinary pages. The VDI must not depend
// on it, with several threads (the tiles' lists are built in parallel).
TEST(VdiCli, SameVdiWithAndWithoutHugePages) {
  test::TempDir dir;
  const std::string args = "'synthetic:marschner-lobb?n=48' --orbit 30,20 --size 64x48 --gamma 0.15 --device cpu "
                           "--threads 2 -q -o ";
  auto r = test::run_tool("vdigen", args + dir.file("huge.vdi.h5"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  {
    const ScopedEnv off("HPV_HUGE_PAGES", "0");
    r = test::run_tool("vdigen", args + dir.file("plain.vdi.h5"));
    ASSERT_EQ(r.exit_code, 0) << r.output;
  }
  const Vdi a = read_vdi(dir.file("huge.vdi.h5")), b = read_vdi(dir.file("plain.vdi.h5"));
  EXPECT_GT(a.segments.size(), 0u);
  EXPECT_TRUE(same_segments(a, b));
}

TEST(VdiCli, RefusesBadUsage) {
  test::TempDir dir;
  const std::string out = " -o " + dir.file("x.vdi.h5") + " -q";
  auto r = test::run_tool("vdigen", "'synthetic:sphere' --orbit 30,20 --gamma -1" + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--gamma"), std::string::npos) << r.output;
  r = test::run_tool("vdigen", "'synthetic:sphere' --orbit 30,20 --max-supersegments 0" + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--max-supersegments"), std::string::npos) << r.output;
  r = test::run_tool("vdigen", "'synthetic:sphere'" + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("camera"), std::string::npos) << r.output;
  r = test::run_tool("vdigen", "'synthetic:sphere' --orbit 30,20 -o " + dir.file("x.png"));
  EXPECT_EQ(r.exit_code, 2);
  r = test::run_tool("vdigen", "'synthetic:sphere' --orbit 30,20 --skip leap" + out);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_FALSE(test::file_exists(dir.file("x.vdi.h5")));

  const std::string vol = dir.file("vol.h5");
  save_volume(load_volume("synthetic:sphere?n=16"), vol, ArtifactInfo());
  r = test::run_tool("render", "--vdi " + vol + " -o " + dir.file("o.pfm") + " -q");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("expected 'hpvkit.vdi/1'"), std::string::npos) << r.output;
  r = test::run_tool("vdigen", "'synthetic:sphere?n=16' --orbit 30,20 --size 16x16" + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = test::run_tool("render", "--vdi " + dir.file("x.vdi.h5") + " --tf-preset hot -o " + dir.file("o.pfm") + " -q");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--tf-preset"), std::string::npos) << r.output;
  r = test::run_tool("render", "'synthetic:sphere' --vdi " + dir.file("x.vdi.h5") + " -o " + dir.file("o.pfm") + " -q");
  EXPECT_EQ(r.exit_code, 2);
  r = test::run_tool("render", "--vdi " + dir.file("x.vdi.h5") + " --vdi-method raster -o " + dir.file("o.pfm") + " -q");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--vdi-method"), std::string::npos) << r.output;
  r = test::run_tool("render", "'synthetic:sphere?n=16' --vdi-method splat -o " + dir.file("o.pfm") + " -q");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("only with --vdi"), std::string::npos) << r.output;
}

// ------------------------------------------------------------------ GPU

#define HPV_VDI_REQUIRE_GPU()                                       \
  do {                                                              \
    std::string why_;                                               \
    if (!gpu_available(&why_)) GTEST_SKIP() << "no GPU: " << why_;  \
  } while (0)

// CUDA and CPU run the same per-ray code; the compilers may differ in the last bits (FMA, expm1f),
// which can flip a Gamma decision that sits exactly on the threshold in a few pixels.
TEST(VdiGpu, GenerationMatchesCpu) {
  HPV_VDI_REQUIRE_GPU();
  for (const Scene& s : bench_scenes(96)) {
    for (Skip skip : {Skip::None, Skip::Macrocell}) {
      for (bool shading : {false, true}) {
        const Camera cam = orbit(grid_of(s.vol), 30, 20, 96, 80);
        RenderOptions o = cpu_options(0.99, shading);
        o.skip = skip;
        const Vdi cpu = generate_vdi_cpu(s.vol, s.tf, cam, o, vdi_options(0.5));
        o.device = Device::Cuda;
        const Vdi gpu = generate_vdi_gpu(s.vol, s.tf, cam, o, vdi_options(0.5));
        ASSERT_NO_THROW(validate_vdi(gpu, "gpu"));
        std::size_t same = 0;
        for (std::size_t p = 0; p < cpu.pixels(); ++p) same += cpu.counts[p] == gpu.counts[p];
        EXPECT_GE(double(same), 0.99 * double(cpu.pixels())) << s.name;
        EXPECT_NEAR(double(gpu.segments.size()), double(cpu.segments.size()), 0.01 * double(cpu.segments.size()));
        const RenderOptions c = cpu_options();
        EXPECT_LE(rmse(render_vdi_cpu(gpu, cam, c), render_vdi_cpu(cpu, cam, c)), 1e-4) << s.name;
      }
    }
  }
}

// The one-pass generation with a budget too small for most lists re-marches the overflowing
// rays at their offsets: the VDI must be the one a budget that fits every list gives, bit for bit
// (the same per-ray code on the same device), with every overflowing ray counted.
TEST(VdiGpu, BudgetOverflowGivesTheSameVdi) {
  HPV_VDI_REQUIRE_GPU();
  for (const Scene& s : bench_scenes(64)) {
    const Camera cam = orbit(grid_of(s.vol), 30, 20, 72, 64);
    RenderOptions o = cpu_options();
    o.device = Device::Cuda;
    VdiOptions roomy = vdi_options(0.15), tight = roomy;
    roomy.gpu_budget = 4096;
    tight.gpu_budget = 1;
    VdiStats st_roomy, st_tight;
    const Vdi a = generate_vdi_gpu(s.vol, s.tf, cam, o, roomy, &st_roomy);
    const Vdi b = generate_vdi_gpu(s.vol, s.tf, cam, o, tight, &st_tight);
    EXPECT_EQ(st_roomy.overflow_rays, 0u) << s.name;
    std::uint64_t longer = 0;
    for (std::uint32_t c : a.counts) longer += c > 1;
    EXPECT_GT(longer, 0u) << s.name << ": the scene must have lists longer than the tight budget";
    EXPECT_EQ(st_tight.overflow_rays, longer) << s.name;
    EXPECT_TRUE(same_segments(a, b)) << s.name;
  }
}

// The block shape of the generating kernel (HPV_CUDA_LAUNCH, shared with the raycast) and the
// packing of the per-pixel budgets into lists do not change the VDI: bit for bit the VDI of the
// default shape, for shapes of 128 and 256 threads, a budget that some lists outgrow (the packing
// skips them, the refill writes them), and an image whose pixel count is not a multiple of 32
// (the last warp of the packing is partial).
TEST(VdiGpu, SameVdiForEveryBlockShape) {
  HPV_VDI_REQUIRE_GPU();
  for (const Scene& s : bench_scenes(64)) {
    const Camera cam = orbit(grid_of(s.vol), 30, 20, 73, 61);
    RenderOptions o = cpu_options();
    o.device = Device::Cuda;
    VdiOptions vo = vdi_options(0.15);
    vo.gpu_budget = 2;
    VdiStats st_ref;
    const Vdi ref = generate_vdi_gpu(s.vol, s.tf, cam, o, vo, &st_ref);
    EXPECT_GT(st_ref.overflow_rays, 0u) << s.name << ": the budget must be outgrown by some lists";
    EXPECT_LT(st_ref.overflow_rays, ref.pixels()) << s.name << ": and fit others";
    for (const char* shape : {"32x8", "16x16", "8x16", "32x4", "256x1"}) {
      const ScopedEnv launch("HPV_CUDA_LAUNCH", shape);
      const Vdi v = generate_vdi_gpu(s.vol, s.tf, cam, o, vo);
      EXPECT_TRUE(same_segments(ref, v)) << s.name << ", block " << shape;
    }
    const ScopedEnv bad("HPV_CUDA_LAUNCH", "16x20");  // 320 threads: more than the kernels allow
    EXPECT_THROW(generate_vdi_gpu(s.vol, s.tf, cam, o, vo), InputError);
  }
}

// Both devices under the same skipping mode, each mode in turn: the devices' defaults differ
// (vdi_march_skips), and the step counts differ with them.
TEST(VdiGpu, RenderingMatchesCpu) {
  HPV_VDI_REQUIRE_GPU();
  for (const Scene& s : bench_scenes(96)) {
    const Grid& g = grid_of(s.vol);
    const Vdi vdi = generate_vdi_cpu(s.vol, s.tf, orbit(g, 30, 20, 96, 96), cpu_options(), vdi_options(0.5));
    for (const char* mode : {"off", "on"}) {
      const ScopedEnv skip("HPV_VDI_MARCH_SKIP", mode);
      for (double az : {30.0, 40.0, 75.0, 210.0}) {
        const Camera cam = orbit(g, az, 20, 80, 72);
        RenderOptions o = cpu_options();
        VdiRenderStats cs;
        const Image cpu = render_vdi_cpu(vdi, cam, o, &cs);
        o.device = Device::Cuda;
        VdiRenderStats st;
        const Image gpu = render_vdi_gpu(vdi, cam, o, &st);
        const std::string where = s.name + " az " + std::to_string(az) + " skip " + mode;
        EXPECT_EQ(cs.skipping, std::string(mode) == "on") << where;
        EXPECT_EQ(st.skipping, cs.skipping) << where;
        EXPECT_LE(rmse(cpu, gpu), 1e-4) << where;
        EXPECT_GT(st.composited, 0u) << where;
        // The same march (the device's expm1 may end a ray a piece earlier or later under early
        // termination, so the counts agree up to a few).
        EXPECT_NEAR(double(st.steps), double(cs.steps), 1e-3 * double(cs.steps) + 8) << where;
        EXPECT_NEAR(double(st.cells), double(cs.cells), 1e-3 * double(cs.cells) + 8) << where;
      }
    }
  }
}

// The CUDA splat runs the CPU splat's per-frustum code (both compiled without FMA contraction):
// the images must agree within the bounds the CPU splat keeps against the march.
TEST(VdiGpu, SplatMatchesCpuSplat) {
  HPV_VDI_REQUIRE_GPU();
  for (const Scene& s : bench_scenes(96)) {
    const Grid& g = grid_of(s.vol);
    const Camera gen = orbit(g, 30, 20, 96, 96);
    const Vdi vdi = generate_vdi_cpu(s.vol, s.tf, gen, cpu_options(), vdi_options(0.5));
    Camera ortho = orbit(g, 80, 30, 80, 72);
    ortho.projection = Projection::Orthographic;
    for (const Camera& cam : {gen, orbit(g, 35, 20, 80, 72), orbit(g, 75, 20, 80, 72), orbit(g, 210, 20, 80, 72),
                              orbit(g, 120, -70, 80, 72), ortho}) {
      RenderOptions o = cpu_options();
      VdiRenderStats cs, gs;
      const Image cpu = render_vdi_splat_cpu(vdi, cam, o, &cs);
      o.device = Device::Cuda;
      const Image gpu = render_vdi_splat_gpu(vdi, cam, o, &gs);
      const ImageError e = compare_images(cpu, gpu, true);
      EXPECT_LE(e.rmse, 1e-5) << s.name << " eye " << cam.eye.x << "," << cam.eye.y;
      EXPECT_LE(e.max_abs, 1e-3) << s.name << " eye " << cam.eye.x << "," << cam.eye.y;
      EXPECT_EQ(gs.method, "splat");
      // The same double geometry on both sides (no FMA contraction in the kernel): the same
      // fragments, give or take a grazing one decided by the last bit.
      EXPECT_NEAR(double(gs.fragments), double(cs.fragments), 1e-4 * double(cs.fragments) + 2) << s.name;
      EXPECT_GT(gs.composited, 0u);
      // Against the GPU march: within the float march's own error (bench/RESULTS.md, VDI).
      EXPECT_LE(compare_images(render_vdi_gpu(vdi, cam, o), gpu, true).rmse, 1e-3) << "GPU march against GPU splat";
    }
  }
}

}  // namespace
}  // namespace hpv
