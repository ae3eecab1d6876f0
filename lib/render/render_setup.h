// What the CPU and CUDA drivers share: option validation and the translation of a volume,
// transfer function and options into the plain structs that the per-ray code consumes.
#pragma once
#include <string>
#include <vector>

#include "core/raycast.h"
#include "core/sampler.h"
#include "core/transfer_function.h"
#include "core/volume.h"

namespace hpv {

enum class Device { Auto, Cpu, Cuda };
// Skipping: none, transparent macrocells (empty space), or leap voxels (homogeneous regions).
enum class Skip { None, Macrocell, Leap };

enum class LeapPolicy { Auto, Always };

struct RenderOptions {
  double step = 0.5;      // in units of the reference length l
  double ert = 0.99;      // early-termination opacity; 1 disables
  bool shading = false;
  bool reference = false; // double precision, step 1/64 l, no early termination, exact TF
  Device device = Device::Auto;
  Vec3f background{0, 0, 0};
  int tile = 16;          // CPU tile edge in pixels
  int threads = 0;        // 0: OpenMP default
  bool progress = false;  // progress on stderr
  Skip skip = Skip::None;
  int brick = 8;          // macrocell edge in voxels
  // Leap volumes: auto renders with the leap integrator only where enough voxels are leap
  // voxels for leaping to pay on the device (render_leap); always forces the integrator.
  LeapPolicy leap = LeapPolicy::Auto;
};

constexpr double kReferenceStep = 1.0 / 64.0;
constexpr double kMinStep = 1.0 / 1024.0;
constexpr double kMaxStep = 1024.0;

// Throws InputError for absurd parameters (step outside [1/1024, 1024], ert outside (0, 1],
// NaN, tile < 1).
void validate_render_options(const RenderOptions& o);

// The effective options after --reference is applied.
RenderOptions effective_options(const RenderOptions& o);

RayParams make_ray_params(const Grid& g, const RenderOptions& o);

// Maps stored values to TF coordinates: x = s * scale + offset.
void tf_mapping(const TransferFunction& tf, double value_scale, double value_offset, double data_lo,
                double data_hi, double* scale, double* offset);

// The whole volume's frame in a sampler view (VolumeView, BrickView, LeapView): its dims, origin
// and inverse spacing, and the map from stored values (s * value_scale + value_offset, physical
// range [lo, hi]) to TF coordinates.
template <class R, class View>
void set_view_frame(View* v, const Grid& g, const TransferFunction& tf, double value_scale, double value_offset,
                    double lo, double hi) {
  v->nx = g.dims[0];
  v->ny = g.dims[1];
  v->nz = g.dims[2];
  v->origin = Vec3<R>(g.origin);
  v->inv_spacing = Vec3<R>(R(1 / g.spacing.x), R(1 / g.spacing.y), R(1 / g.spacing.z));
  double s, o;
  tf_mapping(tf, value_scale, value_offset, lo, hi, &s, &o);
  v->tf_scale = R(s);
  v->tf_offset = R(o);
}

template <class T, class R>
VolumeView<T, R> make_view(const Volume<T>& v, const TransferFunction& tf) {
  VolumeView<T, R> view;
  view.data = v.data.data();
  set_view_frame<R>(&view, v.grid, tf, v.value_scale, v.value_offset, v.min_value, v.max_value);
  return view;
}

// Calls body(R zero, TF view, lut) with the fast (float, table) or the exact (double) TF: the
// precision pair every CPU driver runs with.
template <class Body>
void with_tf(const TransferFunction& tf, bool reference, const Body& body) {
  if (reference) {
    TFExactView tfv{tf.points.data(), int(tf.points.size())};
    body(double(0), tfv, std::vector<Vec4f>());
  } else {
    std::vector<Vec4f> lut = tf.make_lut(kTFLutSize);
    TFLutView tfv{lut.data(), kTFLutSize};
    body(float(0), tfv, lut);
  }
}

const char* device_name(Device d);
const char* skip_name(Skip s);
Skip parse_skip(const std::string& s);
Device parse_device(const std::string& s);

}  // namespace hpv
