// Pinhole (perspective) and orthographic cameras. Pixel row 0 is the top row; each ray passes
// through its pixel centre. The JSON form is documented in the README ("Camera JSON").
#pragma once
#include <string>

#include "hd.h"
#include "vec.h"

namespace hpv {

enum class Projection { Perspective, Orthographic };

struct Camera {
  Projection projection = Projection::Perspective;
  Vec3d eye{0, -4, 0};
  Vec3d center{0, 0, 0};
  Vec3d up{0, 0, 1};
  double fovy_deg = 30;
  double ortho_height = 2;
  int width = 512;
  int height = 512;

  // Throws InputError naming `where` for degenerate cameras: eye == center, up parallel to the
  // view direction, fovy outside (0, 180), ortho_height <= 0, non-finite values, absurd sizes.
  void validate(const std::string& where) const;
};

Camera parse_camera(const std::string& json_text, const std::string& where);
Camera load_camera(const std::string& path);
std::string camera_to_json(const Camera& c);

// A camera looking at the centre of the box [bmin, bmax] from azimuth/elevation (degrees),
// at `dist` bounding-sphere radii (dist <= 0: far enough that the sphere fits the view).
// Azimuth 0 looks along +y, elevation 90 looks down -z; up is +z (+y when looking along z).
Camera orbit_camera(Vec3d bmin, Vec3d bmax, double az_deg, double el_deg, double dist, int w, int h,
                    double fovy_deg = 30);

// Precomputed frame for ray generation, usable on the device.
template <class R>
struct RayGen {
  Vec3<R> eye, forward, right, up;
  R half_w = 0, half_h = 0;  // tan(fovy/2)*aspect, tan(fovy/2) (perspective) or half extents (ortho)
  int width = 0, height = 0;
  bool ortho = false;

  HPV_HD void ray(int px, int py, Vec3<R>* o, Vec3<R>* d) const {
    R sx = (R(2) * (R(px) + R(0.5)) / R(width) - R(1)) * half_w;
    R sy = (R(1) - R(2) * (R(py) + R(0.5)) / R(height)) * half_h;
    if (ortho) {
      *o = eye + right * sx + up * sy;
      *d = forward;
    } else {
      *o = eye;
      *d = normalize(forward + right * sx + up * sy);
    }
  }
};

template <class R>
RayGen<R> make_raygen(const Camera& c);

// Slab intersection of the ray o + t d (t >= 0) with the box; false if it misses.
// Components of d that are exactly zero are handled without producing NaN.
template <class R>
HPV_HD bool intersect_box(Vec3<R> o, Vec3<R> d, Vec3<R> bmin, Vec3<R> bmax, R* t0, R* t1) {
  R lo = R(0), hi = R(1e30);
  for (int a = 0; a < 3; ++a) {
    R oa = o[a], da = d[a];
    if (da == R(0)) {
      if (oa < bmin[a] || oa > bmax[a]) return false;
      continue;
    }
    R inv = R(1) / da;
    R ta = (bmin[a] - oa) * inv, tb = (bmax[a] - oa) * inv;
    if (ta > tb) { R s = ta; ta = tb; tb = s; }
    lo = hmax(lo, ta);
    hi = hmin(hi, tb);
  }
  *t0 = lo;
  *t1 = hi;
  return hi > lo;
}

}  // namespace hpv
