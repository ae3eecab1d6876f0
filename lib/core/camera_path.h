// Camera paths: timestamped keyframes, interpolated, for animations and for progressive and
// distributed modes that render one camera per frame. JSON form:
//
//   {"mode": "lookat" | "orbit",            (default "lookat")
//    "keyframes": [{"t": 0.0, "eye": [x,y,z], "center": [x,y,z], "up": [x,y,z],   (up: +z)
//                   "fovy_deg": 30, "ortho_height": 2}, ...],     (optional, these defaults)
//    "width": 512, "height": 512, "projection": "perspective" | "orthographic"}
//
// Between the two keyframes that bracket t (times strictly increasing; t outside the range
// clamps to the first or last keyframe):
//   lookat: eye, center, up (renormalized), fovy_deg and ortho_height interpolate linearly.
//   orbit:  center, up, fovy_deg and ortho_height interpolate linearly; the eye is placed in
//           spherical coordinates about the interpolated center, the radius linearly and the
//           azimuth along the shorter arc, the elevation linearly, so it stays on the orbit
//           instead of cutting through the volume. Azimuth/elevation follow orbit_camera
//           (camera.h): direction (sin az cos el, -cos az cos el, sin el) from center to eye.
//           A keyframe straight above or below its center has no azimuth of its own and takes
//           that of its nearest neighbour keyframe that has one.
// Every keyframe and every interpolated camera is checked by Camera::validate.
#pragma once
#include <string>
#include <vector>

#include "camera.h"
#include "vec.h"

namespace hpv {

enum class CameraPathMode { LookAt, Orbit };

struct CameraKeyframe {
  double t = 0;
  Vec3d eye{0, -4, 0};
  Vec3d center{0, 0, 0};
  Vec3d up{0, 0, 1};
  double fovy_deg = 30;
  double ortho_height = 2;
};

class CameraPath {
 public:
  // Throws InputError naming `where` for invalid JSON or an invalid path (see validate()).
  static CameraPath parse(const std::string& json, const std::string& where);
  static CameraPath load(const std::string& path);

  // Builds and validates a path: at least one keyframe, strictly increasing finite times, and
  // every keyframe a valid camera of the given size and projection.
  CameraPath(CameraPathMode mode, std::vector<CameraKeyframe> keyframes, int width, int height,
             Projection projection, const std::string& where);

  // The camera at time t (clamped to [t_begin, t_end]). Throws InputError if the interpolated
  // camera is degenerate (e.g. up becomes parallel to the view direction between keyframes).
  Camera at(double t) const;
  double t_begin() const { return keys_.front().t; }
  double t_end() const { return keys_.back().t; }
  // `frames` cameras at times evenly spaced over [t_begin, t_end], both ends included
  // (frames == 1: the camera at t_begin). Throws InputError if frames < 1.
  std::vector<Camera> sample(int frames) const;

  CameraPathMode mode() const { return mode_; }
  const std::vector<CameraKeyframe>& keyframes() const { return keys_; }
  std::string to_json() const;

 private:
  // The orbit parameters of one keyframe: eye = center + radius * dir(az, el).
  struct Spherical {
    double radius, az_deg, el_deg;
  };
  Camera camera_of(const CameraKeyframe& k) const;
  Camera interpolate(std::size_t i, double u) const;  // between keys_[i] and keys_[i + 1]
  std::vector<Spherical> spherical_keys() const;

  CameraPathMode mode_;
  std::vector<CameraKeyframe> keys_;
  std::vector<Spherical> orbit_;  // per keyframe, orbit mode only
  int width_, height_;
  Projection projection_;
  std::string where_;
};

// A zoom-and-orbit path over the box [bmin, bmax], for t in [0, 1]: the azimuth sweeps from az0
// to az1 degrees (any span, e.g. 0 -> 360 for a full turn, taken in the direction of the sign
// of az1 - az0), the distance goes linearly from dist0 to dist1 bounding-sphere radii (<= 0:
// the distance at which the sphere fits the view, as in orbit_camera), at fixed elevation.
// Keyframes come from orbit_camera at most 90 degrees of azimuth apart, so the shorter-arc
// interpolation of orbit mode follows the sweep.
CameraPath orbit_path(Vec3d bmin, Vec3d bmax, double az0_deg, double az1_deg, double el_deg,
                      double dist0, double dist1, int width, int height, double fovy_deg = 30);

}  // namespace hpv
