// Accuracy of the CPU raycaster against analytic answers.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>

#include "core/error.h"
#include "core/raycast.h"
#include "render/render.h"
#include "support/scenes.h"

namespace hpv {
namespace {

using test::constant_tf;
using test::constant_volume;
using test::ortho_z_camera;

RenderOptions cpu_options(double step, double ert = 1.0) {
  RenderOptions o;
  o.device = Device::Cpu;
  o.step = step;
  o.ert = ert;
  return o;
}

// Eq. 2.18: a constant medium of thickness L gives opacity 1 - (1 - alpha)^(L/l) whatever the
// step, because every segment (the shorter last one included) is corrected for its length.
TEST(RenderOpacity, SlabInvariantUnderStep) {
  const double alpha = 0.3;
  // Slab 0.25 thick in z (8 voxels of 1/32), 32x32 voxels of 1/32 in x,y: l = 1/32.
  AnyVolume vol = constant_volume(32, 32, 8, Vec3d(1.0 / 32, 1.0 / 32, 0.25 / 8), 1.0f);
  const Grid& g = grid_of(vol);
  const double expected = 1 - std::pow(1 - alpha, 0.25 / g.reference_length());
  TransferFunction tf = constant_tf(1, 1, 1, alpha);
  for (bool from_top : {true, false}) {
    Camera cam = ortho_z_camera(g, 8, 8, from_top);
    for (double step : {1.0, 0.5, 0.25, 0.1, 0.3, 7.0, kMinStep, kMaxStep}) {
      Image img = render_cpu(vol, tf, cam, cpu_options(step));
      for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x)
          ASSERT_NEAR(img.pixel(x, y)[3], expected, 1e-4) << "step " << step << " pixel " << x << "," << y;
    }
  }
}

// Oblique rays through a wide slab: the chord is L / cos(theta).
TEST(RenderOpacity, ObliqueSlabChordLength) {
  const double alpha = 0.1;
  AnyVolume vol = constant_volume(64, 64, 4, Vec3d(1.0 / 16, 1.0 / 16, 0.1), 1.0f);
  const Grid& g = grid_of(vol);  // box 4 x 4 x 0.4, l = 0.0625
  TransferFunction tf = constant_tf(0.5, 0.5, 0.5, alpha);
  const double theta = 35.0 * M_PI / 180.0;
  Vec3d c = (g.box_min() + g.box_max()) * 0.5;
  Camera cam;
  cam.projection = Projection::Orthographic;
  cam.center = c;
  cam.eye = c + Vec3d(std::sin(theta), 0, std::cos(theta)) * 3.0;
  cam.up = Vec3d(0, 1, 0);
  cam.ortho_height = 0.5;
  cam.width = cam.height = 5;
  const double chord = 0.4 / std::cos(theta);
  const double expected = 1 - std::pow(1 - alpha, chord / g.reference_length());
  for (double step : {1.0, 0.25, 0.1}) {
    Image img = render_cpu(vol, tf, cam, cpu_options(step));
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) ASSERT_NEAR(img.pixel(x, y)[3], expected, 1e-4) << step;
  }
}

// Continuous emission-absorption integral of a linear ramp along z, with colour and alpha both
// depending on the value, by composite Simpson in double precision. The TF alpha is the opacity
// of a slab l thick, so the extinction is kappa = -ln(1 - alpha)/l; emission is c * kappa.
double ramp_integral(int nz, double dz, double l, bool from_top, int channel, double* opacity) {
  const double depth = nz * dz;
  auto value = [&](double z) { return std::clamp(z / depth, 0.5 / nz, (nz - 0.5) / nz); };
  auto alpha = [](double x) { return 0.05 + 0.3 * x; };
  auto colour = [&](double x) { return channel == 0 ? x : (channel == 1 ? 1 - x : 0.5); };
  const int n = 200000;  // even
  const double h = depth / n;
  double tau = 0, c = 0;
  // March front to back, integrating dC = T c kappa dt with T = exp(-tau); Simpson on each
  // pair of sub-intervals, with tau advanced exactly by the same rule.
  auto kappa_at = [&](double t) {
    double z = from_top ? depth - t : t;
    return -std::log1p(-alpha(value(z))) / l;
  };
  auto emit_at = [&](double t, double tau_t) {
    double z = from_top ? depth - t : t;
    return colour(value(z)) * kappa_at(t) * std::exp(-tau_t);
  };
  for (int i = 0; i < n; i += 2) {
    double t0 = i * h, t1 = t0 + h, t2 = t0 + 2 * h;
    double k0 = kappa_at(t0), k1 = kappa_at(t1), k2 = kappa_at(t2);
    double tau1 = tau + h * (5 * k0 + 8 * k1 - k2) / 12;  // exact for quadratics on [t0, t1]
    double tau2 = tau + h * (k0 + 4 * k1 + k2) / 3;
    c += h * (emit_at(t0, tau) + 4 * emit_at(t1, tau1) + emit_at(t2, tau2)) / 3;
    tau = tau2;
  }
  *opacity = 1 - std::exp(-tau);
  return c;
}

TEST(RenderReference, ConvergesToContinuousIntegral) {
  AnyVolume vol = test::ramp_z_volume(8, 8, 40, Vec3d(0.05, 0.05, 0.025));
  const Grid& g = grid_of(vol);
  TransferFunction tf;
  tf.has_domain = true;
  tf.domain_lo = 0;
  tf.domain_hi = 1;
  tf.points = {{0, 0, 1, 0.5, 0.05}, {1, 1, 0, 0.5, 0.35}};
  for (bool from_top : {true, false}) {
    Camera cam = ortho_z_camera(g, 4, 4, from_top);
    RenderOptions o = cpu_options(1.0);
    o.reference = true;
    Image img = render_cpu(vol, tf, cam, o);
    double opacity = 0;
    for (int ch = 0; ch < 3; ++ch) {
      double expect = ramp_integral(40, 0.025, g.reference_length(), from_top, ch, &opacity);
      EXPECT_NEAR(img.pixel(1, 2)[ch], expect, 1e-3) << "channel " << ch << " from_top " << from_top;
    }
    EXPECT_NEAR(img.pixel(1, 2)[3], opacity, 1e-3);
    // The fast float path at step 0.5 is close too, but not as close.
    Image fast = render_cpu(vol, tf, cam, cpu_options(0.5));
    EXPECT_NEAR(fast.pixel(1, 2)[0], img.pixel(1, 2)[0], 1e-2);
  }
}

// Early termination only drops what lies behind opacity T: the error is at most 1 - T times
// the largest colour.
TEST(RenderEarlyTermination, ErrorBoundedByThreshold) {
  AnyVolume vol = test::ramp_z_volume(16, 16, 64, Vec3d(1.0 / 16, 1.0 / 16, 1.0 / 16));
  TransferFunction tf;
  tf.points = {{0, 0.2, 0.4, 1, 0.2}, {1, 1, 0.6, 0.1, 0.6}};
  Camera cam = orbit_camera(grid_of(vol).box_min(), grid_of(vol).box_max(), 20, 30, 0, 24, 16);
  Image full = render_cpu(vol, tf, cam, cpu_options(0.5, 1.0));
  for (double ert : {0.99, 0.95, 0.5}) {
    RenderStats s_ert, s_full;
    Image part = render_cpu(vol, tf, cam, cpu_options(0.5, ert), &s_ert);
    render_cpu(vol, tf, cam, cpu_options(0.5, 1.0), &s_full);
    ImageError e = compare_images(full, part);
    EXPECT_LE(e.max_abs, (1 - ert) * 1.0 + 1e-6) << ert;
    EXPECT_LT(s_ert.samples, s_full.samples) << "early termination must skip samples";
  }
}

TEST(RenderDeterminism, SameImageForAnyThreadCount) {
  AnyVolume vol = test::ramp_z_volume(20, 24, 28, Vec3d(0.1, 0.1, 0.1));
  TransferFunction tf;
  tf.points = {{0, 0, 0, 1, 0}, {0.5, 1, 0, 0, 0.2}, {1, 1, 1, 0, 0.5}};
  Camera cam = orbit_camera(grid_of(vol).box_min(), grid_of(vol).box_max(), 40, 10, 0, 37, 29);
  RenderOptions o = cpu_options(0.5, 0.99);
  o.shading = true;
  o.tile = 7;
  o.threads = 1;
  Image a = render_cpu(vol, tf, cam, o);
  o.threads = 2;
  Image b = render_cpu(vol, tf, cam, o);
  o.threads = 3;
  o.tile = 16;
  Image c = render_cpu(vol, tf, cam, o);
  EXPECT_EQ(a.rgba, b.rgba);
  EXPECT_EQ(a.rgba, c.rgba);
  omp_set_num_threads(omp_get_num_procs());
}

// Zero-variance volume: the TF domain is degenerate; the image must be finite and uniform.
TEST(RenderStability, ConstantVolumeIsFinite) {
  AnyVolume vol = constant_volume(8, 8, 8, Vec3d(1, 1, 1), 7.0f);
  TransferFunction tf;
  tf.points = {{0, 0, 0, 0, 0}, {1, 1, 1, 1, 1}};
  Camera cam = orbit_camera(grid_of(vol).box_min(), grid_of(vol).box_max(), 10, 10, 0, 16, 16);
  RenderOptions o = cpu_options(0.5, 0.99);
  o.shading = true;  // zero gradient everywhere: must not give NaN normals
  Image img = render_cpu(vol, tf, cam, o);
  bool any = false;
  for (float v : img.rgba) {
    ASSERT_TRUE(std::isfinite(v));
    any = any || v > 0;
  }
  EXPECT_TRUE(any) << "the constant maps to x = 0.5, which this TF makes visible";
}

TEST(RenderStability, CameraInsideVolume) {
  AnyVolume vol = test::ramp_z_volume(16, 16, 16, Vec3d(1, 1, 1));
  TransferFunction tf = constant_tf(1, 0.5, 0.2, 0.05);
  Camera cam;
  cam.eye = Vec3d(8, 8, 8);
  cam.center = Vec3d(8, 20, 8);
  cam.up = Vec3d(0, 0, 1);
  cam.fovy_deg = 90;
  cam.width = cam.height = 9;
  Image img = render_cpu(vol, tf, cam, cpu_options(0.5));
  // The central ray runs 8 units (to the y = 16 face) through a constant-alpha medium.
  EXPECT_NEAR(img.pixel(4, 4)[3], 1 - std::pow(0.95, 8.0), 1e-4);
}

TEST(RenderStability, RaysMissingTheBoxGiveBackground) {
  AnyVolume vol = constant_volume(4, 4, 4, Vec3d(1, 1, 1), 1.0f);
  TransferFunction tf = constant_tf(1, 1, 1, 1);
  Camera cam;
  cam.eye = Vec3d(100, 100, 100);
  cam.center = Vec3d(200, 100, 100);  // looking away
  cam.width = cam.height = 4;
  RenderOptions o = cpu_options(0.5);
  o.background = Vec3f(0.25f, 0.5f, 0.75f);
  Image img = render_cpu(vol, tf, cam, o);
  EXPECT_FLOAT_EQ(img.pixel(2, 2)[0], 0.25f);
  EXPECT_FLOAT_EQ(img.pixel(2, 2)[2], 0.75f);
  EXPECT_FLOAT_EQ(img.pixel(2, 2)[3], 0.0f);
}

TEST(RenderOptions, AbsurdParametersRefused) {
  AnyVolume vol = constant_volume(4, 4, 4, Vec3d(1, 1, 1), 1.0f);
  TransferFunction tf = constant_tf(1, 1, 1, 0.5);
  Camera cam = orbit_camera(grid_of(vol).box_min(), grid_of(vol).box_max(), 0, 0, 0, 4, 4);
  for (double step : {0.0, -1.0, 1e-9, 1e9, double(NAN)}) EXPECT_THROW(render_cpu(vol, tf, cam, cpu_options(step)), InputError);
  for (double ert : {0.0, 1.5, double(NAN)}) EXPECT_THROW(render_cpu(vol, tf, cam, cpu_options(0.5, ert)), InputError);
  Camera bad = cam;
  bad.center = bad.eye;
  EXPECT_THROW(render_cpu(vol, tf, bad, cpu_options(0.5)), InputError);
}

// The gradient of a linear field is exact with central differences (away from the clamped rim).
TEST(RenderGradient, LinearRampExact) {
  Volume<float> v;
  v.grid.dims = {10, 12, 14};
  v.grid.spacing = Vec3d(0.5, 0.25, 2.0);
  v.data.resize(v.grid.voxel_count());
  for (int k = 0; k < 14; ++k)
    for (int j = 0; j < 12; ++j)
      for (int i = 0; i < 10; ++i) {
        double x = (i + 0.5) * 0.5, y = (j + 0.5) * 0.25, z = (k + 0.5) * 2.0;
        v.data[(std::size_t(k) * 12 + j) * 10 + i] = float(3 * x - 2 * y + 0.5 * z);
      }
  finalize_volume(v, "ramp");
  TransferFunction tf;
  tf.has_domain = true;
  tf.domain_lo = 0;
  tf.domain_hi = 2;  // x = value / 2: gradient halves
  tf.points = {{0, 0, 0, 0, 0}, {1, 1, 1, 1, 1}};
  auto view = make_view<float, double>(v, tf);
  for (Vec3d p : {Vec3d(2.1, 1.3, 11.0), Vec3d(3.3, 2.0, 17.7), Vec3d(1.01, 0.77, 5.5)}) {
    Vec3d gr = view.gradient_tf(p);
    EXPECT_NEAR(gr.x, 1.5, 1e-5);
    EXPECT_NEAR(gr.y, -1.0, 1e-5);
    EXPECT_NEAR(gr.z, 0.25, 1e-5);
  }
}

TEST(RenderOpacity, CorrectionOperator) {
  EXPECT_DOUBLE_EQ(correct_opacity(0.5, 1.0), 0.5);
  EXPECT_NEAR(correct_opacity(0.5, 2.0), 0.75, 1e-15);
  // Series r a + r(1-r)/2 a^2: a naive 1 - pow(1 - a, r) loses ~7 digits here to cancellation.
  EXPECT_NEAR(correct_opacity(1e-9, 0.5), 5e-10 + 0.125e-18, 1e-24);
  EXPECT_EQ(correct_opacity(1.0, 0.01), 1.0);
  EXPECT_EQ(correct_opacity(0.3, 0.0), 0.0);
  EXPECT_EQ(correct_opacity(0.0, 5.0), 0.0);
}

}  // namespace
}  // namespace hpv
