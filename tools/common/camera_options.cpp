#include "common/camera_options.h"

#include <cmath>
#include <cstdlib>
#include <vector>

#include "common/cli.h"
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

Camera pick_camera(const CameraOptions& o, const Grid& g, const std::string& default_orbit) {
  if (!o.camera_path.empty() && !o.orbit.empty()) throw InputError("--camera and --orbit exclude each other");
  int w = 512, h = 512;
  if (!o.size.empty()) parse_size(o.size, "--size", &w, &h);
  Camera cam;
  if (!o.camera_path.empty()) {
    cam = load_camera(o.camera_path);
    if (!o.size.empty()) {
      cam.width = w;
      cam.height = h;
    }
  } else {
    if (o.orbit.empty() && default_orbit.empty()) throw InputError("give --camera CAM.json or --orbit AZ,EL[,DIST]");
    cam = orbit_from(o.orbit.empty() ? default_orbit : o.orbit, g, w, h);
  }
  cam.validate(o.camera_path.empty() ? "--orbit" : o.camera_path);
  return cam;
}

}  // namespace hpv
