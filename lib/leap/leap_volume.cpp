// build_leap_volume: the leapgen pipeline (quantize -> segment -> features -> leap values ->
// classify), parameters and statistics. The stages are in quantize/segment/edt/centers/classify.
#include "leap/leap_volume.h"

#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <cstdio>

#include "core/error.h"
#include "core/progress.h"
#include "leap/centers.h"
#include "leap/classify.h"
#include "leap/edt.h"
#include "leap/quantize.h"
#include "leap/segment.h"

namespace hpv {

const char* leap_method_name(LeapMethod m) { return m == LeapMethod::Edt ? "edt" : "centers"; }

LeapMethod parse_leap_method(const std::string& s) {
  if (s == "edt") return LeapMethod::Edt;
  if (s == "centers") return LeapMethod::Centers;
  throw InputError("--leap-method: expected 'edt' or 'centers' (got '" + s + "')");
}

namespace {
std::string num(double x) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  return buf;
}
}  // namespace

void validate_leap_params(const LeapParams& p) {
  require(p.guard >= 1 && p.guard <= 64, "--guard", "must be an integer in [1, 64] (got " + std::to_string(p.guard) + ")");
  require(std::isfinite(p.range) && p.range >= 0 && p.range <= 1, "--range",
          "must be in [0, 1], a fraction of the value range (got " + num(p.range) + ")");
  require(std::isfinite(p.center_probability) && p.center_probability > 0 && p.center_probability <= 1,
          "--center-probability", "must be in (0, 1] (got " + num(p.center_probability) + ")");
  require(std::isfinite(p.center_radius) && p.center_radius >= 0 && p.center_radius <= 1, "--center-radius",
          "must be in [0, 1], relative to the centre's leap value (got " + num(p.center_radius) + ")");
  require(p.threads >= 0 && p.threads <= 4096, "--threads",
          "must be in [1, 4096] (got " + std::to_string(p.threads) + ")");
}

nlohmann::json leap_params_json(const LeapParams& p) {
  nlohmann::json j = {{"guard", p.guard},
                      {"range", p.range},
                      {"leap_method", leap_method_name(p.method)},
                      {"guard_box_faces", p.guard_box_faces}};
  if (p.method == LeapMethod::Centers) {
    j["center_probability"] = p.center_probability;
    j["center_radius"] = p.center_radius;
    j["seed"] = p.seed;
  }
  return j;
}

nlohmann::json leap_stats_json(const LeapStats& s, const LeapVolume& lv) {
  const double ref = lv.grid.reference_length();
  const double n = s.voxels > 0 ? double(s.voxels) : 1.0;
  auto leap = [&](double steps) {
    return nlohmann::json{{"steps", steps}, {"voxels", steps * lv.leap_unit / ref}, {"world", steps * lv.leap_unit}};
  };
  const std::string method = lv.parameters.value("leap_method", "edt");
  nlohmann::json j = {
      {"voxels", s.voxels},
      {"dims", lv.grid.dims},
      {"threads", s.threads},
      {"leap_method", method},
      {"regions", s.regions},
      {"regions_with_leap_voxels", s.regions_with_leaps},
      {"feature_voxels", s.feature_voxels},
      {"candidate_voxels", s.candidate_voxels},
      {"leap_voxels", s.leap_voxels},
      {"guard_voxels", s.guard_voxels},
      {"feature_fraction", s.feature_voxels / n},
      {"leap_fraction", s.leap_voxels / n},
      {"guard_fraction", s.guard_voxels / n},
      {"reference_length", ref},
      {"leap_unit", lv.leap_unit},
      {"mean_leap", leap(s.mean_leap_steps)},
      {"max_leap", leap(s.max_leap_steps)},
      {"seconds",
       {{"quantize", s.seconds_quantize},
        {"segment", s.seconds_segment},
        {"features", s.seconds_features},
        {method, s.seconds_leap_values},
        {"classify", s.seconds_classify},
        {"total", s.seconds_total}}},
      {"peak_rss_bytes", s.peak_rss_bytes},
      {"peak_rss_bytes_per_voxel", s.peak_rss_bytes / n},
  };
  if (method == "centers")
    j["centers"] = {{"centers", s.centers},
                    {"tree_points", s.tree_points},
                    {"group_voxels", s.group_voxels},
                    {"exact_queries", s.exact_queries}};
  return j;
}

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::uint64_t peak_rss() {
  struct rusage ru {};
  getrusage(RUSAGE_SELF, &ru);
  return std::uint64_t(ru.ru_maxrss) * 1024;  // Linux reports KiB
}

template <class V>
void release(V& v) {
  V().swap(v);
}

// Everything after quantization. `qz.q` becomes the output.
LeapVolume build_from_quantized(leap::Quantized&& qz, const Grid& g, const LeapParams& p, LeapStats& st,
                                Clock::time_point t_start) {
  const int threads = leap::thread_count(p.threads);
  const leap::Dims& d = g.dims;
  LeapVolume lv;
  lv.grid = g;
  lv.quant_scale = qz.scale;
  lv.quant_offset = qz.offset;
  lv.min_value = qz.min_value;
  lv.max_value = qz.max_value;
  lv.leap_unit = g.reference_length() / kLeapStepsPerReference;
  lv.guard = p.guard;
  lv.range = p.range;
  lv.parameters = leap_params_json(p);
  st.threads = threads;
  st.voxels = g.voxel_count();

  Progress progress("leapgen", 4, p.progress);
  auto t = Clock::now();
  leap::Buffer<std::uint32_t> labels = leap::segment_regions(qz.q, d, p.range, threads);
  st.regions = leap::count_regions(labels, threads);
  st.seconds_segment = since(t);
  progress.advance();

  t = Clock::now();
  leap::Buffer<std::uint8_t> m(st.voxels);  // mark_features initializes it
  st.feature_voxels = leap::mark_features(labels, d, m, threads);
  st.candidate_voxels = leap::mark_candidates(m, d, p.guard, threads, p.guard_box_faces);
  st.seconds_features = since(t);
  progress.advance();

  t = Clock::now();
  leap::Buffer<std::uint32_t> steps;  // S of the candidates (of every voxel for edt)
  if (st.candidate_voxels > 0) {
    if (p.method == LeapMethod::Edt) steps = leap::leap_values_exact(m, g, st.candidate_voxels, threads);
    else steps = leap::leap_values_centers(m, labels, g, p, &st);
  }
  st.seconds_leap_values = since(t);
  progress.advance();

  t = Clock::now();
  const leap::ClassifyResult cr = leap::classify_and_assemble(m, steps, labels, d, p.guard, qz.q, threads);
  st.leap_voxels = cr.leap_voxels;
  st.guard_voxels = cr.guard_voxels;
  st.regions_with_leaps = cr.regions_with_leaps;
  st.mean_leap_steps = cr.leap_voxels > 0 ? cr.sum_steps / double(cr.leap_voxels) : 0.0;
  st.max_leap_steps = cr.max_steps;
  st.peak_rss_bytes = peak_rss();
  release(steps);
  release(labels);
  release(m);
  lv.data = std::move(qz.q);
  st.seconds_classify = since(t);
  progress.advance();

  st.seconds_total = since(t_start);
  lv.stats = leap_stats_json(st, lv);
  return lv;
}

void check_input(const AnyVolume& v) {
  const Grid& g = grid_of(v);
  g.validate("leapgen");
  const std::size_t n = std::visit([](const auto& x) { return x.data.size(); }, v);
  require(n == g.voxel_count(), "leapgen", "the volume's data does not match its dimensions");
}

}  // namespace

LeapVolume build_leap_volume(const AnyVolume& v, const LeapParams& p, LeapStats* stats) {
  validate_leap_params(p);
  check_input(v);
  LeapStats st;
  const auto t0 = Clock::now();
  leap::Quantized qz = leap::quantize_volume(v, leap::thread_count(p.threads));
  st.seconds_quantize = since(t0);
  LeapVolume lv = build_from_quantized(std::move(qz), grid_of(v), p, st, t0);
  if (stats) *stats = st;
  return lv;
}

LeapVolume build_leap_volume(AnyVolume&& v, const LeapParams& p, LeapStats* stats) {
  validate_leap_params(p);
  check_input(v);
  LeapStats st;
  const auto t0 = Clock::now();
  const Grid g = grid_of(v);
  leap::Quantized qz = leap::quantize_volume(v, leap::thread_count(p.threads));
  std::visit([](auto& x) { release(x.data); }, v);  // the input is not needed any more
  st.seconds_quantize = since(t0);
  LeapVolume lv = build_from_quantized(std::move(qz), g, p, st, t0);
  if (stats) *stats = st;
  return lv;
}

}  // namespace hpv
