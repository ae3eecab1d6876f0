#include "core/error.h"
#include "cuda/brick_kernel.h"
#include "cuda/raycast_kernel.h"
#include "distributed/brick_gpu.h"

namespace hpv {

struct GpuBrickRenderer::Impl {
  struct DeviceBrick {
    AnyBrick host_shape;  // id, lo and dims (the data vector left empty)
    gpu::DeviceBuffer data;
  };
  VolumeMapping mapping;
  TransferFunction tf;
  RenderOptions opts;
  std::string name;
  std::map<int, DeviceBrick> bricks;
  gpu::DeviceBuffer tf_data, counters, rgba, first;
  std::size_t pixels = 0;  // capacity of rgba/first

  void reserve(std::size_t n) {
    if (n <= pixels) return;
    rgba = gpu::DeviceBuffer(n * 4 * sizeof(float), "a job's fragment");
    first = gpu::DeviceBuffer(n * sizeof(std::int32_t), "a job's fragment");
    pixels = n;
  }
};

namespace {

// A copy of the brick without its voxels: the shape a BrickView needs.
template <class T>
Brick<T> shape_of(const Brick<T>& b) {
  Brick<T> s;
  s.id = b.id;
  s.lo = b.lo;
  s.dims = b.dims;
  return s;
}

}  // namespace

GpuBrickRenderer::GpuBrickRenderer(const std::map<int, AnyBrick>& bricks, const VolumeMapping& m,
                                   const TransferFunction& tf, const RenderOptions& o, int device)
    : impl_(std::make_unique<Impl>()) {
  impl_->name = gpu::select_device(device);
  impl_->mapping = m;
  impl_->tf = tf;
  impl_->opts = effective_options(o);
  for (const auto& [id, b] : bricks) {
    std::visit(
        [&](const auto& brick) {
          Impl::DeviceBrick d{AnyBrick(shape_of(brick)), gpu::DeviceBuffer(brick.bytes(), "brick " + std::to_string(id))};
          d.data.upload(brick.data.data(), brick.bytes());
          impl_->bricks.emplace(id, std::move(d));
        },
        b);
  }
  if (impl_->opts.reference) {
    impl_->tf_data = gpu::DeviceBuffer(tf.points.size() * sizeof(TFPoint), "the transfer function");
    impl_->tf_data.upload(tf.points.data(), tf.points.size() * sizeof(TFPoint));
  } else {
    const std::vector<Vec4f> lut = tf.make_lut(kTFLutSize);
    impl_->tf_data = gpu::DeviceBuffer(lut.size() * sizeof(Vec4f), "the transfer-function table");
    impl_->tf_data.upload(lut.data(), lut.size() * sizeof(Vec4f));
  }
  impl_->counters = gpu::DeviceBuffer(gpu::kCounterBytes, "the sample counters");
}

GpuBrickRenderer::~GpuBrickRenderer() = default;

const std::string& GpuBrickRenderer::device_name() const { return impl_->name; }

Fragment GpuBrickRenderer::render(int brick, const BrickGrid& bg, const Camera& cam, const PixelRect& r,
                                  JobStats* stats) {
  const auto it = impl_->bricks.find(brick);
  if (it == impl_->bricks.end()) throw Error("brick " + std::to_string(brick) + " is not on this GPU");
  Fragment f(brick, intersect(r, PixelRect{0, 0, cam.width, cam.height}));
  if (f.rect.empty()) return f;
  impl_->reserve(std::size_t(f.rect.area()));
  const RenderOptions& o = impl_->opts;
  const RayParams p = make_ray_params(impl_->mapping.grid, o);
  gpu::BrickJobResult res;
  std::visit(
      [&](const auto& shape) {
        using T = typename std::decay_t<decltype(shape.data)>::value_type;
        const T* data = it->second.data.template as<T>();
        auto run = [&](auto zero, const auto& tfv) {
          using R = decltype(zero);
          res = gpu::render_brick_job<T, R>(make_brick_view<T, R>(shape, impl_->mapping, impl_->tf, data), tfv,
                                            make_raygen<R>(cam), p, brick_ownership<R>(bg, brick),
                                            Vec3<R>(bg.box_min(brick)), Vec3<R>(bg.box_max(brick)), f.rect,
                                            impl_->rgba.template as<float>(), impl_->first.template as<std::int32_t>(),
                                            impl_->counters.get());
        };
        if (o.reference)
          run(double(0), TFExactView{impl_->tf_data.as<TFPoint>(), int(impl_->tf.points.size())});
        else
          run(float(0), TFLutView{impl_->tf_data.as<Vec4f>(), kTFLutSize});
      },
      it->second.host_shape);
  impl_->rgba.download(f.rgba.data(), f.rgba.size() * sizeof(float));
  impl_->first.download(f.first.data(), f.first.size() * sizeof(std::int32_t));
  if (stats) {
    stats->samples += res.samples;
    stats->shaded += res.shaded;
  }
  return f;
}

}  // namespace hpv
