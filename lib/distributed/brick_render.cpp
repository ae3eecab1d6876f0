#include "brick_render.h"

#include <chrono>

#include "core/error.h"
#include "core/timing.h"

#include "distributed/brick_raycast.h"
#include "distributed/footprint.h"
#include "distributed/visibility_order.h"

namespace hpv {

int ghost_for(const RenderOptions& o) { return o.shading ? 2 : 1; }

namespace {

using Clock = std::chrono::steady_clock;

template <class T, class R>
struct PreparedJob {
  BrickView<T, R> view;
  BrickOwnership<R> own;
  Vec3<R> bmin, bmax;
};

template <class T>
void render_typed(const std::vector<BrickJob>& jobs, const BrickGrid& bg, const VolumeMapping& m,
                  const TransferFunction& tf, const Camera& cam, const RenderOptions& o, std::vector<Fragment>* frags,
                  std::vector<double>* thread_seconds, JobStats* stats) {
  const RayParams p = make_ray_params(m.grid, o);
  std::uint64_t samples = 0, shaded = 0;
  with_tf(tf, o.reference, [&](auto zero, const auto& tfv, const std::vector<Vec4f>&) {
    using R = decltype(zero);
    std::vector<PreparedJob<T, R>> prep;
    std::vector<std::pair<int, int>> rows;  // (job, y): one queue over every job's rows
    for (std::size_t j = 0; j < jobs.size(); ++j) {
      const auto* b = std::get_if<Brick<T>>(jobs[j].brick);
      if (!b) throw Error("render jobs: bricks of different voxel types");
      prep.push_back({make_brick_view<T, R>(*b, m, tf, b->data.data()), brick_ownership<R>(bg, b->id),
                      Vec3<R>(bg.box_min(b->id)), Vec3<R>(bg.box_max(b->id))});
      for (int y = (*frags)[j].rect.y0; y < (*frags)[j].rect.y1; ++y) rows.push_back({int(j), y});
    }
    const RayGen<R> rg = make_raygen<R>(cam);
#pragma omp parallel reduction(+ : samples, shaded)
    {
      std::vector<double> mine(jobs.size(), 0.0);
#pragma omp for schedule(dynamic, 1)
      for (std::size_t k = 0; k < rows.size(); ++k) {
        const auto t0 = Clock::now();
        const auto [j, y] = rows[k];
        const PreparedJob<T, R>& pj = prep[j];
        Fragment& f = (*frags)[j];
        RayStats rs;
        for (int x = f.rect.x0; x < f.rect.x1; ++x) {
          Vec3<R> ro, rd;
          rg.ray(x, y, &ro, &rd);
          const BrickFragment<R> bf = integrate_ray_brick<R>(pj.view, tfv, ro, rd, p, pj.own, pj.bmin, pj.bmax, &rs);
          const std::size_t i = f.index(x, y);
          f.rgba[i * 4 + 0] = float(bf.rgba.x);
          f.rgba[i * 4 + 1] = float(bf.rgba.y);
          f.rgba[i * 4 + 2] = float(bf.rgba.z);
          f.rgba[i * 4 + 3] = float(bf.rgba.w);
          f.first[i] = std::int32_t(bf.first);
        }
        samples += rs.samples;
        shaded += rs.shaded;
        mine[j] += seconds_since(t0);
      }
#pragma omp critical
      for (std::size_t j = 0; j < jobs.size(); ++j) (*thread_seconds)[j] += mine[j];
    }
  });
  if (stats) {
    stats->samples += samples;
    stats->shaded += shaded;
  }
}

}  // namespace

std::vector<Fragment> render_bricks_cpu(const std::vector<BrickJob>& jobs, const BrickGrid& bg, const VolumeMapping& m,
                                        const TransferFunction& tf, const Camera& cam, const RenderOptions& opts,
                                        std::vector<double>* seconds, JobStats* stats) {
  validate_render_options(opts);
  const RenderOptions o = effective_options(opts);
  std::vector<Fragment> frags;
  for (const BrickJob& j : jobs)
    frags.emplace_back(brick_id(*j.brick), intersect(j.rect, PixelRect{0, 0, cam.width, cam.height}));
  if (jobs.empty()) return frags;
  std::vector<double> thread_seconds(jobs.size(), 0.0);
  const auto t0 = Clock::now();
  std::visit([&](const auto& first) {
    using T = typename std::decay_t<decltype(first.data)>::value_type;
    render_typed<T>(jobs, bg, m, tf, cam, o, &frags, &thread_seconds, stats);
  }, *jobs[0].brick);
  const double wall = seconds_since(t0);
  if (seconds) {
    // Each job's share of the wall time, by the thread time of its rows: the shares add up to the
    // rank's time, and a job's share follows its own cost, not where the queue put its rows.
    double total = 0;
    for (double t : thread_seconds) total += t;
    seconds->assign(jobs.size(), 0.0);
    for (std::size_t j = 0; j < jobs.size(); ++j)
      (*seconds)[j] = total > 0 ? wall * thread_seconds[j] / total : wall / double(jobs.size());
  }
  return frags;
}

Fragment render_brick_cpu(const AnyBrick& b, const BrickGrid& bg, const VolumeMapping& m, const TransferFunction& tf,
                          const Camera& cam, const RenderOptions& opts, const PixelRect& rect, JobStats* stats) {
  return std::move(render_bricks_cpu({BrickJob{&b, rect}}, bg, m, tf, cam, opts, nullptr, stats).front());
}

Image render_bricks_local(const AnyVolume& v, const TransferFunction& tf, const Camera& cam, const RenderOptions& o,
                          int bricks) {
  cam.validate("camera");
  tf.validate("transfer function");
  const BrickGrid bg = make_brick_grid(grid_of(v), bricks, ghost_for(o));
  const VolumeMapping m = mapping_of(v);
  std::vector<Fragment> frags;
  for (int id = 0; id < bg.brick_count(); ++id) {
    const PixelRect fp = box_footprint(cam, bg.box_min(id), bg.box_max(id));
    if (fp.empty()) continue;
    frags.push_back(render_brick_cpu(extract_brick(v, bg, id), bg, m, tf, cam, o, fp));
  }
  Image img(cam.width, cam.height);
  composite_fragments(frags, brick_visibility_order(bg, cam), PixelRect{0, 0, cam.width, cam.height}, o.background, &img);
  return img;
}

}  // namespace hpv
