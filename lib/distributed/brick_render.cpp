#include "brick_render.h"

#include "distributed/brick_raycast.h"
#include "distributed/footprint.h"
#include "distributed/visibility_order.h"

namespace hpv {

int ghost_for(const RenderOptions& o) { return o.shading ? 2 : 1; }

namespace {

template <class T>
void render_typed(const Brick<T>& b, const BrickGrid& bg, const VolumeMapping& m, const TransferFunction& tf,
                  const Camera& cam, const RenderOptions& o, Fragment* f, JobStats* stats) {
  const RayParams p = make_ray_params(m.grid, o);
  std::uint64_t samples = 0, shaded = 0;
  with_tf(tf, o.reference, [&](auto zero, const auto& tfv, const std::vector<Vec4f>&) {
    using R = decltype(zero);
    const BrickView<T, R> view = make_brick_view<T, R>(b, m, tf, b.data.data());
    const BrickOwnership<R> own = brick_ownership<R>(bg, b.id);
    const Vec3<R> bmin(bg.box_min(b.id)), bmax(bg.box_max(b.id));
    const RayGen<R> rg = make_raygen<R>(cam);
    const PixelRect r = f->rect;
#pragma omp parallel for schedule(dynamic, 1) reduction(+ : samples, shaded)
    for (int y = r.y0; y < r.y1; ++y) {
      RayStats rs;
      for (int x = r.x0; x < r.x1; ++x) {
        Vec3<R> ro, rd;
        rg.ray(x, y, &ro, &rd);
        const BrickFragment<R> bf = integrate_ray_brick<R>(view, tfv, ro, rd, p, own, bmin, bmax, &rs);
        const std::size_t i = f->index(x, y);
        f->rgba[i * 4 + 0] = float(bf.rgba.x);
        f->rgba[i * 4 + 1] = float(bf.rgba.y);
        f->rgba[i * 4 + 2] = float(bf.rgba.z);
        f->rgba[i * 4 + 3] = float(bf.rgba.w);
        f->first[i] = std::int32_t(bf.first);
      }
      samples += rs.samples;
      shaded += rs.shaded;
    }
  });
  if (stats) {
    stats->samples += samples;
    stats->shaded += shaded;
  }
}

}  // namespace

Fragment render_brick_cpu(const AnyBrick& b, const BrickGrid& bg, const VolumeMapping& m, const TransferFunction& tf,
                          const Camera& cam, const RenderOptions& opts, const PixelRect& rect, JobStats* stats) {
  validate_render_options(opts);
  const RenderOptions o = effective_options(opts);
  Fragment f(brick_id(b), intersect(rect, PixelRect{0, 0, cam.width, cam.height}));
  std::visit([&](const auto& brick) { render_typed(brick, bg, m, tf, cam, o, &f, stats); }, b);
  return f;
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
