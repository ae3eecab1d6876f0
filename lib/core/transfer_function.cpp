#include "transfer_function.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "error.h"

namespace hpv {

using nlohmann::json;

Vec4d TransferFunction::eval(double x) const {
  TFExactView v{points.data(), int(points.size())};
  return v.lookup(x);
}

void TransferFunction::validate(const std::string& where) const {
  require(!points.empty(), where, "transfer function has no control points");
  double prev = -1;
  for (const TFPoint& p : points) {
    for (double c : {p.x, p.r, p.g, p.b, p.a})
      require(std::isfinite(c), where, "transfer function has a non-finite value");
    require(p.x >= 0 && p.x <= 1, where, "control point positions must lie in [0, 1]");
    require(p.x >= prev, where, "control point positions must be sorted");
    for (double c : {p.r, p.g, p.b, p.a})
      require(c >= 0 && c <= 1, where, "colour and alpha must lie in [0, 1]");
    prev = p.x;
  }
  if (has_domain)
    require(std::isfinite(domain_lo) && std::isfinite(domain_hi) && domain_lo <= domain_hi, where,
            "domain must be [lo, hi] with lo <= hi");
}

std::vector<Vec4f> TransferFunction::make_lut(int n) const {
  if (n < 2) throw Error("transfer-function table needs at least 2 entries");
  std::vector<Vec4f> lut(n);
  for (int i = 0; i < n; ++i) {
    Vec4d c = eval(double(i) / (n - 1));
    lut[i] = Vec4f(float(c.x), float(c.y), float(c.z), float(c.w));
  }
  return lut;
}

void resolve_domain(const TransferFunction& tf, double data_lo, double data_hi, double* lo, double* hi) {
  *lo = tf.has_domain ? tf.domain_lo : data_lo;
  *hi = tf.has_domain ? tf.domain_hi : data_hi;
  if (!(*hi > *lo)) {
    double c = *lo;
    *lo = c - 0.5;
    *hi = c + 0.5;
  }
}

namespace {

TransferFunction parse_own(const json& j, const std::string& where) {
  TransferFunction tf;
  if (j.contains("domain")) {
    const json& d = j.at("domain");
    require(d.is_array() && d.size() == 2 && d[0].is_number() && d[1].is_number(), where,
            "\"domain\" must be [lo, hi]");
    tf.has_domain = true;
    tf.domain_lo = d[0].get<double>();
    tf.domain_hi = d[1].get<double>();
  }
  const json& pts = j.at("points");
  require(pts.is_array(), where, "\"points\" must be an array of [x, r, g, b, a]");
  for (const json& p : pts) {
    require(p.is_array() && p.size() == 5, where, "each point must be [x, r, g, b, a]");
    for (const json& c : p) require(c.is_number(), where, "point entries must be numbers");
    tf.points.push_back({p[0].get<double>(), p[1].get<double>(), p[2].get<double>(),
                         p[3].get<double>(), p[4].get<double>()});
  }
  return tf;
}

// Piecewise-linear evaluation of (position, value) lists, used to merge ParaView's separate
// colour and opacity lists at the union of their breakpoints (exact for linear segments). A
// repeated position is a step; `right` picks the value just right of x instead of just left.
double interp_list(const std::vector<double>& xs, const std::vector<double>& ys, double x, bool right) {
  if (x < xs.front() || (!right && x == xs.front())) return ys.front();
  if (x > xs.back() || (right && x == xs.back())) return ys.back();
  auto it = right ? std::upper_bound(xs.begin(), xs.end(), x) : std::lower_bound(xs.begin(), xs.end(), x);
  std::size_t i = std::size_t(it - xs.begin());
  if (i == 0) return ys.front();
  if (i >= xs.size()) return ys.back();
  double w = xs[i] > xs[i - 1] ? (x - xs[i - 1]) / (xs[i] - xs[i - 1]) : 1.0;
  return ys[i - 1] + w * (ys[i] - ys[i - 1]);
}

// ParaView colour-map preset: RGBPoints = [x, r, g, b, ...] in data units; optional opacity
// "Points" = [x, alpha, midpoint, sharpness, ...]. Midpoint/sharpness other than the linear
// defaults (0.5, 0) are approximated as linear.
TransferFunction parse_paraview(const json& j, const std::string& where) {
  const json& rgb = j.at("RGBPoints");
  require(rgb.is_array() && rgb.size() >= 4 && rgb.size() % 4 == 0, where,
          "ParaView \"RGBPoints\" must hold groups of 4 numbers");
  std::vector<double> cx, cr, cg, cb;
  for (std::size_t i = 0; i < rgb.size(); i += 4) {
    for (int k = 0; k < 4; ++k) require(rgb[i + k].is_number(), where, "RGBPoints entries must be numbers");
    cx.push_back(rgb[i].get<double>());
    cr.push_back(rgb[i + 1].get<double>());
    cg.push_back(rgb[i + 2].get<double>());
    cb.push_back(rgb[i + 3].get<double>());
  }
  require(std::is_sorted(cx.begin(), cx.end()), where, "RGBPoints positions must be sorted");
  std::vector<double> ox, oa;
  if (j.contains("Points")) {
    const json& op = j.at("Points");
    require(op.is_array() && op.size() % 4 == 0, where, "ParaView \"Points\" must hold groups of 4 numbers");
    for (std::size_t i = 0; i < op.size(); i += 4) {
      require(op[i].is_number() && op[i + 1].is_number(), where, "Points entries must be numbers");
      ox.push_back(op[i].get<double>());
      oa.push_back(op[i + 1].get<double>());
    }
    require(std::is_sorted(ox.begin(), ox.end()), where, "opacity Points positions must be sorted");
  }
  double lo = cx.front(), hi = cx.back();
  if (!ox.empty()) {
    lo = std::min(lo, ox.front());
    hi = std::max(hi, ox.back());
  } else {  // no opacity list: a linear ramp over the colour range
    ox = {cx.front(), cx.back()};
    oa = {0.0, 1.0};
  }
  std::vector<double> xs = cx;
  xs.insert(xs.end(), ox.begin(), ox.end());
  std::sort(xs.begin(), xs.end());
  xs.erase(std::unique(xs.begin(), xs.end()), xs.end());
  TransferFunction tf;
  tf.has_domain = true;
  tf.domain_lo = lo;
  tf.domain_hi = hi;
  double w = hi > lo ? hi - lo : 1.0;
  for (double x : xs) {
    const double pos = hi > lo ? (x - lo) / w : 0.0;
    for (bool right : {false, true}) {
      TFPoint p{pos, interp_list(cx, cr, x, right), interp_list(cx, cg, x, right), interp_list(cx, cb, x, right),
                interp_list(ox, oa, x, right)};
      const TFPoint* last = tf.points.empty() ? nullptr : &tf.points.back();
      // Emit the right-hand value as a second point only where a list steps at x.
      if (!right || !(last && last->r == p.r && last->g == p.g && last->b == p.b && last->a == p.a))
        tf.points.push_back(p);
    }
  }
  return tf;
}

}  // namespace

TransferFunction parse_transfer_function(const std::string& text, const std::string& where) {
  json j;
  try {
    j = json::parse(text);
  } catch (const std::exception& e) {
    throw InputError(where + ": not valid JSON (" + e.what() + ")");
  }
  TransferFunction tf;
  try {
    if (j.is_array()) {  // ParaView presets files are arrays of presets: take the first
      require(!j.empty(), where, "empty ParaView preset list");
      j = j[0];
    }
    require(j.is_object(), where, "transfer function must be a JSON object");
    if (j.contains("RGBPoints"))
      tf = parse_paraview(j, where);
    else if (j.contains("points"))
      tf = parse_own(j, where);
    else
      throw InputError(where + ": neither \"points\" (hpvkit) nor \"RGBPoints\" (ParaView) found");
  } catch (const nlohmann::json::exception& e) {
    throw InputError(where + ": malformed transfer function (" + e.what() + ")");
  }
  tf.validate(where);
  return tf;
}

TransferFunction load_transfer_function(const std::string& path) {
  std::ifstream in(path);
  require(bool(in), path, "cannot open transfer function file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_transfer_function(ss.str(), path);
}

namespace {
const std::map<std::string, std::vector<TFPoint>>& presets() {
  static const std::map<std::string, std::vector<TFPoint>> p = {
      // Linear grey ramp; alpha rises with the value.
      {"grayscale", {{0, 0, 0, 0, 0}, {1, 1, 1, 1, 1}}},
      // Default: transparent low values, warm mid-range, bright high values.
      {"default",
       {{0.0, 0.0, 0.0, 0.0, 0.0},
        {0.2, 0.1, 0.2, 0.8, 0.0},
        {0.35, 0.2, 0.5, 0.9, 0.05},
        {0.6, 0.9, 0.6, 0.2, 0.3},
        {1.0, 1.0, 1.0, 0.9, 0.8}}},
      // CT: soft tissue faint red, bone opaque white.
      {"ct-bone",
       {{0.0, 0.0, 0.0, 0.0, 0.0},
        {0.3, 0.6, 0.2, 0.1, 0.0},
        {0.4, 0.8, 0.4, 0.3, 0.03},
        {0.6, 0.9, 0.8, 0.7, 0.2},
        {1.0, 1.0, 1.0, 1.0, 0.9}}},
      // A narrow band around x = 0.5: the isosurface-like view of Marschner-Lobb at its usual
      // isovalue 0.5, the default scene.
      {"band",
       {{0.0, 0.1, 0.3, 0.9, 0.0},
        {0.42, 0.1, 0.3, 0.9, 0.0},
        {0.5, 1.0, 0.85, 0.5, 0.7},
        {0.58, 0.9, 0.3, 0.1, 0.0},
        {1.0, 0.9, 0.3, 0.1, 0.0}}},
      {"hot",
       {{0.0, 0.0, 0.0, 0.0, 0.0},
        {0.33, 0.9, 0.0, 0.0, 0.1},
        {0.66, 1.0, 0.8, 0.0, 0.4},
        {1.0, 1.0, 1.0, 1.0, 0.9}}},
      {"cool-warm",
       {{0.0, 0.23, 0.30, 0.75, 0.0},
        {0.5, 0.87, 0.87, 0.87, 0.2},
        {1.0, 0.71, 0.02, 0.15, 0.9}}},
  };
  return p;
}
}  // namespace

TransferFunction transfer_function_preset(const std::string& name) {
  auto it = presets().find(name);
  if (it == presets().end()) {
    std::string all;
    for (const auto& n : transfer_function_preset_names()) all += (all.empty() ? "" : ", ") + n;
    throw InputError("unknown transfer-function preset '" + name + "' (known: " + all + ")");
  }
  TransferFunction tf;
  tf.points = it->second;
  return tf;
}

std::vector<std::string> transfer_function_preset_names() {
  std::vector<std::string> n;
  for (const auto& kv : presets()) n.push_back(kv.first);
  return n;
}

std::string transfer_function_to_json(const TransferFunction& tf) {
  json j;
  if (tf.has_domain) j["domain"] = {tf.domain_lo, tf.domain_hi};
  j["points"] = json::array();
  for (const TFPoint& p : tf.points) j["points"].push_back({p.x, p.r, p.g, p.b, p.a});
  return j.dump();
}

}  // namespace hpv
