// The CUDA driver against the OpenMP driver: both call the same integrate_ray<R>, so on the same
// inputs they must give the same image up to compiler differences. Every test skips visibly
// ("no GPU: <reason>") when this build or this machine has no usable GPU.
//
// HPV_GPU_BENCH=1 also runs GpuBench.*: a 512^3 volume at 1024^2 through the real render_gpu
// path, for each launch shape, printing samples/s (bench/gpu_run.sh runs it on the GPU machine).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "core/error.h"
#include "leap/leap_volume.h"
#include "render/render.h"
#include "synthetic/synthetic.h"
#ifdef HPV_HAVE_CUDA
#include "cuda/raycast_kernel.h"
#include "support/scoped_env.h"
#endif

namespace hpv {
namespace {

#define HPV_REQUIRE_GPU()                              \
  do {                                                 \
    std::string why_;                                  \
    if (!gpu_available(&why_)) GTEST_SKIP() << "no GPU: " << why_; \
  } while (0)

// ------------------------------------------------------------------ scenes

// A smooth field on [-1,1]^3 with a bright core, oscillating shells and a tilt along z, so that
// rays see transparent, semi-transparent and nearly opaque stretches and the gradient varies.
double field(double x, double y, double z) {
  double r2 = x * x + y * y + z * z;
  return std::exp(-2.5 * r2) * (0.65 + 0.35 * std::cos(5.0 * x + 2.0 * y) * std::sin(4.0 * z + 0.5)) +
         0.15 * (z + 1.0);
}

// A non-cubic grid with anisotropic spacing and an offset origin, to exercise the conventions.
Grid test_grid() {
  Grid g;
  g.dims = {64, 60, 52};
  g.spacing = Vec3d(0.5, 0.55, 0.65);
  g.origin = Vec3d(-16.0, 4.0, 10.0);
  return g;
}

template <class F>
std::vector<double> sample_field(const Grid& g, F f) {
  std::vector<double> v(g.voxel_count());
  const Vec3d ext = g.extent();
  for (int k = 0; k < g.dims[2]; ++k)
    for (int j = 0; j < g.dims[1]; ++j)
      for (int i = 0; i < g.dims[0]; ++i) {
        // Voxel centre mapped to [-1,1] over the box.
        double x = 2.0 * (i + 0.5) * g.spacing.x / ext.x - 1.0;
        double y = 2.0 * (j + 0.5) * g.spacing.y / ext.y - 1.0;
        double z = 2.0 * (k + 0.5) * g.spacing.z / ext.z - 1.0;
        v[(std::size_t(k) * g.dims[1] + j) * g.dims[0] + i] = f(x, y, z);
      }
  return v;
}

AnyVolume f32_volume() {
  Volume<float> v;
  v.grid = test_grid();
  for (double s : sample_field(v.grid, field)) v.data.push_back(float(s));
  finalize_volume(v, "f32 test volume");
  return v;
}

// Quantized copies: u8 with the identity mapping, u16 with a non-trivial physical mapping
// (physical = s * scale + offset), so the TF-coordinate mapping is exercised too.
AnyVolume u8_volume() {
  Volume<std::uint8_t> v;
  v.grid = test_grid();
  std::vector<double> s = sample_field(v.grid, field);
  double lo = *std::min_element(s.begin(), s.end()), hi = *std::max_element(s.begin(), s.end());
  for (double x : s) v.data.push_back(std::uint8_t(std::lround(255.0 * (x - lo) / (hi - lo))));
  finalize_volume(v, "u8 test volume");
  return v;
}

AnyVolume u16_volume() {
  Volume<std::uint16_t> v;
  v.grid = test_grid();
  std::vector<double> s = sample_field(v.grid, field);
  double lo = *std::min_element(s.begin(), s.end()), hi = *std::max_element(s.begin(), s.end());
  v.value_scale = (hi - lo) / 65535.0;
  v.value_offset = lo - 3.0;
  for (double x : s) v.data.push_back(std::uint16_t(std::lround(65535.0 * (x - lo) / (hi - lo))));
  finalize_volume(v, "u16 test volume");
  return v;
}

// Mostly semi-transparent, with a colour change and an alpha dip, so that composition order,
// the opacity correction and early termination all matter.
TransferFunction test_tf() {
  TransferFunction tf;
  tf.points = {{0.00, 0.0, 0.0, 0.0, 0.00}, {0.06, 0.1, 0.3, 0.9, 0.00}, {0.30, 0.2, 0.6, 0.9, 0.04},
               {0.55, 0.9, 0.7, 0.2, 0.20}, {0.70, 1.0, 0.3, 0.1, 0.05}, {0.85, 1.0, 1.0, 0.9, 0.60},
               {1.00, 1.0, 1.0, 1.0, 0.95}};
  return tf;
}

struct CameraCase {
  const char* name;
  Camera cam;
};

// Perspective and orthographic, oblique and axis-aligned (ray directions with exact zero
// components take intersect_box's special branch), all non-square.
std::vector<CameraCase> cameras(int scale = 1) {
  const Grid g = test_grid();
  std::vector<CameraCase> c;
  c.push_back({"perspective-oblique 96x64", orbit_camera(g.box_min(), g.box_max(), 30, 20, 0, 96 / scale, 64 / scale)});
  c.push_back({"perspective-close 64x80", orbit_camera(g.box_min(), g.box_max(), -140, -35, 1.8, 64 / scale, 80 / scale, 50)});
  Camera o1 = orbit_camera(g.box_min(), g.box_max(), 0, 0, 3, 80 / scale, 48 / scale);
  o1.projection = Projection::Orthographic;
  o1.ortho_height = g.extent().z * 1.1;
  c.push_back({"orthographic-axis 80x48", o1});
  Camera o2 = orbit_camera(g.box_min(), g.box_max(), 115, 50, 3, 56 / scale, 72 / scale);
  o2.projection = Projection::Orthographic;
  o2.ortho_height = length(g.extent()) * 0.8;
  c.push_back({"orthographic-oblique 56x72", o2});
  return c;
}

RenderOptions options(Device d, bool shading, double ert, double step = 0.5, bool background = false) {
  RenderOptions o;
  o.device = d;
  o.shading = shading;
  o.ert = ert;
  o.step = step;
  if (background) o.background = Vec3f(0.1f, 0.2f, 0.3f);  // unwritten GPU pixels would show
  return o;
}

bool within(std::uint64_t a, std::uint64_t b, double rel) {
  double d = std::fabs(double(a) - double(b));
  return d <= rel * std::max(double(a), double(b));
}

// Mean alpha and the fraction of pixels with some opacity: the scenes must have content.
void coverage(const Image& img, double* mean_alpha, double* covered) {
  double sum = 0;
  std::size_t n = 0, hit = 0;
  for (std::size_t p = 3; p < img.rgba.size(); p += 4, ++n) {
    sum += img.rgba[p];
    hit += img.rgba[p] > 0.01f;
  }
  *mean_alpha = n ? sum / n : 0;
  *covered = n ? double(hit) / n : 0;
}

struct Worst {
  double rmse = 0, max_abs = 0;
  void add(const ImageError& e) {
    rmse = std::max(rmse, e.rmse);
    max_abs = std::max(max_abs, e.max_abs);
  }
};

// (a) + (c): the fast path (float, TF table) on both drivers, every camera, shading on/off,
// early termination on/off. Tolerances: float against float through the same code; the only
// differences are nvcc's FMA contraction (on by default) and ulp-level differences between
// CUDA's and glibc's expm1f/log1pf/powf. Those move a pixel by ~1e-6 typically; RMSE <= 1e-4
// and max <= 2e-3 leave room for the rare sample that lands on the other side of a threshold
// (the early-termination test, or ceil(len/step) adding a vanishing last segment).
void compare_fast(const AnyVolume& vol, const char* what) {
  const TransferFunction tf = test_tf();
  Worst worst;
  int i = 0;
  for (const CameraCase& cc : cameras()) {
    for (bool shading : {false, true}) {
      for (double ert : {0.99, 1.0}) {
        const bool bg = (i++ % 2) == 1;
        SCOPED_TRACE(std::string(what) + " " + cc.name + (shading ? " shading" : " unshaded") +
                     (ert < 1 ? " ert 0.99" : " no ert") + (bg ? " background" : ""));
        RenderStats sc, sg;
        Image ci = render_cpu(vol, tf, cc.cam, options(Device::Cpu, shading, ert, 0.5, bg), &sc);
        Image gi = render_gpu(vol, tf, cc.cam, options(Device::Cuda, shading, ert, 0.5, bg), &sg);
        ASSERT_EQ(gi.width, ci.width);
        ASSERT_EQ(gi.height, ci.height);
        ImageError e = compare_images(ci, gi, /*include_alpha=*/true);
        worst.add(e);
        double mean_a, covered;
        coverage(ci, &mean_a, &covered);
        EXPECT_GT(mean_a, 0.1);   // the scene is not empty ...
        EXPECT_GT(covered, 0.2);  // ... and covers a good part of the image
        if (!shading && ert < 1)
          std::printf("[ gpu      ] %s %s: mean alpha %.3f, %.0f%% of pixels covered\n", what, cc.name, mean_a,
                      100 * covered);
        EXPECT_LE(e.rmse, 1e-4);
        EXPECT_LE(e.max_abs, 2e-3);
        // (c) sample counts: equal within 0.1% (a ray whose len/step sits on an integer may take
        // one more, vanishing, segment on one device).
        EXPECT_GT(sc.samples, 0u);
        EXPECT_TRUE(within(sc.samples, sg.samples, 1e-3)) << sc.samples << " vs " << sg.samples;
        EXPECT_TRUE(within(sc.shaded, sg.shaded, 1e-3)) << sc.shaded << " vs " << sg.shaded;
        if (!shading) {
          EXPECT_EQ(sg.shaded, 0u);
        }
        EXPECT_EQ(sg.rays, std::uint64_t(cc.cam.width) * cc.cam.height);
        EXPECT_GT(sg.seconds_render, 0.0);
      }
    }
  }
  std::printf("[ gpu      ] %s fast path: worst RMSE %.3g, worst max |diff| %.3g (RGBA)\n", what, worst.rmse,
              worst.max_abs);
}

TEST(GpuRender, FastPathMatchesCpuF32) {
  HPV_REQUIRE_GPU();
  compare_fast(f32_volume(), "f32");
}

TEST(GpuRender, FastPathMatchesCpuU8) {
  HPV_REQUIRE_GPU();
  compare_fast(u8_volume(), "u8");
}

TEST(GpuRender, FastPathMatchesCpuU16) {
  HPV_REQUIRE_GPU();
  compare_fast(u16_volume(), "u16");
}

// Other steps, and the preset TF, on the f32 volume.
TEST(GpuRender, FastPathOtherStepsAndPreset) {
  HPV_REQUIRE_GPU();
  const AnyVolume vol = f32_volume();
  const TransferFunction tf = transfer_function_preset("default");
  const Camera cam = cameras()[0].cam;
  for (double step : {0.3, 1.0, 2.5}) {
    SCOPED_TRACE("step " + std::to_string(step));
    RenderStats sc, sg;
    Image ci = render_cpu(vol, tf, cam, options(Device::Cpu, true, 0.95, step), &sc);
    Image gi = render_gpu(vol, tf, cam, options(Device::Cuda, true, 0.95, step), &sg);
    ImageError e = compare_images(ci, gi, true);
    EXPECT_LE(e.rmse, 1e-4);
    EXPECT_LE(e.max_abs, 2e-3);
    EXPECT_TRUE(within(sc.samples, sg.samples, 1e-3)) << sc.samples << " vs " << sg.samples;
  }
}

// (b) --reference on both drivers: double precision, exact TF, step 1/64 l, no early
// termination. Double against double through the same code differs by FMA contraction and
// libm ulps at ~1e-15; RMSE <= 1e-6 is the stated bound (and max <= 1e-5).
TEST(GpuRender, ReferencePathMatchesCpu) {
  HPV_REQUIRE_GPU();
  const TransferFunction tf = test_tf();
  Worst worst;
  struct V {
    const char* name;
    AnyVolume vol;
  };
  std::vector<V> vols;
  vols.push_back({"f32", f32_volume()});
  vols.push_back({"u16", u16_volume()});
  vols.push_back({"u8", u8_volume()});
  std::vector<CameraCase> cams = cameras(2);  // half-size images: the reference path is slow on the CPU
  for (const V& v : vols) {
    for (std::size_t c = 0; c < cams.size(); ++c) {
      const bool shading = (c % 2) == 1;
      SCOPED_TRACE(std::string(v.name) + " " + cams[c].name + " (half size)" + (shading ? " shading" : ""));
      RenderOptions o = options(Device::Cpu, shading, 0.99);
      o.reference = true;
      RenderStats sc, sg;
      Image ci = render_cpu(v.vol, tf, cams[c].cam, o, &sc);
      o.device = Device::Cuda;
      Image gi = render_gpu(v.vol, tf, cams[c].cam, o, &sg);
      ImageError e = compare_images(ci, gi, true);
      worst.add(e);
      EXPECT_LE(e.rmse, 1e-6);
      EXPECT_LE(e.max_abs, 1e-5);
      EXPECT_TRUE(within(sc.samples, sg.samples, 1e-3)) << sc.samples << " vs " << sg.samples;
      EXPECT_TRUE(within(sc.shaded, sg.shaded, 1e-3)) << sc.shaded << " vs " << sg.shaded;
    }
  }
  std::printf("[ gpu      ] reference path: worst RMSE %.3g, worst max |diff| %.3g (RGBA)\n", worst.rmse,
              worst.max_abs);
}

// --skip macrocell on both drivers (integrate_ray_macrocell, same tolerances as the fast path),
// fast and reference; the GPU's macrocell image also matches its own plain image.
TEST(GpuRender, MacrocellMatchesCpu) {
  HPV_REQUIRE_GPU();
  const TransferFunction tf = transfer_function_preset("default");  // alpha 0 below 0.2: empty bricks
  std::vector<CameraCase> cams = cameras();
  for (const AnyVolume& vol : {f32_volume(), u8_volume(), u16_volume()}) {
    for (std::size_t c = 0; c < cams.size(); ++c) {
      const bool shading = (c % 2) == 0;
      SCOPED_TRACE(std::string(dtype_name(dtype_of(vol))) + " " + cams[c].name + (shading ? " shading" : ""));
      RenderOptions o = options(Device::Cpu, shading, 0.99);
      o.skip = Skip::Macrocell;
      o.brick = c == 1 ? 4 : 8;
      RenderStats sc, sg, sp;
      Image ci = render_cpu(vol, tf, cams[c].cam, o, &sc);
      o.device = Device::Cuda;
      Image gi = render_gpu(vol, tf, cams[c].cam, o, &sg);
      EXPECT_EQ(sg.skip, "macrocell");
      EXPECT_EQ(sc.transparent_bricks, sg.transparent_bricks);
      EXPECT_GT(sg.transparent_bricks, 0.0);
      ImageError e = compare_images(ci, gi, true);
      EXPECT_LE(e.rmse, 1e-4);
      EXPECT_LE(e.max_abs, 2e-3);
      EXPECT_TRUE(within(sc.samples, sg.samples, 1e-3)) << sc.samples << " vs " << sg.samples;
      o.skip = Skip::None;
      Image pi = render_gpu(vol, tf, cams[c].cam, o, &sp);
      ImageError ep = compare_images(pi, gi, true);
      EXPECT_LE(ep.max_abs, 2e-3) << "macrocell vs plain on the GPU";
      EXPECT_LT(sg.samples, sp.samples);
    }
  }
  // Reference path, one case.
  const AnyVolume vol = u16_volume();
  RenderOptions o = options(Device::Cpu, true, 0.99);
  o.skip = Skip::Macrocell;
  o.reference = true;
  const Camera cam = cameras(2)[0].cam;
  RenderStats sc, sg;
  Image ci = render_cpu(vol, tf, cam, o, &sc);
  o.device = Device::Cuda;
  Image gi = render_gpu(vol, tf, cam, o, &sg);
  ImageError e = compare_images(ci, gi, true);
  EXPECT_LE(e.rmse, 1e-6);
  EXPECT_TRUE(within(sc.samples, sg.samples, 1e-3)) << sc.samples << " vs " << sg.samples;
}

// --skip leap: the integrated leap volume of a piecewise-constant phantom on both drivers.
TEST(GpuRender, LeapMatchesCpu) {
  HPV_REQUIRE_GPU();
  AnyVolume src = make_synthetic("shepp-logan?n=64");
  LeapParams lp;
  const LeapVolume lv = build_leap_volume(src, lp);
  const TransferFunction tf = transfer_function_preset("ct-bone");
  const Grid& g = lv.grid;
  std::vector<Camera> cams = {orbit_camera(g.box_min(), g.box_max(), 30, 20, 0, 96, 64),
                              orbit_camera(g.box_min(), g.box_max(), -100, 60, 0, 64, 80)};
  std::uint64_t total_leaps = 0;
  for (std::size_t c = 0; c < cams.size(); ++c) {
    for (bool shading : {false, true}) {
      for (bool reference : {false, true}) {
        SCOPED_TRACE("camera " + std::to_string(c) + (shading ? " shading" : "") + (reference ? " reference" : ""));
        RenderOptions o = options(Device::Cpu, shading, 0.99);
        o.reference = reference;
        RenderStats sc, sg;
        Image ci = render_leap_cpu(lv, tf, cams[c], o, &sc);
        o.device = Device::Cuda;
        Image gi = render_leap_gpu(lv, tf, cams[c], o, &sg);
        EXPECT_EQ(sg.skip, "leap");
        ImageError e = compare_images(ci, gi, true);
        EXPECT_LE(e.rmse, reference ? 1e-6 : 1e-4);
        EXPECT_LE(e.max_abs, reference ? 1e-5 : 2e-3);
        EXPECT_TRUE(within(sc.samples, sg.samples, 1e-3)) << sc.samples << " vs " << sg.samples;
        EXPECT_TRUE(within(sc.leaps, sg.leaps, 1e-3)) << sc.leaps << " vs " << sg.leaps;
        EXPECT_NEAR(sc.leap_length, sg.leap_length, 1e-3 * std::max(1.0, sc.leap_length));
        total_leaps += sg.leaps;
      }
    }
  }
  // (Whether the integrator leaps at all is its business, not the driver's: only report it.)
  std::printf("[ gpu      ] leap path: %llu leaps taken on the GPU over all cases\n", (unsigned long long)total_leaps);
  // A plain volume with --skip leap is refused as on the CPU.
  RenderOptions o = options(Device::Cuda, false, 0.99);
  o.skip = Skip::Leap;
  EXPECT_THROW(render_gpu(src, tf, cams[0], o), InputError);
}

// The dispatcher picks the GPU for --device cuda and auto, and the stats name it.
TEST(GpuRender, DispatchAndStats) {
  HPV_REQUIRE_GPU();
  std::string why;
  ASSERT_TRUE(gpu_available(&why));
  const AnyVolume vol = u8_volume();
  const TransferFunction tf = test_tf();
  const Camera cam = cameras()[1].cam;
  RenderStats s1, s2, s3;
  Image a = render_gpu(vol, tf, cam, options(Device::Cuda, false, 0.99), &s1);
  Image b = render_volume(vol, tf, cam, options(Device::Cuda, false, 0.99), &s2);
  Image c = render_volume(vol, tf, cam, options(Device::Auto, false, 0.99), &s3);
  EXPECT_EQ(a.rgba, b.rgba);  // deterministic: same inputs, same kernel
  EXPECT_EQ(a.rgba, c.rgba);
  EXPECT_FALSE(s1.device.empty());
  EXPECT_EQ(s1.device, s3.device);
  EXPECT_NE(why.find(s1.device), std::string::npos) << why;
  EXPECT_EQ(s1.samples, s2.samples);
  EXPECT_GT(s1.seconds_setup, 0.0);
  std::printf("[ gpu      ] %s\n", why.c_str());
}

// (d) Absurd sizes fail cleanly with a message, and the device stays usable afterwards.
TEST(GpuRender, AbsurdSizesFailCleanly) {
  HPV_REQUIRE_GPU();
  const AnyVolume vol = u8_volume();
  const TransferFunction tf = test_tf();
  Camera cam = cameras()[0].cam;
  Camera huge = cam;
  huge.width = huge.height = 100000;
  try {
    render_gpu(vol, tf, huge, options(Device::Cuda, false, 0.99));
    ADD_FAILURE() << "a 100000x100000 image was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("image size"), std::string::npos) << e.what();
  }
  // A volume whose data does not fill its grid is refused before anything is uploaded.
  Volume<std::uint8_t> bad = std::get<Volume<std::uint8_t>>(vol);
  bad.data.resize(bad.data.size() / 2);
  EXPECT_THROW(render_gpu(AnyVolume(bad), tf, cam, options(Device::Cuda, false, 0.99)), InputError);
  RenderStats before;
  Image ok1 = render_gpu(vol, tf, cam, options(Device::Cuda, false, 0.99), &before);
#ifdef HPV_HAVE_CUDA
  // Out of device memory: 1 PiB cannot be allocated on any current GPU.
  try {
    gpu::DeviceBuffer b(std::size_t(1) << 50, "a 1 PiB test buffer");
    ADD_FAILURE() << "1 PiB of device memory was allocated";
  } catch (const InputError& e) {
    ADD_FAILURE() << "out of memory must not be an input error: " << e.what();
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("out of device memory"), std::string::npos) << m;
    EXPECT_NE(m.find("1 PiB test buffer"), std::string::npos) << m;
    std::printf("[ gpu      ] %s\n", m.c_str());
  }
#endif
  // Still usable, with the same result.
  RenderStats after;
  Image ok2 = render_gpu(vol, tf, cam, options(Device::Cuda, false, 0.99), &after);
  EXPECT_EQ(ok1.rgba, ok2.rgba);
  EXPECT_EQ(before.samples, after.samples);
}

// Without a GPU the driver says so clearly (this runs on machines without one).
TEST(GpuAvailability, ReasonIsGiven) {
  std::string why;
  bool ok = gpu_available(&why);
  EXPECT_FALSE(why.empty());
  if (!ok) {
    const AnyVolume vol = u8_volume();
    try {
      render_gpu(vol, test_tf(), cameras()[0].cam, options(Device::Cuda, false, 0.99));
      ADD_FAILURE() << "render_gpu ran without a GPU";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("cuda"), std::string::npos) << e.what();
    }
    // auto falls back to the CPU.
    RenderStats s;
    render_volume(vol, test_tf(), cameras()[0].cam, options(Device::Auto, false, 0.99), &s);
    EXPECT_EQ(s.device.rfind("cpu", 0), 0u) << s.device;
  }
  std::printf("[ gpu      ] gpu_available: %s: %s\n", ok ? "yes" : "no", why.c_str());
}

// ------------------------------------------------------------------ benchmark (HPV_GPU_BENCH=1)

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

AnyVolume to_u8(const Volume<float>& f) {
  Volume<std::uint8_t> v;
  v.grid = f.grid;
  v.data.resize(f.data.size());
  const double lo = f.min_value, hi = f.max_value;
#pragma omp parallel for
  for (std::int64_t i = 0; i < std::int64_t(f.data.size()); ++i)
    v.data[i] = std::uint8_t(std::lround(255.0 * (f.data[i] - lo) / (hi - lo)));
  v.value_scale = (hi - lo) / 255.0;
  v.value_offset = lo;
  finalize_volume(v, "u8 bench volume");
  return v;
}

// The brief's figure: Marschner-Lobb 512^3, 1024x1024, step 0.5, shading off, ert 0.99, the
// default preset (mostly semi-transparent). Through render_gpu, kernel time from cudaEvents.
TEST(GpuBench, MarschnerLobb512) {
  const char* on = std::getenv("HPV_GPU_BENCH");
  if (!on || std::string(on) != "1") GTEST_SKIP() << "set HPV_GPU_BENCH=1 to run the GPU benchmark";
  HPV_REQUIRE_GPU();
  const int n = std::getenv("HPV_GPU_BENCH_N") ? std::atoi(std::getenv("HPV_GPU_BENCH_N")) : 512;
  const int reps = std::getenv("HPV_GPU_BENCH_QUICK") ? 1 : 5;
  AnyVolume f32 = make_synthetic("marschner-lobb?n=" + std::to_string(n));
  AnyVolume u8 = to_u8(std::get<Volume<float>>(f32));
  const Grid& g = grid_of(f32);
  const Camera cam = orbit_camera(g.box_min(), g.box_max(), 30, 20, 0, 1024, 1024);
  const TransferFunction tf = transfer_function_preset("default");
  std::vector<std::string> shapes = {"16x8,shared", "16x16,shared", "32x8,shared", "8x16,shared",
                                     "16x8,global", "16x16,global", "32x4,global", "8x8,global"};
  // HPV_GPU_BENCH_QUICK=1: one shape, f32 unshaded only (e.g. under a profiler).
  const bool quick = std::getenv("HPV_GPU_BENCH_QUICK") && std::string(std::getenv("HPV_GPU_BENCH_QUICK")) == "1";
  if (quick) shapes.resize(1);
  std::printf("%-6s %-10s %-14s %12s %12s %10s %10s\n", "dtype", "shading", "launch", "samples", "kernel_ms",
              "Gsamples/s", "setup_s");
  struct Vol {
    const char* name;
    const AnyVolume* v;
  };
  Image ref_gpu;
  RenderStats ref_stats;
  for (Vol vv : {Vol{"f32", &f32}, Vol{"u8", &u8}}) {
    if (quick && std::string(vv.name) != "f32") continue;
    for (bool shading : {false, true}) {
      if (quick && shading) continue;
      for (const std::string& shape : shapes) {
        if (shading && shape != shapes[0] && shape != shapes[4]) continue;  // shading: two shapes only
        const ScopedEnv launch("HPV_CUDA_LAUNCH", shape);
        std::vector<double> t;
        RenderStats s;
        Image img;
        for (int r = 0; r < reps; ++r) {
          img = render_gpu(*vv.v, tf, cam, options(Device::Cuda, shading, 0.99, 0.5), &s);
          t.push_back(s.seconds_render);
        }
        const double ms = median(t) * 1e3;
        std::printf("%-6s %-10s %-14s %12llu %12.3f %10.2f %10.3f\n", vv.name, shading ? "on" : "off", shape.c_str(),
                    (unsigned long long)s.samples, ms, s.samples / (ms * 1e-3) * 1e-9, s.seconds_setup);
        if (std::string(vv.name) == "f32" && !shading && shape == shapes[0]) {
          ref_gpu = img;
          ref_stats = s;
        }
      }
    }
  }
  if (quick) return;
  {
    // --skip macrocell on the same frame (default shape).
    RenderOptions o = options(Device::Cuda, false, 0.99, 0.5);
    o.skip = Skip::Macrocell;
    std::vector<double> t;
    RenderStats s;
    for (int r = 0; r < reps; ++r) {
      render_gpu(f32, tf, cam, o, &s);
      t.push_back(s.seconds_render);
    }
    const double ms = median(t) * 1e3;
    std::printf("%-6s %-10s %-14s %12llu %12.3f %10.2f %10.3f  (--skip macrocell, %.0f%% bricks transparent)\n",
                "f32", "off", "default", (unsigned long long)s.samples, ms, s.samples / (ms * 1e-3) * 1e-9,
                s.seconds_setup, 100 * s.transparent_bricks);
  }
  // The same frame on the CPU (all cores of this machine), for agreement at scale and the CPU rate.
  RenderStats sc;
  Image ci = render_cpu(f32, tf, cam, options(Device::Cpu, false, 0.99, 0.5), &sc);
  ImageError e = compare_images(ci, ref_gpu, true);
  std::printf("cpu f32 unshaded: %llu samples, %.3f s, %.3f Gsamples/s (%s)\n", (unsigned long long)sc.samples,
              sc.seconds_render, sc.samples_per_second() * 1e-9, sc.device.c_str());
  std::printf("gpu device: %s; cpu-vs-gpu f32 %dx%d: RMSE %.3g, max %.3g; samples cpu %llu gpu %llu\n",
              ref_stats.device.c_str(), cam.width, cam.height, e.rmse, e.max_abs, (unsigned long long)sc.samples,
              (unsigned long long)ref_stats.samples);
  EXPECT_LE(e.rmse, 1e-4);
  EXPECT_TRUE(within(sc.samples, ref_stats.samples, 1e-3));
}

}  // namespace
}  // namespace hpv
