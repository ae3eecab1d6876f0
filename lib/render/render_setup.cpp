#include "render_setup.h"

#include <cmath>

#include "core/error.h"

namespace hpv {

void validate_render_options(const RenderOptions& o) {
  require(std::isfinite(o.step) && o.step >= kMinStep && o.step <= kMaxStep, "--step",
          "must lie in [1/1024, 1024] reference lengths (got " + std::to_string(o.step) + ")");
  require(std::isfinite(o.ert) && o.ert > 0 && o.ert <= 1, "--ert",
          "must lie in (0, 1] (1 disables early termination)");
  require(o.tile >= 1 && o.tile <= 4096, "tile", "must lie in [1, 4096]");
  require(o.brick >= 1 && o.brick <= 256, "--brick", "must lie in [1, 256] voxels");
  for (int c = 0; c < 3; ++c) {
    float b = c == 0 ? o.background.x : (c == 1 ? o.background.y : o.background.z);
    require(std::isfinite(b) && b >= 0, "--background", "components must be finite and >= 0");
  }
}

RenderOptions effective_options(const RenderOptions& o) {
  RenderOptions e = o;
  if (o.reference) {
    e.step = std::min(o.step, kReferenceStep);
    e.ert = 1.0;
  }
  return e;
}

RayParams make_ray_params(const Grid& g, const RenderOptions& o) {
  RayParams p;
  p.ref_length = g.reference_length();
  p.step = o.step * p.ref_length;
  p.ert = o.ert;
  p.shading = o.shading;
  p.background = o.background;
  p.box_min = g.box_min();
  p.box_max = g.box_max();
  return p;
}

void tf_mapping(const TransferFunction& tf, double value_scale, double value_offset, double data_lo,
                double data_hi, double* scale, double* offset) {
  double lo, hi;
  resolve_domain(tf, data_lo, data_hi, &lo, &hi);
  double inv = 1.0 / (hi - lo);
  *scale = value_scale * inv;
  *offset = (value_offset - lo) * inv;
}

const char* device_name(Device d) {
  switch (d) {
    case Device::Auto: return "auto";
    case Device::Cpu: return "cpu";
    case Device::Cuda: return "cuda";
  }
  return "?";
}

const char* skip_name(Skip s) {
  switch (s) {
    case Skip::None: return "none";
    case Skip::Macrocell: return "macrocell";
    case Skip::Leap: return "leap";
  }
  return "?";
}

Skip parse_skip(const std::string& s) {
  if (s == "none") return Skip::None;
  if (s == "macrocell") return Skip::Macrocell;
  if (s == "leap") return Skip::Leap;
  throw InputError("--skip: must be none, macrocell or leap (got '" + s + "')");
}

Device parse_device(const std::string& s) {
  if (s == "auto") return Device::Auto;
  if (s == "cpu") return Device::Cpu;
  if (s == "cuda") return Device::Cuda;
  throw InputError("--device: must be auto, cpu or cuda (got '" + s + "')");
}

}  // namespace hpv
