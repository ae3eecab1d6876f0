#include "camera_path.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "error.h"

namespace hpv {

using nlohmann::json;

namespace {

constexpr double kDeg = M_PI / 180.0;

std::string number_text(double x) {
  std::ostringstream os;
  os.precision(17);
  os << x;
  return os.str();
}

Vec3d lerp(Vec3d a, Vec3d b, double u) { return a + (b - a) * u; }
double lerp(double a, double b, double u) { return a + (b - a) * u; }

// The unit vector from center to eye at azimuth/elevation (degrees), as in orbit_camera.
Vec3d orbit_direction(double az_deg, double el_deg) {
  double az = az_deg * kDeg, el = el_deg * kDeg;
  return {std::sin(az) * std::cos(el), -std::cos(az) * std::cos(el), std::sin(el)};
}

// The signed azimuth step from a to b along the shorter arc, in (-180, 180].
double shorter_arc(double a_deg, double b_deg) {
  double d = std::fmod(b_deg - a_deg, 360.0);
  if (d > 180) d -= 360;
  if (d <= -180) d += 360;
  return d;
}

// ---- JSON field readers: each names the field and where it is in the message.
void refuse_unknown_keys(const json& j, const std::set<std::string>& known, const std::string& where) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (known.count(it.key())) continue;
    std::string all;
    for (const std::string& k : known) all += (all.empty() ? "" : ", ") + k;
    throw InputError(where + ": unknown key \"" + it.key() + "\" (valid: " + all + ")");
  }
}

double finite_number(const json& v, const std::string& name, const std::string& where) {
  // nlohmann 3.11 already refuses overflowing literals (1e999) while parsing; older versions
  // returned inf, which would slip through is_number alone.
  require(v.is_number() && std::isfinite(v.get<double>()), where,
          "\"" + name + "\" must be a finite number");
  return v.get<double>();
}

Vec3d finite_vec3(const json& v, const std::string& name, const std::string& where) {
  require(v.is_array() && v.size() == 3, where, "\"" + name + "\" must be [x, y, z]");
  return {finite_number(v[0], name, where), finite_number(v[1], name, where),
          finite_number(v[2], name, where)};
}

int image_size(const json& j, const char* name, const std::string& where) {
  if (!j.contains(name)) return 512;
  const json& v = j.at(name);
  require(v.is_number_integer() && v.get<double>() >= 1 && v.get<double>() <= 32768, where,
          std::string("\"") + name + "\" must be an integer in [1, 32768]");
  return v.get<int>();
}

CameraKeyframe parse_keyframe(const json& k, const std::string& where) {
  require(k.is_object(), where, "a keyframe must be a JSON object");
  refuse_unknown_keys(k, {"t", "eye", "center", "up", "fovy_deg", "ortho_height"}, where);
  for (const char* needed : {"t", "eye", "center"})
    require(k.contains(needed), where, std::string("missing \"") + needed + "\"");
  CameraKeyframe f;
  f.t = finite_number(k.at("t"), "t", where);
  f.eye = finite_vec3(k.at("eye"), "eye", where);
  f.center = finite_vec3(k.at("center"), "center", where);
  if (k.contains("up")) f.up = finite_vec3(k.at("up"), "up", where);
  if (k.contains("fovy_deg")) f.fovy_deg = finite_number(k.at("fovy_deg"), "fovy_deg", where);
  if (k.contains("ortho_height"))
    f.ortho_height = finite_number(k.at("ortho_height"), "ortho_height", where);
  return f;
}

CameraPathMode parse_mode(const json& j, const std::string& where) {
  if (!j.contains("mode")) return CameraPathMode::LookAt;
  const json& m = j.at("mode");
  if (m == "lookat") return CameraPathMode::LookAt;
  if (m == "orbit") return CameraPathMode::Orbit;
  throw InputError(where + ": \"mode\" must be \"lookat\" or \"orbit\"");
}

Projection parse_projection(const json& j, const std::string& where) {
  if (!j.contains("projection")) return Projection::Perspective;
  const json& p = j.at("projection");
  if (p == "perspective") return Projection::Perspective;
  if (p == "orthographic") return Projection::Orthographic;
  throw InputError(where + ": \"projection\" must be \"perspective\" or \"orthographic\"");
}

}  // namespace

CameraPath::CameraPath(CameraPathMode mode, std::vector<CameraKeyframe> keyframes, int width,
                       int height, Projection projection, const std::string& where)
    : mode_(mode), keys_(std::move(keyframes)), width_(width), height_(height),
      projection_(projection), where_(where) {
  require(!keys_.empty(), where_, "a camera path needs at least one keyframe");
  for (std::size_t i = 0; i < keys_.size(); ++i) {
    const std::string kw = where_ + ": keyframe " + std::to_string(i);
    require(std::isfinite(keys_[i].t), kw, "time t must be finite");
    if (i > 0)
      require(keys_[i].t > keys_[i - 1].t, kw,
              "times must be strictly increasing (t = " + number_text(keys_[i].t) + " follows t = " +
                  number_text(keys_[i - 1].t) + ")");
    camera_of(keys_[i]).validate(kw);
  }
  if (mode_ == CameraPathMode::Orbit) orbit_ = spherical_keys();
}

CameraPath CameraPath::parse(const std::string& text, const std::string& where) {
  json j;
  try {
    j = json::parse(text);
  } catch (const std::exception& e) {
    throw InputError(where + ": not valid JSON (" + e.what() + ")");
  }
  try {
    require(j.is_object(), where, "a camera path must be a JSON object");
    refuse_unknown_keys(j, {"mode", "keyframes", "width", "height", "projection"}, where);
    require(j.contains("keyframes") && j.at("keyframes").is_array(), where,
            "\"keyframes\" must be an array of keyframes");
    std::vector<CameraKeyframe> keys;
    const json& ks = j.at("keyframes");
    for (std::size_t i = 0; i < ks.size(); ++i)
      keys.push_back(parse_keyframe(ks[i], where + ": keyframe " + std::to_string(i)));
    return CameraPath(parse_mode(j, where), std::move(keys), image_size(j, "width", where),
                      image_size(j, "height", where), parse_projection(j, where), where);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(where + ": malformed camera path (" + e.what() + ")");
  }
}

CameraPath CameraPath::load(const std::string& path) {
  std::ifstream in(path);
  require(bool(in), path, "cannot open camera path file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse(ss.str(), path);
}

Camera CameraPath::camera_of(const CameraKeyframe& k) const {
  Camera c;
  c.projection = projection_;
  c.eye = k.eye;
  c.center = k.center;
  c.up = k.up;
  c.fovy_deg = k.fovy_deg;
  c.ortho_height = k.ortho_height;
  c.width = width_;
  c.height = height_;
  return c;
}

std::vector<CameraPath::Spherical> CameraPath::spherical_keys() const {
  const std::size_t n = keys_.size();
  std::vector<Spherical> s(n);
  std::vector<bool> has_azimuth(n);
  for (std::size_t i = 0; i < n; ++i) {
    Vec3d d = keys_[i].eye - keys_[i].center;
    double r = length(d), horizontal = std::hypot(d.x, d.y);
    s[i].radius = r;
    s[i].el_deg = std::asin(std::clamp(d.z / r, -1.0, 1.0)) / kDeg;
    // Straight above or below the center the azimuth is undefined (atan2(0, 0)).
    has_azimuth[i] = horizontal > 1e-12 * r;
    s[i].az_deg = has_azimuth[i] ? std::atan2(d.x, -d.y) / kDeg : 0.0;
  }
  // A pole keyframe borrows the azimuth of its nearest neighbour with one (the earlier on a tie),
  // so moving onto or off a pole is a pure change of elevation.
  for (std::size_t i = 0; i < n; ++i) {
    if (has_azimuth[i]) continue;
    for (std::size_t step = 1; step < n; ++step) {
      if (i >= step && has_azimuth[i - step]) { s[i].az_deg = s[i - step].az_deg; break; }
      if (i + step < n && has_azimuth[i + step]) { s[i].az_deg = s[i + step].az_deg; break; }
    }
  }
  return s;
}

Camera CameraPath::interpolate(std::size_t i, double u) const {
  const CameraKeyframe &a = keys_[i], &b = keys_[i + 1];
  Camera c = camera_of(a);
  c.center = lerp(a.center, b.center, u);
  c.up = normalize(lerp(a.up, b.up, u));
  c.fovy_deg = lerp(a.fovy_deg, b.fovy_deg, u);
  c.ortho_height = lerp(a.ortho_height, b.ortho_height, u);
  if (mode_ == CameraPathMode::LookAt) {
    c.eye = lerp(a.eye, b.eye, u);
  } else {
    const Spherical &sa = orbit_[i], &sb = orbit_[i + 1];
    double radius = lerp(sa.radius, sb.radius, u);
    double az = sa.az_deg + shorter_arc(sa.az_deg, sb.az_deg) * u;
    double el = lerp(sa.el_deg, sb.el_deg, u);
    c.eye = c.center + orbit_direction(az, el) * radius;
  }
  return c;
}

Camera CameraPath::at(double t) const {
  require(!std::isnan(t), where_, "camera path time is NaN");
  if (t <= t_begin()) return camera_of(keys_.front());
  if (t >= t_end()) return camera_of(keys_.back());
  // The bracketing pair: the last keyframe at or before t and the next one.
  auto next = std::upper_bound(keys_.begin(), keys_.end(), t,
                               [](double x, const CameraKeyframe& k) { return x < k.t; });
  std::size_t i = std::size_t(next - keys_.begin()) - 1;
  if (t == keys_[i].t) return camera_of(keys_[i]);  // keyframes are reproduced exactly
  double u = (t - keys_[i].t) / (keys_[i + 1].t - keys_[i].t);
  Camera c = interpolate(i, u);
  c.validate(where_ + ": at t = " + number_text(t));
  return c;
}

std::vector<Camera> CameraPath::sample(int frames) const {
  require(frames >= 1, where_, "the number of frames must be at least 1");
  std::vector<Camera> cams;
  cams.reserve(frames);
  for (int f = 0; f < frames; ++f) {
    // The last frame uses t_end itself, not a rounded t_begin + (t_end - t_begin) * 1.
    double t = f == frames - 1 && frames > 1
                   ? t_end()
                   : t_begin() + (t_end() - t_begin()) * (frames > 1 ? double(f) / (frames - 1) : 0.0);
    cams.push_back(at(t));
  }
  return cams;
}

std::string CameraPath::to_json() const {
  json j;
  j["mode"] = mode_ == CameraPathMode::LookAt ? "lookat" : "orbit";
  j["width"] = width_;
  j["height"] = height_;
  j["projection"] = projection_ == Projection::Perspective ? "perspective" : "orthographic";
  j["keyframes"] = json::array();
  for (const CameraKeyframe& k : keys_)
    j["keyframes"].push_back({{"t", k.t},
                              {"eye", {k.eye.x, k.eye.y, k.eye.z}},
                              {"center", {k.center.x, k.center.y, k.center.z}},
                              {"up", {k.up.x, k.up.y, k.up.z}},
                              {"fovy_deg", k.fovy_deg},
                              {"ortho_height", k.ortho_height}});
  return j.dump();
}

CameraPath orbit_path(Vec3d bmin, Vec3d bmax, double az0_deg, double az1_deg, double el_deg,
                      double dist0, double dist1, int width, int height, double fovy_deg) {
  const std::string where = "orbit path";
  for (double x : {az0_deg, az1_deg, el_deg, dist0, dist1, fovy_deg})
    require(std::isfinite(x), where, "parameters must be finite");
  double radius = 0.5 * length(bmax - bmin);
  require(radius > 0, where, "the box is empty (bmin == bmax)");
  // World distances of the two ends (orbit_camera resolves dist <= 0 to the fitting distance).
  auto world_distance = [&](double dist) {
    Camera c = orbit_camera(bmin, bmax, az0_deg, el_deg, dist, width, height, fovy_deg);
    return length(c.eye - c.center);
  };
  double d0 = world_distance(dist0), d1 = world_distance(dist1);
  // Keyframes at most 90 degrees apart: the shorter arc between neighbours is then the sweep.
  int segments = std::max(1, int(std::ceil(std::fabs(az1_deg - az0_deg) / 90.0)));
  std::vector<CameraKeyframe> keys;
  for (int s = 0; s <= segments; ++s) {
    double u = double(s) / segments;
    Camera c = orbit_camera(bmin, bmax, lerp(az0_deg, az1_deg, u), el_deg, lerp(d0, d1, u) / radius,
                            width, height, fovy_deg);
    CameraKeyframe k;
    k.t = u;
    k.eye = c.eye;
    k.center = c.center;
    k.up = c.up;
    k.fovy_deg = c.fovy_deg;
    k.ortho_height = c.ortho_height;
    keys.push_back(k);
  }
  return CameraPath(CameraPathMode::Orbit, std::move(keys), width, height, Projection::Perspective,
                    where);
}

}  // namespace hpv
