#include "common/camera_options.h"

#include <cmath>
#include <cstdlib>
#include <vector>

#include "common/cli.h"
#include "core/camera_path.h"
#include "core/error.h"

namespace hpv {

namespace {

Camera orbit_from(const std::string& spec, const Grid& g, int w, int h) {
  const std::string bad = "--orbit: expected AZ,EL[,DIST] (got '" + spec + "')";
  std::vector<double> v;
  std::size_t pos = 0;
  while (pos <= spec.size()) {
    const std::size_t comma = spec.find(',', pos);
    const std::string part = spec.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    char* end = nullptr;
    const double x = std::strtod(part.c_str(), &end);
    if (part.empty() || *end != '\0' || !std::isfinite(x)) throw InputError(bad);
    v.push_back(x);
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  if (v.size() < 2 || v.size() > 3) throw InputError(bad);
  if (v.size() == 3 && !(v[2] > 1.0)) throw InputError("--orbit: DIST must exceed 1 bounding-sphere radius");
  return orbit_camera(g.box_min(), g.box_max(), v[0], v[1], v.size() == 3 ? v[2] : 0.0, w, h);
}

}  // namespace

double frame_time(const std::string& frame, double t0, double t1) {
  const std::string bad = "--frame: expected K/N with integers 1 <= K <= N (got '" + frame + "')";
  // Digits only (no sign, space or exponent), at most 9 each so that they fit a long exactly.
  const std::size_t slash = frame.find('/');
  auto digits = [](const std::string& s) {
    return !s.empty() && s.size() <= 9 && s.find_first_not_of("0123456789") == std::string::npos;
  };
  if (slash == std::string::npos || !digits(frame.substr(0, slash)) || !digits(frame.substr(slash + 1)))
    throw InputError(bad);
  const long k = std::atol(frame.substr(0, slash).c_str()), n = std::atol(frame.substr(slash + 1).c_str());
  if (n < 1 || k < 1 || k > n) throw InputError(bad);
  if (n == 1) return t0;
  // As CameraPath::sample: the last frame is t1 itself, not a rounded t0 + (t1 - t0) * 1.
  if (k == n) return t1;
  return t0 + (t1 - t0) * (double(k - 1) / double(n - 1));
}

Camera pick_camera(const CameraOptions& o, const Grid& g, const std::string& default_orbit) {
  if (!o.camera_path.empty() && !o.orbit.empty()) throw InputError("--camera and --orbit exclude each other");
  if (!o.path.empty() && (!o.camera_path.empty() || !o.orbit.empty()))
    throw InputError("--path excludes --camera and --orbit");
  if (!o.path.empty() && o.frame.empty()) throw InputError("--path needs --frame K/N (frame K of N, K = 1..N)");
  if (o.path.empty() && !o.frame.empty()) throw InputError("--frame needs --path PATH.json");
  int w = 512, h = 512;
  if (!o.size.empty()) parse_size(o.size, "--size", &w, &h);
  Camera cam;
  if (!o.path.empty()) {
    frame_time(o.frame, 0, 1);  // a bad --frame is reported before the path file is read
    const CameraPath path = CameraPath::load(o.path);
    cam = path.at(frame_time(o.frame, path.t_begin(), path.t_end()));
    if (!o.size.empty()) {
      cam.width = w;
      cam.height = h;
    }
  } else if (!o.camera_path.empty()) {
    cam = load_camera(o.camera_path);
    if (!o.size.empty()) {
      cam.width = w;
      cam.height = h;
    }
  } else {
    if (o.orbit.empty() && default_orbit.empty()) throw InputError("give --camera CAM.json or --orbit AZ,EL[,DIST]");
    cam = orbit_from(o.orbit.empty() ? default_orbit : o.orbit, g, w, h);
  }
  cam.validate(!o.path.empty() ? o.path : o.camera_path.empty() ? "--orbit" : o.camera_path);
  return cam;
}

}  // namespace hpv
