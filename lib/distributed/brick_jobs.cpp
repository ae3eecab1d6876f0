#include "brick_jobs.h"

#include <algorithm>

#include "distributed/footprint.h"
#include "render/macrocell.h"
#include "render/render_setup.h"

namespace hpv {

bool brick_contributes(const AnyBrick& b, const VolumeMapping& m, const TransferFunction& tf) {
  return std::visit(
      [&](const auto& brick) {
        if (brick.data.empty()) return false;
        const auto [lo, hi] = std::minmax_element(brick.data.begin(), brick.data.end());
        double s, off;
        tf_mapping(tf, m.value_scale, m.value_offset, m.min_value, m.max_value, &s, &off);
        return !range_is_transparent(tf, tf.make_lut(kTFLutSize), double(*lo), double(*hi), s, off);
      },
      b);
}

std::vector<Job> frame_jobs(const BrickGrid& bg, const std::vector<char>& visible, const Camera& cam,
                            const CostModel& model) {
  std::vector<Job> jobs;
  for (int id = 0; id < bg.brick_count(); ++id) {
    if (!visible[id]) continue;
    const PixelRect fp = box_footprint(cam, bg.box_min(id), bg.box_max(id));
    if (fp.empty()) continue;
    jobs.push_back(Job{id, fp, model.predict(BrickFootprint{id, fp})});
  }
  return jobs;
}

}  // namespace hpv
