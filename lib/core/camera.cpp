#include "camera.h"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "error.h"

namespace hpv {

using nlohmann::json;

void Camera::validate(const std::string& where) const {
  for (int a = 0; a < 3; ++a)
    require(std::isfinite(eye[a]) && std::isfinite(center[a]) && std::isfinite(up[a]), where,
            "camera vectors must be finite");
  Vec3d f = center - eye;
  require(length(f) > 1e-12 * (1 + length(eye)), where, "camera eye and center coincide");
  require(length(up) > 0, where, "camera up vector is zero");
  Vec3d r = cross(normalize(f), normalize(up));
  require(length(r) > 1e-9, where, "camera up vector is parallel to the view direction");
  require(width >= 1 && height >= 1 && width <= 32768 && height <= 32768 &&
              double(width) * height <= 2.7e8,
          where, "image size must be between 1x1 and 32768x32768 (and at most 2.7e8 pixels)");
  if (projection == Projection::Perspective)
    require(std::isfinite(fovy_deg) && fovy_deg > 0 && fovy_deg < 180, where,
            "fovy_deg must lie in (0, 180)");
  else
    require(std::isfinite(ortho_height) && ortho_height > 0, where, "ortho_height must be > 0");
}

namespace {
Vec3d vec3_from(const json& j, const char* key, const std::string& where) {
  const json& v = j.at(key);
  require(v.is_array() && v.size() == 3 && v[0].is_number() && v[1].is_number() && v[2].is_number(),
          where, std::string("\"") + key + "\" must be [x, y, z]");
  return {v[0].get<double>(), v[1].get<double>(), v[2].get<double>()};
}
}  // namespace

Camera parse_camera(const std::string& text, const std::string& where) {
  json j;
  try {
    j = json::parse(text);
  } catch (const std::exception& e) {
    throw InputError(where + ": not valid JSON (" + e.what() + ")");
  }
  Camera c;
  try {
    require(j.is_object(), where, "camera must be a JSON object");
    std::string proj = j.value("projection", std::string("perspective"));
    if (proj == "perspective")
      c.projection = Projection::Perspective;
    else if (proj == "orthographic")
      c.projection = Projection::Orthographic;
    else
      throw InputError(where + ": projection must be \"perspective\" or \"orthographic\"");
    c.eye = vec3_from(j, "eye", where);
    c.center = vec3_from(j, "center", where);
    if (j.contains("up")) c.up = vec3_from(j, "up", where);
    c.fovy_deg = j.value("fovy_deg", 30.0);
    c.ortho_height = j.value("ortho_height", 2.0);
    for (const char* key : {"width", "height"}) {
      if (!j.contains(key)) continue;
      const json& v = j.at(key);
      require(v.is_number_integer() && v.get<long long>() >= 1 && v.get<long long>() <= 32768, where,
              std::string("\"") + key + "\" must be an integer in [1, 32768]");
    }
    c.width = j.value("width", 512);
    c.height = j.value("height", 512);
    static const char* known[] = {"projection", "eye", "center", "up", "fovy_deg", "ortho_height", "width", "height"};
    for (auto it = j.begin(); it != j.end(); ++it) {
      bool ok = false;
      for (const char* k : known) ok = ok || it.key() == k;
      require(ok, where, "unknown camera key \"" + it.key() + "\"");
    }
  } catch (const nlohmann::json::exception& e) {
    throw InputError(where + ": malformed camera (" + e.what() + ")");
  }
  c.validate(where);
  return c;
}

Camera load_camera(const std::string& path) {
  std::ifstream in(path);
  require(bool(in), path, "cannot open camera file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_camera(ss.str(), path);
}

std::string camera_to_json(const Camera& c) {
  json j;
  j["projection"] = c.projection == Projection::Perspective ? "perspective" : "orthographic";
  j["eye"] = {c.eye.x, c.eye.y, c.eye.z};
  j["center"] = {c.center.x, c.center.y, c.center.z};
  j["up"] = {c.up.x, c.up.y, c.up.z};
  j["fovy_deg"] = c.fovy_deg;
  j["ortho_height"] = c.ortho_height;
  j["width"] = c.width;
  j["height"] = c.height;
  return j.dump();
}

Camera orbit_camera(Vec3d bmin, Vec3d bmax, double az_deg, double el_deg, double dist, int w, int h,
                    double fovy_deg) {
  const double deg = M_PI / 180.0;
  Vec3d c = (bmin + bmax) * 0.5;
  double radius = 0.5 * length(bmax - bmin);
  double aspect = double(w) / double(h);
  // Fit the bounding sphere into the narrower field of view.
  double half = std::atan(std::tan(0.5 * fovy_deg * deg) * std::min(1.0, aspect));
  double d = dist > 0 ? dist * radius : radius / std::sin(half) * 1.02;
  double az = az_deg * deg, el = el_deg * deg;
  Vec3d dir(std::sin(az) * std::cos(el), -std::cos(az) * std::cos(el), std::sin(el));
  Camera cam;
  cam.projection = Projection::Perspective;
  cam.center = c;
  cam.eye = c + dir * d;
  cam.up = std::fabs(std::cos(el)) < 1e-6 ? Vec3d(std::sin(az), -std::cos(az), 0) * (el > 0 ? 1.0 : -1.0) * -1.0
                                           : Vec3d(0, 0, 1);
  cam.fovy_deg = fovy_deg;
  cam.ortho_height = 2 * radius;
  cam.width = w;
  cam.height = h;
  return cam;
}

template <class R>
RayGen<R> make_raygen(const Camera& c) {
  Vec3d f = normalize(c.center - c.eye);
  Vec3d r = normalize(cross(f, c.up));
  Vec3d u = cross(r, f);
  RayGen<R> g;
  g.eye = Vec3<R>(c.eye);
  g.forward = Vec3<R>(f);
  g.right = Vec3<R>(r);
  g.up = Vec3<R>(u);
  g.width = c.width;
  g.height = c.height;
  double aspect = double(c.width) / double(c.height);
  if (c.projection == Projection::Orthographic) {
    g.ortho = true;
    g.half_h = R(0.5 * c.ortho_height);
  } else {
    g.half_h = R(std::tan(0.5 * c.fovy_deg * M_PI / 180.0));
  }
  g.half_w = R(double(g.half_h) * aspect);
  return g;
}

template RayGen<float> make_raygen<float>(const Camera&);
template RayGen<double> make_raygen<double>(const Camera&);

}  // namespace hpv
