// Synthetic data sets: values against their formulas, geometry, determinism and spec errors.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstring>
#include <set>
#include <string>
#include <vector>

#include "core/error.h"
#include "synthetic/synthetic.h"

namespace hpv {
namespace {

Volume<float> make_f32(const std::string& spec) {
  AnyVolume v = make_synthetic(spec);
  EXPECT_EQ(dtype_of(v), DType::F32) << spec;
  return std::get<Volume<float>>(std::move(v));
}

// Voxel centre along one axis, written the direct way (origin + (i+0.5) s) rather than the
// library's symmetric form, so the two are checked against each other.
double centre(const Grid& g, int axis, int i) { return g.origin[axis] + (i + 0.5) * g.spacing[axis]; }

// The message of the InputError that `spec` raises ("" if it does not throw one).
std::string spec_error(const std::string& spec) {
  try {
    make_synthetic(spec);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// Runs make_synthetic with a given OpenMP thread count, restoring the previous one.
Volume<float> make_with_threads(const std::string& spec, int threads) {
  int before = omp_get_max_threads();
  omp_set_num_threads(threads);
  Volume<float> v = make_f32(spec);
  omp_set_num_threads(before);
  return v;
}

bool same_bytes(const Volume<float>& a, const Volume<float>& b) {
  return a.data.size() == b.data.size() &&
         std::memcmp(a.data.data(), b.data.data(), a.data.size() * sizeof(float)) == 0;
}

// ------------------------------------------------------------------ spec parsing and help

TEST(SyntheticSpec, NamesAndHelpListEveryDataSet) {
  std::vector<std::string> expected = {"marschner-lobb", "hydrogen", "shepp-logan", "sphere", "slab"};
  EXPECT_EQ(synthetic_names(), expected);
  std::string help = synthetic_help();
  int lines = 0;
  for (char c : help) lines += c == '\n';
  EXPECT_EQ(lines, 5);
  EXPECT_NE(help.find("synthetic:marschner-lobb?n=128&fm=6&alpha=0.25"), std::string::npos) << help;
  EXPECT_NE(help.find("synthetic:hydrogen?n=128&extent=20"), std::string::npos) << help;
  EXPECT_NE(help.find("synthetic:shepp-logan?n=256&noise=0&seed=1"), std::string::npos) << help;
  EXPECT_NE(help.find("synthetic:sphere?n=64"), std::string::npos) << help;
  EXPECT_NE(help.find("synthetic:slab?n=32&thickness=0.25&nz=8&value=1"), std::string::npos) << help;
}

TEST(SyntheticSpec, UnknownNameListsValidNames) {
  std::string msg = spec_error("nope?n=4");
  EXPECT_EQ(msg.rfind("synthetic:nope?n=4: ", 0), 0u) << msg;
  for (const std::string& n : synthetic_names()) EXPECT_NE(msg.find(n), std::string::npos) << msg;
}

TEST(SyntheticSpec, UnknownKeyListsValidKeys) {
  std::string msg = spec_error("marschner-lobb?n=8&freq=3");
  EXPECT_EQ(msg.rfind("synthetic:marschner-lobb?n=8&freq=3: ", 0), 0u) << msg;
  EXPECT_NE(msg.find("'freq'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("n, fm, alpha"), std::string::npos) << msg;
}

TEST(SyntheticSpec, BadValuesAreRefusedWithTheRule) {
  struct Case {
    const char* spec;
    const char* expect;  // a piece of the message
  };
  const Case cases[] = {
      {"sphere?n=1", "n must be an integer in [2, 2048]"},
      {"sphere?n=2049", "n must be an integer in [2, 2048]"},
      {"sphere?n=12.5", "n must be an integer"},
      {"sphere?n=abc", "'abc' is not a finite number"},
      {"sphere?n=", "'' is not a finite number"},
      {"sphere?n=8x", "'8x' is not a finite number"},
      {"sphere?n=inf", "is not a finite number"},
      {"sphere?n=nan", "is not a finite number"},
      {"sphere?n=8&n=9", "given twice"},
      {"sphere?n", "expected key=value"},
      {"sphere?n=8&", "expected key=value"},
      {"shepp-logan?n=8&noise=-0.1", "noise must be a number >= 0"},
      {"shepp-logan?n=8&seed=1.5", "seed must be an integer"},
      {"hydrogen?n=8&extent=0", "extent must be a number in (0, 10000]"},
      {"slab?thickness=0", "thickness must be a number > 0"},
      {"slab?nz=0", "nz must be an integer in [1, 2048]"},
      {"marschner-lobb?n=8&alpha=-1", "alpha must be a number >= 0"},
  };
  for (const Case& c : cases) {
    std::string msg = spec_error(c.spec);
    EXPECT_EQ(msg.rfind(std::string("synthetic:") + c.spec + ": ", 0), 0u) << c.spec << " -> " << msg;
    EXPECT_NE(msg.find(c.expect), std::string::npos) << c.spec << " -> " << msg;
  }
}

TEST(SyntheticSpec, SmallestSizeAndTrailingQuestionMarkAreAccepted) {
  EXPECT_EQ(grid_of(make_synthetic("sphere?n=2")).dims, (std::array<int, 3>{2, 2, 2}));
  EXPECT_EQ(grid_of(make_synthetic("sphere?")).dims, (std::array<int, 3>{64, 64, 64}));
}

TEST(SyntheticSpec, MakerFailureNamesTheSpec) {
  // At extent 9000 and n = 2 the voxel centres lie 4500 Bohr radii out: exp underflows to 0.
  std::string msg = spec_error("hydrogen?n=2&extent=9000");
  EXPECT_EQ(msg.rfind("synthetic:hydrogen?n=2&extent=9000: ", 0), 0u) << msg;
  EXPECT_NE(msg.find("underflows"), std::string::npos) << msg;
}

// ------------------------------------------------------------------ Marschner-Lobb

double ml_formula(double x, double y, double z, double fm, double alpha) {
  double r = std::hypot(x, y);
  return (1 - std::sin(M_PI * z / 2) + alpha * (1 + std::cos(2 * M_PI * fm * std::cos(M_PI * r / 2)))) /
         (2 * (1 + alpha));
}

TEST(SyntheticMarschnerLobb, CentreVoxelHasTheFormulaValue) {
  // n odd: the middle voxel is centred at the origin, where rho = (1 + 2 alpha) / (2 + 2 alpha).
  Volume<float> v = make_f32("marschner-lobb?n=65");
  EXPECT_NEAR(v.at(32, 32, 32), 1.5 / 2.5, 1e-6);
  Volume<float> w = make_f32("marschner-lobb?n=65&alpha=1");
  EXPECT_NEAR(w.at(32, 32, 32), 3.0 / 4.0, 1e-6);
}

TEST(SyntheticMarschnerLobb, EveryVoxelMatchesTheFormulaAndLiesInUnitRange) {
  for (const char* spec : {"marschner-lobb?n=24", "marschner-lobb?n=17&fm=3&alpha=0.5"}) {
    Volume<float> v = make_f32(spec);
    double fm = std::string(spec).find("fm=3") != std::string::npos ? 3 : 6;
    double alpha = fm == 3 ? 0.5 : 0.25;
    const Grid& g = v.grid;
    EXPECT_DOUBLE_EQ(g.box_min().x, -1.0);
    EXPECT_NEAR(g.box_max().z, 1.0, 1e-15);
    double worst = 0;
    for (int k = 0; k < g.dims[2]; ++k)
      for (int j = 0; j < g.dims[1]; ++j)
        for (int i = 0; i < g.dims[0]; ++i)
          worst = std::max(worst, std::fabs(v.at(i, j, k) - ml_formula(centre(g, 0, i), centre(g, 1, j),
                                                                       centre(g, 2, k), fm, alpha)));
    EXPECT_LT(worst, 1e-6) << spec;
    EXPECT_GE(v.min_value, 0.0);
    EXPECT_LE(v.max_value, 1.0);
    EXPECT_LT(v.min_value, 0.1);  // the full range is actually used
    EXPECT_GT(v.max_value, 0.9);
  }
}

// ------------------------------------------------------------------ hydrogen

TEST(SyntheticHydrogen, MaximumIsOneAndLiesOnTheLobeRing) {
  Volume<float> v = make_f32("hydrogen?n=41");
  EXPECT_EQ(v.max_value, 1.0);
  EXPECT_EQ(v.min_value, 0.0);
  // The analytic maximum is at r = 6, theta = 45 or 135 degrees.
  const Grid& g = v.grid;
  for (int k = 0; k < 41; ++k)
    for (int j = 0; j < 41; ++j)
      for (int i = 0; i < 41; ++i) {
        if (v.at(i, j, k) != 1.0f) continue;
        double x = centre(g, 0, i), y = centre(g, 1, j), z = centre(g, 2, k);
        double r = std::sqrt(x * x + y * y + z * z);
        EXPECT_NEAR(r, 6.0, g.spacing.x * 1.8);
        EXPECT_NEAR(std::fabs(z) / r, std::cos(M_PI / 4), 0.15);
      }
}

TEST(SyntheticHydrogen, VanishesOnTheZAxisAndInTheXYPlane) {
  // n odd: the middle column is the z axis (sin theta = 0), the middle slice z = 0 (cos = 0).
  const int n = 33, m = 16;
  Volume<float> v = make_f32("hydrogen?n=33");
  for (int k = 0; k < n; ++k) EXPECT_EQ(v.at(m, m, k), 0.0f) << k;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) EXPECT_EQ(v.at(i, j, m), 0.0f) << i << "," << j;
  // Off those sets the density is positive near the lobes.
  EXPECT_GT(v.at(m + 5, m, m + 5), 0.1f);
}

TEST(SyntheticHydrogen, ShapeFollowsTheFormulaAndExtentKey) {
  Volume<float> v = make_f32("hydrogen?n=20&extent=12");
  const Grid& g = v.grid;
  EXPECT_DOUBLE_EQ(g.origin.x, -12.0);
  EXPECT_DOUBLE_EQ(g.spacing.y, 24.0 / 20);
  // Ratios between voxels are those of (x^2+y^2) z^2 exp(-2r/3) (the normalization cancels).
  auto f = [&](int i, int j, int k) {
    double x = centre(g, 0, i), y = centre(g, 1, j), z = centre(g, 2, k);
    return (x * x + y * y) * z * z * std::exp(-2 * std::sqrt(x * x + y * y + z * z) / 3);
  };
  int ref[3] = {13, 12, 14};
  for (int i : {11, 13, 15, 17})
    for (int k : {3, 8, 14})
      EXPECT_NEAR(v.at(i, 9, k) / v.at(ref[0], ref[1], ref[2]), f(i, 9, k) / f(ref[0], ref[1], ref[2]),
                  1e-5 * (1 + f(i, 9, k) / f(ref[0], ref[1], ref[2])));
}

// ------------------------------------------------------------------ Shepp-Logan

// The voxel of an n^3 volume on [-1,1]^3 whose cell contains p.
float sl_at(const Volume<float>& v, double x, double y, double z) {
  int n = v.grid.dims[0];
  auto idx = [&](double c) { return int(std::floor((c + 1) / 2 * n)); };
  return v.at(idx(x), idx(y), idx(z));
}

TEST(SyntheticSheppLogan, MaterialsHaveTheirExactDensities) {
  Volume<float> v = make_f32("shepp-logan?n=64");
  // Inside the brain (skull 1 + brain -0.8), away from every inner ellipsoid.
  EXPECT_EQ(sl_at(v, 0, -0.3, 0.5), 0.2f);
  EXPECT_EQ(sl_at(v, 0.35, 0.3, -0.3), 0.2f);
  // The skull shell only: voxel (32, 60, 32) is centred at (0.0156, 0.8906, 0.0156).
  EXPECT_EQ(v.at(32, 60, 32), 1.0f);
  // Ventricle centres: skull + brain - 0.2 = 0 exactly (no -5.6e-17 rounding residue).
  EXPECT_EQ(sl_at(v, 0.22, 0.0, 0.0), 0.0f);
  EXPECT_EQ(sl_at(v, -0.22, 0.0, 0.0), 0.0f);
  // Ellipsoid 5 (centre (0, 0.35, -0.15)): 1 - 0.8 + 0.1.
  EXPECT_EQ(sl_at(v, 0.0, 0.35, -0.15), float(3 / 10.0));
  // Outside the head.
  EXPECT_EQ(v.at(0, 0, 0), 0.0f);
  EXPECT_EQ(v.at(63, 63, 63), 0.0f);
  EXPECT_EQ(v.min_value, 0.0);
  EXPECT_EQ(v.max_value, 1.0);
}

TEST(SyntheticSheppLogan, WithoutNoiseItHasFewHomogeneousMaterials) {
  Volume<float> v = make_f32("shepp-logan?n=96");
  // Background and ventricles 0, brain 0.2, the small inner ellipsoids 0.3, skull 1: nothing
  // else, not even rounding residues at overlaps (the same holds at the default n = 256).
  std::set<float> distinct(v.data.begin(), v.data.end());
  EXPECT_EQ(distinct, (std::set<float>{0.0f, 0.2f, 0.3f, 1.0f}));
}

TEST(SyntheticSheppLogan, ShapeIsSymmetricWhereTheTableIs) {
  // Below the ventricles (|z| > 0.28) and the small ellipsoids 6-10, the slice z = -0.45 cuts
  // only ellipsoids centred on x = 0 without rotation (1, 2, 5): with voxel centres mirror
  // symmetric too, the slice equals its x-mirror exactly.
  Volume<float> v = make_f32("shepp-logan?n=64");
  int k = int(std::floor((-0.45 + 1) / 2 * 64));
  EXPECT_EQ(v.at(32, int(std::floor(1.35 / 2 * 64)), k), float(3 / 10.0));  // ellipsoid 5 is cut
  for (int j = 0; j < 64; ++j)
    for (int i = 0; i < 64; ++i) EXPECT_EQ(v.at(i, j, k), v.at(63 - i, j, k)) << i << "," << j;
}

TEST(SyntheticSheppLogan, NoiseHasTheRequestedMeanAndDeviation) {
  Volume<float> clean = make_f32("shepp-logan?n=48");
  Volume<float> noisy = make_f32("shepp-logan?n=48&noise=0.05&seed=7");
  double sigma = 0.05 * (clean.max_value - clean.min_value);
  double sum = 0, sum2 = 0;
  const double count = double(clean.data.size());
  for (std::size_t i = 0; i < clean.data.size(); ++i) {
    double d = double(noisy.data[i]) - double(clean.data[i]);
    sum += d;
    sum2 += d * d;
  }
  double mean = sum / count, sd = std::sqrt(sum2 / count - mean * mean);
  EXPECT_LT(std::fabs(mean), 4 * sigma / std::sqrt(count));
  EXPECT_NEAR(sd, sigma, 0.01 * sigma);  // 110592 samples: the relative error of sd is ~0.2%
  // The seed matters, and the same seed reproduces the volume.
  EXPECT_TRUE(same_bytes(noisy, make_f32("shepp-logan?n=48&noise=0.05&seed=7")));
  EXPECT_FALSE(same_bytes(noisy, make_f32("shepp-logan?n=48&noise=0.05&seed=8")));
}

TEST(SyntheticSheppLogan, NoiseIsGaussianNotUniform) {
  // About 4.55% of normal deviates lie beyond 2 sigma (a uniform of equal sd has none).
  const std::uint64_t count = 200000;
  std::uint64_t beyond = 0;
  for (std::uint64_t i = 0; i < count; ++i) beyond += std::fabs(synthetic::gaussian_at(3, i)) > 2;
  EXPECT_NEAR(double(beyond) / count, 0.0455, 0.003);
}

// ------------------------------------------------------------------ determinism

TEST(SyntheticDeterminism, OutputIsIdenticalForOneAndTwoThreads) {
  for (const char* spec : {"marschner-lobb?n=40", "hydrogen?n=37", "shepp-logan?n=40&noise=0.1&seed=3",
                           "sphere?n=30", "slab?n=8&nz=5"}) {
    Volume<float> a = make_with_threads(spec, 1);
    Volume<float> b = make_with_threads(spec, 2);
    EXPECT_TRUE(same_bytes(a, b)) << spec;
    EXPECT_EQ(a.min_value, b.min_value) << spec;
    EXPECT_EQ(a.max_value, b.max_value) << spec;
  }
}

// ------------------------------------------------------------------ sphere

TEST(SyntheticSphere, ValueIsOneMinusRadiusWithUnitRadialGradient) {
  Volume<float> v = make_f32("sphere?n=40");
  const Grid& g = v.grid;
  EXPECT_EQ(g.dims, (std::array<int, 3>{40, 40, 40}));
  EXPECT_DOUBLE_EQ(g.origin.y, -1.0);
  EXPECT_DOUBLE_EQ(g.spacing.z, 2.0 / 40);
  double worst = 0;
  for (int k = 0; k < 40; ++k)
    for (int j = 0; j < 40; ++j)
      for (int i = 0; i < 40; ++i) {
        Vec3d p(centre(g, 0, i), centre(g, 1, j), centre(g, 2, k));
        worst = std::max(worst, std::fabs(v.at(i, j, k) - (1 - length(p))));
      }
  EXPECT_LT(worst, 1e-6);
  // Central differences at a voxel about half way out: length ~1, pointing to the centre.
  int i = 34, j = 30, k = 22;
  double h = 2 * g.spacing.x;
  Vec3d grad((v.at(i + 1, j, k) - v.at(i - 1, j, k)) / h, (v.at(i, j + 1, k) - v.at(i, j - 1, k)) / h,
             (v.at(i, j, k + 1) - v.at(i, j, k - 1)) / h);
  Vec3d p(centre(g, 0, i), centre(g, 1, j), centre(g, 2, k));
  EXPECT_NEAR(length(grad), 1.0, 0.01);
  EXPECT_GT(dot(normalize(grad), normalize(-p)), 0.999);
  EXPECT_NEAR(v.min_value, 1 - std::sqrt(3.0) * (1 - 1.0 / 40), 1e-6);  // the corner voxels
}

// ------------------------------------------------------------------ slab

TEST(SyntheticSlab, DefaultGeometryCrossesExactlyTheThickness) {
  Volume<float> v = make_f32("slab");
  const Grid& g = v.grid;
  EXPECT_EQ(g.dims, (std::array<int, 3>{32, 32, 8}));
  EXPECT_DOUBLE_EQ(g.spacing.x, 1.0 / 32);
  EXPECT_DOUBLE_EQ(g.spacing.y, 1.0 / 32);
  EXPECT_DOUBLE_EQ(g.spacing.z, 0.25 / 8);
  EXPECT_DOUBLE_EQ(g.origin.x, 0.0);
  EXPECT_DOUBLE_EQ(g.origin.z, 0.0);
  EXPECT_DOUBLE_EQ(g.box_max().x, 1.0);
  EXPECT_DOUBLE_EQ(g.box_max().z, 0.25);
  EXPECT_DOUBLE_EQ(g.reference_length(), 1.0 / 32);
  for (float x : v.data) ASSERT_EQ(x, 1.0f);
  EXPECT_EQ(v.min_value, 1.0);
  EXPECT_EQ(v.max_value, 1.0);
}

TEST(SyntheticSlab, KeysSetSizeThicknessAndValue) {
  Volume<float> v = make_f32("slab?n=16&thickness=0.5&nz=4&value=0.3");
  const Grid& g = v.grid;
  EXPECT_EQ(g.dims, (std::array<int, 3>{16, 16, 4}));
  EXPECT_DOUBLE_EQ(g.spacing.z, 0.125);
  EXPECT_DOUBLE_EQ(g.box_max().z, 0.5);
  EXPECT_DOUBLE_EQ(g.reference_length(), 1.0 / 16);
  for (float x : v.data) ASSERT_EQ(x, 0.3f);
  EXPECT_EQ(v.min_value, double(0.3f));
}

}  // namespace
}  // namespace hpv
