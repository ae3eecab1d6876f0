// Camera and ray math (camera.h) and camera paths (camera_path.h).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/camera_path.h"
#include "core/error.h"
#include "support/run_tool.h"

namespace hpv {
namespace {

constexpr double kDeg = M_PI / 180.0;

// The camera frame computed here, independently of make_raygen.
struct Frame {
  Vec3d forward, right, up;
};
Frame frame_of(const Camera& c) {
  Vec3d f = normalize(c.center - c.eye);
  Vec3d u = normalize(c.up - f * dot(c.up, f));  // Gram-Schmidt
  return {f, cross(f, u), u};
}

Camera oblique_camera(int w, int h, Projection p = Projection::Perspective) {
  Camera c;
  c.projection = p;
  c.eye = {3.0, -4.0, 2.5};
  c.center = {0.3, 0.2, -0.1};
  c.up = {0.1, 0.2, 1.0};
  c.fovy_deg = 40;
  c.ortho_height = 3;
  c.width = w;
  c.height = h;
  return c;
}

std::string error_of(const Camera& c) {
  try {
    c.validate("cam.json");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

void expect_near(Vec3d a, Vec3d b, double tol, const std::string& what = "") {
  EXPECT_NEAR(a.x, b.x, tol) << what;
  EXPECT_NEAR(a.y, b.y, tol) << what;
  EXPECT_NEAR(a.z, b.z, tol) << what;
}

// ------------------------------------------------------------------ ray generation

TEST(CameraRayGen, CentreRayPointsAtCenter) {
  for (auto size : {std::pair<int, int>{63, 47}, {64, 48}, {2, 2}}) {
    Camera c = oblique_camera(size.first, size.second);
    RayGen<double> g = make_raygen<double>(c);
    Vec3d want = normalize(c.center - c.eye), sum, o, d;
    // Odd sizes have a centre pixel; even ones average the 2x2 central pixels.
    int x0 = (c.width - 1) / 2, x1 = c.width / 2, y0 = (c.height - 1) / 2, y1 = c.height / 2;
    for (int y : {y0, y1})
      for (int x : {x0, x1}) {
        g.ray(x, y, &o, &d);
        EXPECT_NEAR(length(d), 1.0, 1e-14);
        expect_near(o, c.eye, 0, "perspective rays start at the eye");
        sum = sum + d;
      }
    expect_near(normalize(sum), want, 1e-14, std::to_string(c.width));
  }
}

TEST(CameraRayGen, OrthographicCentreRayIsTheViewAxis) {
  for (auto size : {std::pair<int, int>{63, 47}, {64, 48}}) {
    Camera c = oblique_camera(size.first, size.second, Projection::Orthographic);
    RayGen<double> g = make_raygen<double>(c);
    Vec3d osum, o, d;
    for (int y : {(c.height - 1) / 2, c.height / 2})
      for (int x : {(c.width - 1) / 2, c.width / 2}) {
        g.ray(x, y, &o, &d);
        osum = osum + o * 0.25;
      }
    expect_near(osum, c.eye, 1e-13);
    expect_near(d, normalize(c.center - c.eye), 1e-15);
  }
}

// Image-plane coordinates (at distance 1 along forward) of a perspective ray.
double plane_coord(Vec3d d, Vec3d forward, Vec3d axis) { return dot(d, axis) / dot(d, forward); }

TEST(CameraRayGen, PerspectiveRaysThroughPixelCornersSubtendFovy) {
  // Odd width: the middle column has no horizontal offset. Row centres are evenly spaced on the
  // image plane, so the outer pixel edges lie half a pitch beyond the outer centres.
  for (double fovy : {10.0, 40.0, 90.0, 150.0}) {
    Camera c = oblique_camera(41, 30);
    c.fovy_deg = fovy;
    Frame fr = frame_of(c);
    RayGen<double> g = make_raygen<double>(c);
    Vec3d o, top, bottom, left, right;
    g.ray(20, 0, &o, &top);
    g.ray(20, c.height - 1, &o, &bottom);
    double vt = plane_coord(top, fr.forward, fr.up), vb = plane_coord(bottom, fr.forward, fr.up);
    double pitch = (vt - vb) / (c.height - 1);
    double span = std::atan(vt + pitch / 2) - std::atan(vb - pitch / 2);
    EXPECT_NEAR(span, fovy * kDeg, 1e-12) << fovy;
    EXPECT_NEAR(plane_coord(top, fr.forward, fr.right), 0.0, 1e-14);
    // Horizontally the half extent is tan(fovy/2) * aspect.
    g.ray(0, 15, &o, &left);
    g.ray(c.width - 1, 15, &o, &right);
    double ul = plane_coord(left, fr.forward, fr.right), ur = plane_coord(right, fr.forward, fr.right);
    double hp = (ur - ul) / (c.width - 1);
    EXPECT_NEAR(ur + hp / 2, std::tan(fovy * kDeg / 2) * 41.0 / 30.0, 1e-12);
    EXPECT_NEAR(ul - hp / 2, -std::tan(fovy * kDeg / 2) * 41.0 / 30.0, 1e-12);
  }
}

TEST(CameraRayGen, OrthographicRaysAreParallelAndSpanOrthoHeight) {
  Camera c = oblique_camera(40, 25, Projection::Orthographic);
  Frame fr = frame_of(c);
  RayGen<double> g = make_raygen<double>(c);
  Vec3d o, d, o_top, o_bottom, o_left, o_right;
  for (int y = 0; y < c.height; y += 6)
    for (int x = 0; x < c.width; x += 7) {
      g.ray(x, y, &o, &d);
      expect_near(d, fr.forward, 1e-15, "parallel");
      EXPECT_NEAR(dot(o - c.eye, fr.forward), 0.0, 1e-14) << "origins on the eye plane";
    }
  g.ray(3, 0, &o_top, &d);
  g.ray(3, c.height - 1, &o_bottom, &d);
  double pitch = dot(o_top - o_bottom, fr.up) / (c.height - 1);
  EXPECT_NEAR(dot(o_top - o_bottom, fr.up) + pitch, c.ortho_height, 1e-13);
  EXPECT_NEAR(dot(o_top - o_bottom, fr.right), 0.0, 1e-14);
  g.ray(0, 4, &o_left, &d);
  g.ray(c.width - 1, 4, &o_right, &d);
  double hpitch = dot(o_right - o_left, fr.right) / (c.width - 1);
  EXPECT_NEAR(dot(o_right - o_left, fr.right) + hpitch, c.ortho_height * 40.0 / 25.0, 1e-13);
  EXPECT_NEAR(pitch, hpitch, 1e-14);  // square pixels
}

TEST(CameraRayGen, RowZeroIsTopAndColumnZeroIsLeft) {
  for (Projection p : {Projection::Perspective, Projection::Orthographic}) {
    Camera c = oblique_camera(16, 12, p);
    Frame fr = frame_of(c);
    RayGen<double> g = make_raygen<double>(c);
    // Height above the view axis: the direction's for perspective, the origin's for ortho.
    auto height = [&](int x, int y) {
      Vec3d o, d;
      g.ray(x, y, &o, &d);
      return p == Projection::Perspective ? dot(d, fr.up) : dot(o - c.eye, fr.up);
    };
    auto side = [&](int x, int y) {
      Vec3d o, d;
      g.ray(x, y, &o, &d);
      return p == Projection::Perspective ? dot(d, fr.right) : dot(o - c.eye, fr.right);
    };
    for (int x : {0, 7, 15}) {
      for (int y = 1; y < c.height; ++y) EXPECT_LT(height(x, y), height(x, y - 1)) << x << "," << y;
      EXPECT_GT(height(x, 0), 0.0);
    }
    for (int y : {0, 11})
      for (int x = 1; x < c.width; ++x) EXPECT_GT(side(x, y), side(x - 1, y));
    // Right is forward x up: looking along +y with +z up, +x is on the right (no mirroring).
    Camera s;
    Frame fs = frame_of(s);
    expect_near(fs.right, Vec3d(1, 0, 0), 1e-15);
    RayGen<double> gs = make_raygen<double>(s);
    expect_near(Vec3d(gs.right), Vec3d(1, 0, 0), 1e-15);
  }
}

TEST(CameraRayGen, FloatAndDoubleAgree) {
  Camera c = oblique_camera(33, 21);
  RayGen<float> gf = make_raygen<float>(c);
  RayGen<double> gd = make_raygen<double>(c);
  for (int y : {0, 10, 20})
    for (int x : {0, 16, 32}) {
      Vec3f of, df;
      Vec3d od, dd;
      gf.ray(x, y, &of, &df);
      gd.ray(x, y, &od, &dd);
      expect_near(Vec3d(df), dd, 1e-6);
      expect_near(Vec3d(of), od, 1e-6);
    }
}

// ------------------------------------------------------------------ ray/box intersection

// First and last t in [0, tmax] (step dt) at which the ray point lies in the box; false if none.
bool march(Vec3d o, Vec3d d, Vec3d lo, Vec3d hi, double tmax, double dt, double* first, double* last) {
  bool any = false;
  for (long s = 0; s * dt <= tmax; ++s) {
    double t = s * dt;
    Vec3d p = o + d * t;
    bool in = p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y && p.z >= lo.z && p.z <= hi.z;
    if (!in) continue;
    if (!any) *first = t;
    *last = t;
    any = true;
  }
  return any;
}

TEST(CameraIntersectBox, ObliqueRaysMatchADenseMarch) {
  const Vec3d lo(-0.7, -0.4, -1.1), hi(1.3, 0.9, 0.6);
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> u(-1, 1);
  const double dt = 2e-4, tmax = 12;
  int hits = 0, misses = 0;
  for (int r = 0; r < 200; ++r) {
    Vec3d o(3 * u(rng), 3 * u(rng), 3 * u(rng));
    // Aim half the rays near the box so that both outcomes are common.
    Vec3d target = r % 2 ? Vec3d(1.5 * u(rng), 1.5 * u(rng), 1.5 * u(rng)) : Vec3d(u(rng), u(rng), u(rng)) * 4.0;
    Vec3d d = normalize(target - o);
    double t0 = -1, t1 = -1, first = 0, last = 0;
    bool hit = intersect_box(o, d, lo, hi, &t0, &t1);
    bool marched = march(o, d, lo, hi, tmax, dt, &first, &last);
    if (marched && last - first > 2 * dt) {  // a clear hit (not a graze shorter than the step)
      ++hits;
      ASSERT_TRUE(hit) << r;
      EXPECT_NEAR(t0, first, dt * 1.01) << r;
      EXPECT_NEAR(t1, last, dt * 1.01) << r;
      // Float agrees with double.
      float f0, f1;
      ASSERT_TRUE(intersect_box(Vec3f(o), Vec3f(d), Vec3f(lo), Vec3f(hi), &f0, &f1));
      EXPECT_NEAR(f0, t0, 1e-5);
      EXPECT_NEAR(f1, t1, 1e-5);
    } else if (!marched) {
      ++misses;
      EXPECT_FALSE(hit) << r << " t0=" << t0 << " t1=" << t1;
    }
  }
  EXPECT_GT(hits, 40);
  EXPECT_GT(misses, 40);
}

TEST(CameraIntersectBox, ZeroDirectionComponentsGiveNoNaN) {
  const Vec3d lo(0, 0, 0), hi(1, 2, 3);
  double t0 = -1, t1 = -1;
  // Along z, inside the xy footprint.
  ASSERT_TRUE(intersect_box(Vec3d(0.5, 1.0, -2.0), Vec3d(0, 0, 1), lo, hi, &t0, &t1));
  EXPECT_DOUBLE_EQ(t0, 2.0);
  EXPECT_DOUBLE_EQ(t1, 5.0);
  // Negative zeros count as zero.
  ASSERT_TRUE(intersect_box(Vec3d(0.5, 1.0, 5.0), Vec3d(-0.0, -0.0, -1), lo, hi, &t0, &t1));
  EXPECT_DOUBLE_EQ(t0, 2.0);
  EXPECT_DOUBLE_EQ(t1, 5.0);
  // Along x, on the boundary plane y = 2 (boundary points are inside the box).
  ASSERT_TRUE(intersect_box(Vec3d(-1.0, 2.0, 1.5), Vec3d(1, 0, 0), lo, hi, &t0, &t1));
  EXPECT_DOUBLE_EQ(t0, 1.0);
  EXPECT_DOUBLE_EQ(t1, 2.0);
  // Along y but outside in x: a miss, whatever t0/t1 hold.
  EXPECT_FALSE(intersect_box(Vec3d(1.5, -1.0, 1.0), Vec3d(0, 1, 0), lo, hi, &t0, &t1));
  // Float, two zero components, from inside.
  float f0 = -1, f1 = -1;
  ASSERT_TRUE(intersect_box(Vec3f(0.25f, 0.5f, 1.0f), Vec3f(0, 0, -1), Vec3f(lo), Vec3f(hi), &f0, &f1));
  EXPECT_FALSE(std::isnan(f0) || std::isnan(f1));
  EXPECT_EQ(f0, 0.0f);
  EXPECT_EQ(f1, 1.0f);
}

TEST(CameraIntersectBox, RaysStartingInsideBeginAtZero) {
  const Vec3d lo(-1, -1, -1), hi(1, 1, 1);
  double t0 = -1, t1 = -1;
  Vec3d d = normalize(Vec3d(1, 2, -0.5));
  ASSERT_TRUE(intersect_box(Vec3d(0.2, 0.1, 0.3), d, lo, hi, &t0, &t1));
  EXPECT_EQ(t0, 0.0);
  // Exit through y = 1 (the dominant component): t = (1 - 0.1) / d.y.
  EXPECT_NEAR(t1, 0.9 / d.y, 1e-15);
}

TEST(CameraIntersectBox, MissesAreReported) {
  const Vec3d lo(-1, -1, -1), hi(1, 1, 1);
  double t0, t1;
  EXPECT_FALSE(intersect_box(Vec3d(0, -3, 0), Vec3d(0, -1, 0), lo, hi, &t0, &t1));  // box behind
  EXPECT_FALSE(intersect_box(Vec3d(0, -3, 1.5), Vec3d(0, 1, 0), lo, hi, &t0, &t1));  // passes above
  EXPECT_FALSE(intersect_box(Vec3d(-3, -3, 0), normalize(Vec3d(1, 0.2, 0)), lo, hi, &t0, &t1));
  EXPECT_TRUE(intersect_box(Vec3d(-3, -3, 0), normalize(Vec3d(1, 1, 0)), lo, hi, &t0, &t1));
}

// ------------------------------------------------------------------ orbit_camera

TEST(CameraOrbit, StraightUpAndDownAreNotDegenerate) {
  const Vec3d lo(0, 0, 0), hi(2, 1, 1);
  for (double el : {90.0, -90.0})
    for (double az : {0.0, 37.0, 180.0, -90.0}) {
      Camera c = orbit_camera(lo, hi, az, el, 0, 64, 48);
      EXPECT_NO_THROW(c.validate("orbit")) << az << " " << el;
      Frame fr = frame_of(c);
      expect_near(fr.forward, Vec3d(0, 0, el > 0 ? -1 : 1), 1e-12);
      EXPECT_NEAR(dot(normalize(c.up), fr.forward), 0.0, 1e-12);
      RayGen<double> g = make_raygen<double>(c);
      Vec3d o, d;
      g.ray(0, 0, &o, &d);
      EXPECT_TRUE(std::isfinite(d.x) && std::isfinite(d.y) && std::isfinite(d.z));
    }
}

TEST(CameraOrbit, AzimuthZeroLooksAlongPlusY) {
  Camera c = orbit_camera(Vec3d(-1, -1, -1), Vec3d(1, 1, 1), 0, 0, 3, 32, 32);
  expect_near(frame_of(c).forward, Vec3d(0, 1, 0), 1e-15);
  EXPECT_NEAR(length(c.eye - c.center), 3 * std::sqrt(3.0), 1e-12);  // dist in sphere radii
  Camera e = orbit_camera(Vec3d(-1, -1, -1), Vec3d(1, 1, 1), 90, 30, 3, 32, 32);
  EXPECT_GT(e.eye.x, 0);  // azimuth 90 stands on +x
  EXPECT_NEAR(std::asin((e.eye.z - e.center.z) / length(e.eye - e.center)), 30 * kDeg, 1e-12);
}

TEST(CameraOrbit, BoundingSphereFitsTheView) {
  const Vec3d lo(-0.5, 0.2, -2.0), hi(1.5, 0.7, 0.4);
  const double radius = 0.5 * length(hi - lo);
  for (auto size : {std::pair<int, int>{64, 64}, {200, 100}, {100, 200}})
    for (double el : {-90.0, -30.0, 0.0, 45.0, 90.0})
      for (double az : {0.0, 123.0, 250.0}) {
        Camera c = orbit_camera(lo, hi, az, el, 0, size.first, size.second, 35);
        c.validate("orbit");
        RayGen<double> g = make_raygen<double>(c);
        double d = length(c.eye - c.center);
        double angular = std::asin(radius / d);
        // The sphere's silhouette must fit within the narrower half field of view, tightly.
        double half_v = std::atan(double(g.half_h)), half_h = std::atan(double(g.half_w));
        double narrow = std::min(half_v, half_h);
        EXPECT_LE(angular, narrow) << az << " " << el << " " << size.first;
        EXPECT_GT(angular, 0.95 * narrow);
        // Hence every box corner projects inside the image.
        Frame fr = frame_of(c);
        for (int k = 0; k < 8; ++k) {
          Vec3d p(k & 1 ? hi.x : lo.x, k & 2 ? hi.y : lo.y, k & 4 ? hi.z : lo.z);
          Vec3d v = p - c.eye;
          ASSERT_GT(dot(v, fr.forward), 0);
          EXPECT_LE(std::fabs(dot(v, fr.right) / dot(v, fr.forward)), g.half_w);
          EXPECT_LE(std::fabs(dot(v, fr.up) / dot(v, fr.forward)), g.half_h);
        }
      }
}

// ------------------------------------------------------------------ Camera::validate

TEST(CameraValidate, RefusesDegenerateCameras) {
  Camera ok;
  EXPECT_EQ(error_of(ok), "");
  struct Case {
    void (*change)(Camera&);
    const char* expect;
  };
  const Case cases[] = {
      {[](Camera& c) { c.eye = c.center; }, "coincide"},
      {[](Camera& c) { c.up = c.center - c.eye; }, "parallel"},
      {[](Camera& c) { c.up = (c.eye - c.center) * 3.0; }, "parallel"},
      {[](Camera& c) { c.up = Vec3d(0, 0, 0); }, "zero"},
      {[](Camera& c) { c.fovy_deg = 0; }, "fovy_deg"},
      {[](Camera& c) { c.fovy_deg = 180; }, "fovy_deg"},
      {[](Camera& c) { c.fovy_deg = -10; }, "fovy_deg"},
      {[](Camera& c) { c.width = 0; }, "image size"},
      {[](Camera& c) { c.height = 0; }, "image size"},
      {[](Camera& c) { c.width = 40000; }, "image size"},
      {[](Camera& c) { c.eye.x = std::numeric_limits<double>::quiet_NaN(); }, "finite"},
      {[](Camera& c) {
         c.projection = Projection::Orthographic;
         c.ortho_height = 0;
       },
       "ortho_height"},
  };
  for (const Case& k : cases) {
    Camera c;
    k.change(c);
    std::string msg = error_of(c);
    EXPECT_EQ(msg.rfind("cam.json: ", 0), 0u) << msg;
    EXPECT_NE(msg.find(k.expect), std::string::npos) << k.expect << " -> " << msg;
  }
  // fovy does not matter for orthographic cameras.
  Camera o;
  o.projection = Projection::Orthographic;
  o.fovy_deg = 0;
  EXPECT_EQ(error_of(o), "");
}

TEST(CameraJson, RoundTripsAndRefusesBadInput) {
  Camera c = oblique_camera(320, 200, Projection::Orthographic);
  Camera r = parse_camera(camera_to_json(c), "rt");
  EXPECT_EQ(r.projection, c.projection);
  expect_near(r.eye, c.eye, 0);
  expect_near(r.center, c.center, 0);
  expect_near(r.up, c.up, 0);
  EXPECT_EQ(r.ortho_height, c.ortho_height);
  EXPECT_EQ(r.width, 320);
  EXPECT_EQ(r.height, 200);
  EXPECT_THROW(parse_camera("{\"eye\": [0, 0]", "x"), InputError);
  EXPECT_THROW(parse_camera("{\"center\": [0, 0, 0]}", "x"), InputError);  // no eye
  EXPECT_THROW(parse_camera("{\"eye\": [0,-4,0], \"center\": [0,0,0], \"projection\": \"fish\"}", "x"),
               InputError);
  EXPECT_THROW(parse_camera("{\"eye\": [0,0,0], \"center\": [0,0,0]}", "x"), InputError);
}

// ------------------------------------------------------------------ camera paths

std::string path_error(const std::string& json) {
  try {
    CameraPath::parse(json, "path.json");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

const char* kLookat = R"({"mode": "lookat", "width": 64, "height": 32, "keyframes": [
  {"t": 0, "eye": [0, -4, 0], "center": [0, 0, 0], "up": [0, 0, 1], "fovy_deg": 30},
  {"t": 2, "eye": [4, 0, 2], "center": [1, 1, 0], "up": [0, 1, 1], "fovy_deg": 50},
  {"t": 3, "eye": [4, 4, 4], "center": [1, 1, 1], "fovy_deg": 20}]})";

TEST(CameraPathLookat, KeyframesAreReproducedAtTheirTimes) {
  CameraPath p = CameraPath::parse(kLookat, "lookat");
  EXPECT_EQ(p.t_begin(), 0.0);
  EXPECT_EQ(p.t_end(), 3.0);
  for (const CameraKeyframe& k : p.keyframes()) {
    Camera c = p.at(k.t);
    expect_near(c.eye, k.eye, 0);
    expect_near(c.center, k.center, 0);
    expect_near(c.up, k.up, 0);
    EXPECT_EQ(c.fovy_deg, k.fovy_deg);
    EXPECT_EQ(c.width, 64);
    EXPECT_EQ(c.height, 32);
  }
  expect_near(p.keyframes()[2].up, Vec3d(0, 0, 1), 0);  // the default up
}

TEST(CameraPathLookat, MidpointInterpolatesLinearly) {
  CameraPath p = CameraPath::parse(kLookat, "lookat");
  Camera c = p.at(1.0);  // half way between keyframes 0 and 1
  expect_near(c.eye, Vec3d(2, -2, 1), 1e-15);
  expect_near(c.center, Vec3d(0.5, 0.5, 0), 1e-15);
  expect_near(c.up, normalize(Vec3d(0, 0.5, 1)), 1e-15);
  EXPECT_NEAR(length(c.up), 1.0, 1e-15);
  EXPECT_NEAR(c.fovy_deg, 40, 1e-12);
  Camera q = p.at(2.25);  // a quarter of the way from keyframe 1 to 2
  expect_near(q.eye, Vec3d(4, 1, 2.5), 1e-14);
  EXPECT_NEAR(q.fovy_deg, 42.5, 1e-12);
}

TEST(CameraPathLookat, TimesOutsideTheRangeClamp) {
  CameraPath p = CameraPath::parse(kLookat, "lookat");
  expect_near(p.at(-5).eye, Vec3d(0, -4, 0), 0);
  expect_near(p.at(1e9).eye, Vec3d(4, 4, 4), 0);
  expect_near(p.at(-std::numeric_limits<double>::infinity()).eye, Vec3d(0, -4, 0), 0);
  EXPECT_THROW(p.at(std::nan("")), InputError);
}

TEST(CameraPathLookat, SampleSpansTheRangeInclusive) {
  CameraPath p = CameraPath::parse(kLookat, "lookat");
  std::vector<Camera> s = p.sample(7);
  ASSERT_EQ(s.size(), 7u);
  for (int f = 0; f < 7; ++f) expect_near(s[f].eye, p.at(3.0 * f / 6).eye, 1e-12, std::to_string(f));
  expect_near(s.back().eye, p.keyframes().back().eye, 0);
  std::vector<Camera> one = p.sample(1);
  ASSERT_EQ(one.size(), 1u);
  expect_near(one[0].eye, p.keyframes()[0].eye, 0);
  EXPECT_THROW(p.sample(0), InputError);
}

TEST(CameraPathLookat, SingleKeyframeIsAConstantPath) {
  CameraPath p = CameraPath::parse(R"({"keyframes": [{"t": 5, "eye": [1, 2, 3], "center": [0, 0, 0]}]})", "one");
  EXPECT_EQ(p.t_begin(), 5.0);
  EXPECT_EQ(p.t_end(), 5.0);
  EXPECT_EQ(p.mode(), CameraPathMode::LookAt);
  for (const Camera& c : p.sample(3)) expect_near(c.eye, Vec3d(1, 2, 3), 0);
}

// Orbit parameters of a camera about its center, in orbit_camera's convention.
struct Orbit {
  double radius, az_deg, el_deg;
};
Orbit orbit_of(const Camera& c) {
  Vec3d d = c.eye - c.center;
  double r = length(d);
  return {r, std::atan2(d.x, -d.y) / kDeg, std::asin(d.z / r) / kDeg};
}

TEST(CameraPathOrbit, EyeStaysOnTheInterpolatedOrbit) {
  // Radius 4 about the origin -> radius 8 about (1, 0, 0.5); azimuth 0 -> 120, elevation 10 -> 40.
  auto eye = [](Vec3d c, double r, double az, double el) {
    return c + Vec3d(std::sin(az * kDeg) * std::cos(el * kDeg), -std::cos(az * kDeg) * std::cos(el * kDeg),
                     std::sin(el * kDeg)) * r;
  };
  Vec3d c0(0, 0, 0), c1(1, 0, 0.5), e0 = eye(c0, 4, 0, 10), e1 = eye(c1, 8, 120, 40);
  std::vector<CameraKeyframe> keys(2);
  keys[0].t = 0;
  keys[0].eye = e0;
  keys[0].center = c0;
  keys[1].t = 1;
  keys[1].eye = e1;
  keys[1].center = c1;
  CameraPath p(CameraPathMode::Orbit, keys, 32, 32, Projection::Perspective, "orbit");
  for (double t : {0.0, 0.1, 0.25, 0.5, 0.8, 1.0}) {
    Camera c = p.at(t);
    expect_near(c.center, c0 + (c1 - c0) * t, 1e-14);
    Orbit o = orbit_of(c);
    EXPECT_NEAR(o.radius, 4 + 4 * t, 1e-12) << t;
    EXPECT_NEAR(o.az_deg, 120 * t, 1e-10) << t;
    EXPECT_NEAR(o.el_deg, 10 + 30 * t, 1e-10) << t;
  }
  // A lookat path between the same keyframes cuts inside the orbit.
  CameraPath l(CameraPathMode::LookAt, keys, 32, 32, Projection::Perspective, "lookat");
  EXPECT_LT(orbit_of(l.at(0.5)).radius, 6 - 0.5);
}

TEST(CameraPathOrbit, AzimuthTakesTheShorterArc) {
  // Azimuth 170 -> -170 (= 190): the short way is +20 through 180, not -340 through 0.
  CameraPath p = CameraPath::parse(R"({"mode": "orbit", "keyframes": [
      {"t": 0, "eye": [0.6945927106677211, 3.939231012048832, 0], "center": [0, 0, 0]},
      {"t": 1, "eye": [-0.6945927106677211, 3.939231012048832, 0], "center": [0, 0, 0]}]})", "arc");
  Orbit mid = orbit_of(p.at(0.5));
  EXPECT_NEAR(std::fabs(mid.az_deg), 180.0, 1e-9);
  EXPECT_NEAR(mid.radius, 4.0, 1e-12);
  Orbit quarter = orbit_of(p.at(0.25));
  EXPECT_NEAR(quarter.az_deg, 175.0, 1e-9);
}

TEST(CameraPathOrbit, PoleKeyframeBorrowsItsNeighboursAzimuth) {
  // From azimuth 30 at the equator to straight above: a pure change of elevation.
  std::vector<CameraKeyframe> keys(2);
  keys[0].eye = Vec3d(2 * std::sin(30 * kDeg), -2 * std::cos(30 * kDeg), 0);
  keys[1].t = 1;
  keys[1].eye = Vec3d(0, 0, 2);
  keys[1].up = Vec3d(0, 1, 0);
  CameraPath p(CameraPathMode::Orbit, keys, 16, 16, Projection::Perspective, "pole");
  for (double t : {0.25, 0.5, 0.9}) {
    Orbit o = orbit_of(p.at(t));
    EXPECT_NEAR(o.az_deg, 30, 1e-9) << t;
    EXPECT_NEAR(o.el_deg, 90 * t, 1e-9) << t;
    EXPECT_NEAR(o.radius, 2, 1e-12) << t;
  }
}

TEST(CameraPathOrbit, OrbitPathSweepsAndZooms) {
  const Vec3d lo(-1, -1, -1), hi(1, 1, 1);
  const double radius = std::sqrt(3.0);
  CameraPath p = orbit_path(lo, hi, 0, 360, 20, 4, 2, 48, 32);
  EXPECT_EQ(p.mode(), CameraPathMode::Orbit);
  EXPECT_EQ(p.t_begin(), 0.0);
  EXPECT_EQ(p.t_end(), 1.0);
  EXPECT_GE(p.keyframes().size(), 5u);  // at most 90 degrees apart
  for (double t : {0.0, 0.125, 0.3, 0.5, 0.75, 1.0}) {
    Camera c = p.at(t);
    Orbit o = orbit_of(c);
    EXPECT_NEAR(o.radius, radius * (4 - 2 * t), 1e-12) << t;
    EXPECT_NEAR(o.el_deg, 20, 1e-10) << t;
    double az = std::fmod(360 * t + 360, 360.0), got = std::fmod(o.az_deg + 360, 360.0);
    EXPECT_NEAR(std::min(std::fabs(got - az), 360 - std::fabs(got - az)), 0.0, 1e-9) << t;
    EXPECT_EQ(c.width, 48);
    expect_near(c.center, Vec3d(0, 0, 0), 1e-15);
  }
  // The start equals orbit_camera's camera.
  Camera start = orbit_camera(lo, hi, 0, 20, 4, 48, 32);
  expect_near(p.at(0).eye, start.eye, 1e-12);
  // dist <= 0: the distance at which the bounding sphere fits, as in orbit_camera.
  CameraPath fit = orbit_path(lo, hi, 10, -80, 0, 0, 0, 64, 64);
  Camera f0 = orbit_camera(lo, hi, 10, 0, 0, 64, 64);
  EXPECT_NEAR(orbit_of(fit.at(0.5)).radius, length(f0.eye - f0.center), 1e-12);
  EXPECT_NEAR(orbit_of(fit.at(0.5)).az_deg, -35, 1e-9);  // sweeps the negative way
  EXPECT_THROW(orbit_path(lo, lo, 0, 90, 0, 0, 0, 64, 64), InputError);
}

TEST(CameraPathJson, RefusesInvalidPaths) {
  const std::string k0 = R"({"t": 0, "eye": [0, -4, 0], "center": [0, 0, 0]})";
  const std::string k1 = R"({"t": 1, "eye": [4, 0, 0], "center": [0, 0, 0]})";
  struct Case {
    std::string json;
    const char* expect;
  };
  const Case cases[] = {
      {"{\"keyframes\": [", "not valid JSON"},
      {"[]", "must be a JSON object"},
      {"{\"keyframes\": []}", "at least one keyframe"},
      {"{}", "\"keyframes\""},
      {"{\"keyframes\": [" + k1 + ", " + k0 + "]}", "strictly increasing"},
      {"{\"keyframes\": [" + k0 + ", " + k0 + "]}", "strictly increasing"},
      {"{\"mode\": \"spline\", \"keyframes\": [" + k0 + "]}", "\"mode\""},
      {"{\"keyframes\": [" + k0 + "], \"widht\": 3}", "unknown key \"widht\""},
      {"{\"keyframes\": [{\"t\": 0, \"eye\": [0, -4, 0], \"centre\": [0, 0, 0]}]}", "unknown key"},
      {"{\"keyframes\": [{\"t\": 0, \"center\": [0, 0, 0]}]}", "missing \"eye\""},
      {"{\"keyframes\": [{\"t\": 0, \"eye\": [0, -4], \"center\": [0, 0, 0]}]}", "[x, y, z]"},
      // nlohmann 3.11 refuses overflowing literals while parsing (it does not return inf).
      {"{\"keyframes\": [{\"t\": 1e999, \"eye\": [0, -4, 0], \"center\": [0, 0, 0]}]}", "overflow"},
      {"{\"keyframes\": [{\"t\": 0, \"eye\": [0, -4, -1e999], \"center\": [0, 0, 0]}]}", "overflow"},
      {"{\"keyframes\": [{\"t\": \"0\", \"eye\": [0, -4, 0], \"center\": [0, 0, 0]}]}", "finite number"},
      {"{\"keyframes\": [{\"t\": 0, \"eye\": [0, 0, 0], \"center\": [0, 0, 0]}]}", "coincide"},
      {"{\"keyframes\": [{\"t\": 0, \"eye\": [0, 0, 4], \"center\": [0, 0, 0]}]}", "parallel"},
      {"{\"keyframes\": [" + k0 + ", {\"t\": 1, \"eye\": [1, 0, 0], \"center\": [0, 0, 0], \"fovy_deg\": 180}]}",
       "fovy_deg"},
      {"{\"keyframes\": [" + k0 + "], \"width\": 0}", "\"width\""},
      {"{\"keyframes\": [" + k0 + "], \"height\": 12.5}", "\"height\""},
      {"{\"keyframes\": [" + k0 + "], \"projection\": \"fisheye\"}", "\"projection\""},
  };
  for (const Case& c : cases) {
    std::string msg = path_error(c.json);
    EXPECT_EQ(msg.rfind("path.json: ", 0), 0u) << c.json << " -> " << msg;
    EXPECT_NE(msg.find(c.expect), std::string::npos) << c.json << " -> " << msg;
  }
  // The message names the offending keyframe.
  EXPECT_NE(path_error("{\"keyframes\": [" + k0 + ", " + k1 + ", " + k0 + "]}").find("keyframe 2"),
            std::string::npos);
}

TEST(CameraPathJson, NonFiniteKeyframesBuiltInCodeAreRefused) {
  std::vector<CameraKeyframe> keys(2);
  keys[1].t = 1;
  keys[1].eye = Vec3d(4, 0, 0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto error = [](std::vector<CameraKeyframe> k) {
    try {
      CameraPath(CameraPathMode::LookAt, std::move(k), 8, 8, Projection::Perspective, "code");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(error(keys), "");
  auto bad_t = keys;
  bad_t[1].t = nan;
  EXPECT_NE(error(bad_t).find("code: keyframe 1: time t must be finite"), std::string::npos) << error(bad_t);
  auto bad_eye = keys;
  bad_eye[0].center.y = std::numeric_limits<double>::infinity();
  EXPECT_NE(error(bad_eye).find("code: keyframe 0: camera vectors must be finite"), std::string::npos);
  auto bad_fovy = keys;
  bad_fovy[1].fovy_deg = nan;
  EXPECT_NE(error(bad_fovy).find("fovy_deg"), std::string::npos);
  EXPECT_NE(error({}).find("at least one keyframe"), std::string::npos);
}

TEST(CameraPathJson, DegenerateInterpolationIsRefusedAtThatTime) {
  // Up flips from +z to -z: half way it is the zero vector.
  CameraPath p = CameraPath::parse(R"({"keyframes": [
      {"t": 0, "eye": [0, -4, 0], "center": [0, 0, 0], "up": [0, 0, 1]},
      {"t": 1, "eye": [0, -4, 0], "center": [0, 0, 0], "up": [0, 0, -1]}]})", "flip");
  EXPECT_NO_THROW(p.at(0.25));
  try {
    p.at(0.5);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("flip: at t = 0.5"), std::string::npos) << e.what();
  }
}

TEST(CameraPathJson, LoadsFilesAndRoundTrips) {
  test::TempDir dir;
  std::string file = dir.file("path.json");
  {
    std::ofstream out(file);
    out << R"({"mode": "orbit", "projection": "orthographic", "width": 20, "height": 10, "keyframes": [
      {"t": 0, "eye": [0, -4, 0], "center": [0, 0, 0], "ortho_height": 3},
      {"t": 4, "eye": [4, 0, 1], "center": [0, 0, 1], "ortho_height": 5}]})";
  }
  CameraPath p = CameraPath::load(file);
  EXPECT_EQ(p.mode(), CameraPathMode::Orbit);
  Camera c = p.at(2);
  EXPECT_EQ(c.projection, Projection::Orthographic);
  EXPECT_NEAR(c.ortho_height, 4, 1e-12);
  CameraPath r = CameraPath::parse(p.to_json(), "again");
  for (double t : {0.0, 1.0, 2.5, 4.0}) expect_near(r.at(t).eye, p.at(t).eye, 1e-12);
  EXPECT_EQ(r.at(1).width, 20);
  EXPECT_THROW(CameraPath::load(dir.file("missing.json")), InputError);
}

}  // namespace
}  // namespace hpv
