#include "footprint.h"

#include <algorithm>
#include <cmath>

namespace hpv {

PixelRect box_footprint(const Camera& cam, Vec3d bmin, Vec3d bmax) {
  const PixelRect whole{0, 0, cam.width, cam.height};
  const RayGen<double> rg = make_raygen<double>(cam);
  double x_lo = INFINITY, x_hi = -INFINITY, y_lo = INFINITY, y_hi = -INFINITY;
  int behind = 0;  // corners at or behind the eye plane
  for (int c = 0; c < 8; ++c) {
    const Vec3d q((c & 1) ? bmax.x : bmin.x, (c & 2) ? bmax.y : bmin.y, (c & 4) ? bmax.z : bmin.z);
    behind += !rg.ortho && !(dot(q - rg.eye, rg.forward) > 0);
  }
  if (behind == 8) return PixelRect{};  // wholly behind the camera: no ray reaches it
  if (behind > 0) return whole;         // straddles the eye plane: its projection is unbounded
  for (int c = 0; c < 8; ++c) {
    const Vec3d q((c & 1) ? bmax.x : bmin.x, (c & 2) ? bmax.y : bmin.y, (c & 4) ? bmax.z : bmin.z);
    const Vec3d v = q - rg.eye;
    double sx = dot(v, rg.right), sy = dot(v, rg.up);
    if (!rg.ortho) {
      const double z = dot(v, rg.forward);
      if (!(z > 1e-9 * length(v))) return whole;  // (just) at the eye plane
      sx /= z;
      sy /= z;
    }
    // Invert RayGen::ray: sx = (2 (px + 0.5) / W - 1) half_w, sy = (1 - 2 (py + 0.5) / H) half_h.
    const double px = (sx / rg.half_w + 1) * 0.5 * cam.width - 0.5;
    const double py = (1 - sy / rg.half_h) * 0.5 * cam.height - 0.5;
    x_lo = std::min(x_lo, px);
    x_hi = std::max(x_hi, px);
    y_lo = std::min(y_lo, py);
    y_hi = std::max(y_hi, py);
  }
  auto clampi = [](double v, int lo, int hi) { return int(std::max<double>(lo, std::min<double>(hi, v))); };
  PixelRect r{clampi(std::floor(x_lo) - 1, 0, cam.width), clampi(std::floor(y_lo) - 1, 0, cam.height),
              clampi(std::ceil(x_hi) + 2, 0, cam.width), clampi(std::ceil(y_hi) + 2, 0, cam.height)};
  return r.empty() ? PixelRect{} : r;
}

}  // namespace hpv
