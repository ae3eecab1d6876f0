// Golden images (128x128, tests/golden/*.pfm, made by scripts/update-golden with `render`):
// a regression guard for the whole pipeline (synthetic data, TF, camera, integrator, shading).
// Tolerances allow for floating-point differences between compilers and CPUs only; a change
// of the rendering function must regenerate the goldens and say why in the commit.
#include <gtest/gtest.h>

#include "core/camera.h"
#include "golden_scenes.h"
#include "io/image_io.h"
#include "io/volume_io.h"
#include "render/render.h"
#include "support/run_tool.h"

namespace hpv {
namespace {

struct Scene {
  const char* name;
  const char* input;
  const char* preset;
  double az, el;
  bool shading;
};

#define HPV_SCENE(name, input, preset, orbit, shading) {#name, input, preset, 0, 0, shading},
const Scene kScenes[] = {HPV_GOLDEN_SCENES(HPV_SCENE)};
#undef HPV_SCENE
#define HPV_ORBIT(name, input, preset, orbit, shading) orbit,
const char* kOrbits[] = {HPV_GOLDEN_SCENES(HPV_ORBIT)};
#undef HPV_ORBIT

Image render_scene(const Scene& s, const char* orbit, bool reference) {
  AnyVolume vol = load_volume(s.input);
  double az = 0, el = 0;
  std::sscanf(orbit, "%lf,%lf", &az, &el);
  const Grid& g = grid_of(vol);
  Camera cam = orbit_camera(g.box_min(), g.box_max(), az, el, 0, 128, 128);
  RenderOptions o;
  o.device = Device::Cpu;
  o.shading = s.shading;
  o.reference = reference;
  return render_cpu(vol, transfer_function_preset(s.preset), cam, o);
}

TEST(RenderGolden, MatchesStoredImages) {
  for (std::size_t i = 0; i < sizeof(kScenes) / sizeof(kScenes[0]); ++i) {
    const std::string path = std::string(HPV_GOLDEN_DIR) + "/" + kScenes[i].name + ".pfm";
    ASSERT_TRUE(test::file_exists(path)) << path << " missing: run scripts/update-golden";
    Image golden = read_pfm(path);
    Image now = render_scene(kScenes[i], kOrbits[i], false);
    ImageError e = compare_images(golden, now);
    EXPECT_LE(e.rmse, 1e-4) << kScenes[i].name;
    EXPECT_LE(e.max_abs, 1e-2) << kScenes[i].name;
  }
}

// The default path (float, step 0.5, LUT, ert 0.99) stays close to the exact reference.
TEST(RenderGolden, DefaultPathCloseToReference) {
  for (std::size_t i = 0; i < sizeof(kScenes) / sizeof(kScenes[0]); ++i) {
    Image fast = render_scene(kScenes[i], kOrbits[i], false);
    Image ref = render_scene(kScenes[i], kOrbits[i], true);
    ImageError e = compare_images(fast, ref);
    EXPECT_LE(e.rmse, 1e-2) << kScenes[i].name;
    EXPECT_GT(e.rmse, 0) << "the reference path must differ from the fast path";
  }
}

}  // namespace
}  // namespace hpv
