// Embedded fields (field.h): chirp-pair (Fig. 3.4), regions (clustering ground truth) and the
// lattice-Boltzmann von Karman street (karman.cpp). Specs are "name?key=value&...".
#include <cmath>
#include <map>

#include "simmat/field.h"
#include "simmat/karman.h"

namespace hpv::simmat {

namespace {

struct KeySpec {
  double def, lo, hi;
  bool integer;
};

// Parses "k=v&k=v" against the allowed keys; InputError lists them on a mistake.
std::map<std::string, double> parse_keys(const std::string& name, const std::string& query,
                                         const std::map<std::string, KeySpec>& keys) {
  const std::string where = "synthetic:" + name;
  std::map<std::string, double> out;
  for (auto& [k, spec] : keys) out[k] = spec.def;
  std::string allowed;
  for (auto& [k, spec] : keys) allowed += (allowed.empty() ? "" : ", ") + k;
  std::size_t pos = 0;
  std::map<std::string, bool> seen;
  while (pos < query.size()) {
    std::size_t amp = query.find('&', pos);
    std::string kv = query.substr(pos, amp == std::string::npos ? std::string::npos : amp - pos);
    pos = amp == std::string::npos ? query.size() : amp + 1;
    auto eq = kv.find('=');
    require(eq != std::string::npos, where, "expected key=value, got '" + kv + "'");
    std::string k = kv.substr(0, eq), v = kv.substr(eq + 1);
    auto it = keys.find(k);
    require(it != keys.end(), where, "unknown key '" + k + "' (keys: " + allowed + ")");
    require(!seen[k], where, "key '" + k + "' given twice");
    seen[k] = true;
    char* end = nullptr;
    double x = std::strtod(v.c_str(), &end);
    require(!v.empty() && *end == '\0' && std::isfinite(x), where, "key '" + k + "': not a number: '" + v + "'");
    require(x >= it->second.lo && x <= it->second.hi && (!it->second.integer || x == std::floor(x)), where,
            "key '" + k + "' must be " + (it->second.integer ? "an integer " : "") + "in [" +
                std::to_string(it->second.lo) + ", " + std::to_string(it->second.hi) + "]");
    out[k] = x;
  }
  return out;
}

Field chirp_pair(const std::map<std::string, double>& k) {
  Field f;
  f.T = int(k.at("t"));
  f.W = 2;
  f.data.resize(2 * std::size_t(f.T));
  f.masked.assign(2, 0);
  const double dx = k.at("dx");
  for (int t = 0; t < f.T; ++t) {
    const double x = t * dx;
    f.data[t] = float(std::sin(x));
    f.data[f.T + t] = float(std::sin(0.01 * x * x + 0.1 * x));
  }
  f.variable = "chirp-pair";
  return f;
}

// Quadrant q of pixel (x, y): 0 top-left, 1 top-right, 2 bottom-left, 3 bottom-right.
int quadrant(int x, int y, int w, int h) { return (y >= h / 2) * 2 + (x >= w / 2); }
constexpr double kPeriod[4] = {16, 32, 32, 16};  // neighbouring quadrants differ by a factor 2
void window(int q, int T, int* t0, int* t1) {
  const int a[4] = {0, T / 4, 0, T / 8}, b[4] = {T, T, 3 * T / 4, 7 * T / 8};
  *t0 = a[q];
  *t1 = b[q];
}

Field regions(const std::map<std::string, double>& k) {
  Field f;
  f.W = int(k.at("w"));
  f.H = int(k.at("h"));
  f.T = int(k.at("t"));
  f.data.resize(f.signals() * f.T);
  f.masked.assign(f.signals(), 0);
  for (int y = 0; y < f.H; ++y)
    for (int x = 0; x < f.W; ++x) {
      const int q = quadrant(x, y, f.W, f.H);
      int t0, t1;
      window(q, f.T, &t0, &t1);
      // Per-pixel amplitude and offset: the normalization must remove them (Task 1). Each
      // oscillation starts at phase 0 at its onset t0, so the signal is continuous there: the
      // ground truth's onset is where the recurrent behaviour begins, not a jump whose first
      // half period recurs nowhere.
      const double amp = 1.0 + 0.5 * x / f.W, off = 3.0 * y / f.H;
      float* s = f.signal(std::size_t(y) * f.W + x);
      for (int t = 0; t < f.T; ++t) {
        const double osc = (t >= t0 && t < t1) ? std::sin(2 * M_PI * (t - t0) / kPeriod[q]) : 0.0;
        s[t] = float(off + amp * osc);
      }
    }
  f.variable = "regions";
  return f;
}

}  // namespace

std::vector<int> regions_truth(int w, int h, int T) {
  std::vector<int> out(std::size_t(w) * h * T, 0);
  for (int t = 0; t < T; ++t)
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        int q = quadrant(x, y, w, h), t0, t1;
        window(q, T, &t0, &t1);
        if (t >= t0 && t < t1) out[(std::size_t(t) * h + y) * w + x] = q + 1;
      }
  return out;
}

Field make_synthetic_field(const std::string& spec) {
  const auto q = spec.find('?');
  const std::string name = spec.substr(0, q);
  const std::string query = q == std::string::npos ? "" : spec.substr(q + 1);
  if (name == "chirp-pair")
    return chirp_pair(parse_keys(name, query, {{"t", {600, 16, 1e6, true}}, {"dx", {0.1, 1e-4, 10, false}}}));
  if (name == "regions")
    return regions(parse_keys(name, query, {{"w", {32, 2, 4096, true}}, {"h", {32, 2, 4096, true}},
                                            {"t", {320, 16, 1e6, true}}}));
  if (name == "karman") {
    auto k = parse_keys(name, query, {{"w", {301, 40, 4096, true}}, {"h", {101, 20, 4096, true}},
                                      {"t", {800, 2, 1e6, true}}, {"re", {100, 1, 400, false}},
                                      {"every", {10, 1, 1000, true}}, {"spinup", {4000, 0, 1e7, true}}});
    KarmanParams p;
    p.w = int(k["w"]); p.h = int(k["h"]); p.t = int(k["t"]); p.re = k["re"];
    p.every = int(k["every"]); p.spinup = int(k["spinup"]);
    return karman_field(p);
  }
  throw InputError("synthetic:" + name + ": unknown field (simmat fields: chirp-pair, regions, karman)");
}

}  // namespace hpv::simmat
