#include "ldimesh/pipeline.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>
#include <utility>

#include "core/error.h"
#include "ldimesh/combine.h"
#include "ldimesh/ldi.h"
#include "ldimesh/preview.h"
#include "ldimesh/quad_flips.h"
#include "ldimesh/quad_paths.h"
#include "ldimesh/quads.h"
#include "ldimesh/refine.h"
#include "ldimesh/sew_quality.h"

namespace hpv::ldi {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(item);
  return out;
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ",") + x;
  return s;
}

std::string fmt(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

}  // namespace

const std::vector<std::string>& all_stages() {
  static const std::vector<std::string> s{"preview", "refine", "combine", "quads"};
  return s;
}
const std::vector<std::string>& implemented_stages() {
  static const std::vector<std::string> s{"preview", "refine", "combine", "quads"};
  return s;
}

std::vector<std::string> parse_stages(const std::string& list) {
  std::vector<std::string> st = split(list);
  require(!st.empty(), "--stages", "empty list (known: " + join(all_stages()) + ")");
  for (const auto& s : st) {
    const auto& all = all_stages();
    require(std::find(all.begin(), all.end(), s) != all.end(), "--stages",
            "unknown stage '" + s + "' (known: " + join(all) + ")");
    require(std::count(st.begin(), st.end(), s) == 1, "--stages", "stage '" + s + "' given twice");
  }
  for (std::size_t i = 1; i < st.size(); ++i) {
    const auto& all = all_stages();
    require(std::find(all.begin(), all.end(), st[i - 1]) < std::find(all.begin(), all.end(), st[i]), "--stages",
            "stages must be in pipeline order (" + join(all) + ")");
  }
  require(st.front() == "preview", "--stages", "the list must start with 'preview' (every later stage works on its mesh)");
  for (const auto& s : st) {
    const auto& impl = implemented_stages();
    require(std::find(impl.begin(), impl.end(), s) != impl.end(), "--stages",
            "stage '" + s + "' is not implemented in this version (implemented: " + join(impl) + ")");
  }
  return st;
}

std::vector<int> parse_dirs(const std::string& list) {
  std::vector<int> axes;
  for (const auto& d : split(list)) {
    require(d == "x" || d == "y" || d == "z", "--dirs", "'" + d + "' is not x, y or z");
    int a = d[0] - 'x';
    require(std::find(axes.begin(), axes.end(), a) == axes.end(), "--dirs", "'" + d + "' given twice");
    axes.push_back(a);
  }
  require(!axes.empty(), "--dirs", "no direction given");
  return axes;
}

void validate(const PipelineParams& p) {
  require(p.res >= 2 && p.res <= 16384, "--res", "must be in [2, 16384] (got " + std::to_string(p.res) + ")");
  require(std::isfinite(p.trim) && p.trim >= 0 && p.trim <= 1, "--trim", "must be in [0, 1] (got " + fmt(p.trim) + ")");
  require(std::isfinite(p.step) && p.step > 0 && p.step <= 4, "--step", "must be in (0, 4] (got " + fmt(p.step) + ")");
  require(std::isfinite(p.max_match_pixels) && p.max_match_pixels > 0, "--max-match", "must be > 0");
  require(std::isfinite(p.max_bridge_pixels) && p.max_bridge_pixels > 0, "--max-bridge", "must be > 0");
  require(p.refine_levels >= 1 && p.refine_levels <= 8, "--refine-levels",
          "must be in [1, 8] (got " + std::to_string(p.refine_levels) + ")");
  require(std::isfinite(p.refine_tol) && p.refine_tol > 0 && p.refine_tol <= 100, "--refine-tol",
          "must be in (0, 100] pixels (got " + fmt(p.refine_tol) + ")");
  require(p.smooth_iterations >= 0 && p.smooth_iterations <= 1000, "--smooth",
          "must be in [0, 1000] (got " + std::to_string(p.smooth_iterations) + ")");
}

PipelineResult run_pipeline(const ScalarSource& src, double iso, const PipelineParams& p) {
  validate(p);
  PipelineResult r;
  auto& st = r.stats;
  if (!(iso >= src.min_value() && iso <= src.max_value())) {
    r.message = "no crossing of --iso " + fmt(iso) + ": the source's values lie in [" + fmt(src.min_value()) +
                ", " + fmt(src.max_value()) + "]; the mesh is empty";
    st["seconds"]["ldi"] = 0.0;
    st["ldi_samples"] = 0;
    return r;
  }
  auto t0 = Clock::now();
  std::vector<Ldi> ldis;
  LdiParams lp;
  lp.n = p.res;
  lp.step = p.step;
  lp.threads = p.threads;
  std::size_t samples = 0;
  for (int a : p.axes) {
    ldis.push_back(build_ldi(src, iso, a, lp));
    samples += ldis.back().samples.size();
  }
  st["seconds"]["ldi"] = since(t0);
  st["ldi_samples"] = samples;
  if (samples == 0) {
    r.message = "no crossing of --iso " + fmt(iso) + " found by the rays; the mesh is empty";
    return r;
  }
  auto t1 = Clock::now();
  PreviewParams pp;
  pp.trim = p.trim;
  pp.max_match_pixels = p.max_match_pixels;
  pp.threads = p.threads;
  PreviewStats ps;
  std::vector<int> face_axes;
  r.mesh = preview_mesh(ldis, pp, &ps, &face_axes);
  st["seconds"]["preview"] = since(t1);
  st["preview"] = {{"quads_untrimmed", ps.quads_untrimmed}, {"quads", ps.quads}};
  // parse_stages admits only implemented stages, in pipeline order.
  if (std::find(p.stages.begin(), p.stages.end(), "refine") != p.stages.end()) {
    auto tr = Clock::now();
    RefineParams rp;
    rp.levels = p.refine_levels;
    rp.tol = p.refine_tol;
    rp.grow = p.refine_grow;
    rp.quad_templates = p.refine_quad_templates;
    rp.max_match_pixels = p.max_match_pixels;
    rp.trim = p.trim;
    rp.step = p.step;
    rp.threads = p.threads;
    RefineStats rs;
    std::vector<int> axes_out;
    r.mesh = refine_mesh(r.mesh, face_axes, ldis, src, iso, rp, &rs, &axes_out);
    face_axes = std::move(axes_out);
    st["seconds"]["refine"] = since(tr);
    st["refine"] = {{"cells_in", rs.cells_in}, {"cells_grown", rs.cells_grown},
                    {"split_per_pass", rs.split_per_pass}, {"balance_per_pass", rs.balance_per_pass},
                    {"rays", rs.rays}, {"batches", rs.batches}, {"samples_ray", rs.samples_ray},
                    {"samples_snapped", rs.samples_snapped}, {"samples_invalid", rs.samples_invalid},
                    {"faces_dropped_invalid", rs.faces_dropped_invalid},
                    {"faces_dropped_trim", rs.faces_dropped_trim}, {"quads", rs.quads},
                    {"triangles", rs.triangles}};
    // Apart from "refine", whose counts must not depend on the thread count.
    st["refine_seconds"] = {{"cells", rs.seconds_cells}, {"grow", rs.seconds_grow},
                            {"samples", rs.seconds_samples}, {"criterion", rs.seconds_criterion},
                            {"balance", rs.seconds_balance}, {"split", rs.seconds_split},
                            {"faces", rs.seconds_faces}};
  }
  if (std::find(p.stages.begin(), p.stages.end(), "combine") != p.stages.end()) {
    ldis.clear();  // the LDIs are not needed any more
    auto t2 = Clock::now();
    CombineParams cp;
    cp.max_edge = p.max_bridge_pixels;
    cp.threads = p.threads;
    Box b = src.domain();
    cp.spacing = b.size() / p.res;
    cp.res = p.res;
    CombineStats cs;
    r.mesh = combine_patches(std::move(r.mesh), face_axes, p.axes, src, iso, cp, &cs);
    st["seconds"]["combine"] = since(t2);
    st["combine"] = {{"quads_trimmed_r1", cs.quads_trimmed}, {"quads_boundary_layer", cs.quads_boundary_layer},
                     {"faces_crowded", cs.faces_crowded},
                     {"loops", cs.loops}, {"bridges", cs.bridges}, {"fill_triangles", cs.fill_triangles},
                     {"open_loops", cs.open_loops}, {"wall_loops", cs.wall_loops},
                     {"wall_edges", cs.wall_edges}, {"open_edges", cs.open_edges},
                     {"ears_refused_nonmanifold", cs.ears_refused_nonmanifold}};
    auto t2q = Clock::now();
    SewQualityParams qp;
    qp.spacing = cp.spacing;
    qp.smooth_iterations = p.smooth_iterations;
    qp.threads = p.threads;
    SewQualityStats qs;
    r.mesh = improve_sewing(std::move(r.mesh), src, iso, qp, &qs);
    // Where the patches themselves have non-manifold edges (the refined ones at N <= 32).
    st["combine"]["faces_dropped_nonmanifold"] = drop_nonmanifold_faces(r.mesh);
    st["seconds"]["combine_quality"] = since(t2q);
    st["combine_quality"] = {{"quads_split", qs.quads_split}, {"flips", qs.flips}, {"splits", qs.splits},
                             {"merges", qs.merges},
                             {"smoothed_moves", qs.smoothed}, {"refused_moves", qs.refused},
                             {"region_triangles", qs.region_triangles},
                             {"seconds", {{"region", qs.seconds_region}, {"flips", qs.seconds_flips},
                                          {"splits", qs.seconds_splits}, {"merges", qs.seconds_merges},
                                          {"smooth", qs.seconds_smooth}, {"output", qs.seconds_output}}}};
  }
  if (std::find(p.stages.begin(), p.stages.end(), "quads") != p.stages.end()) {
    auto t3 = Clock::now();
    QuadStats qs;
    r.mesh = pair_triangles(std::move(r.mesh), &qs);
    st["seconds"]["quads"] = since(t3);
    st["quads"] = {{"triangles_in", qs.triangles_in}, {"pairs", qs.pairs}, {"triangles_left", qs.triangles_left}};
    auto t4 = Clock::now();
    QuadPathParams qpp;
    qpp.spacing = src.domain().size() / p.res;
    qpp.max_path = p.max_quad_path_pixels * qpp.spacing;
    qpp.smooth_iterations = p.smooth_iterations;
    qpp.threads = p.threads;
    QuadPathStats ps2;
    r.mesh = split_along_paths(std::move(r.mesh), src, iso, qpp, &ps2);
    st["seconds"]["quad_paths"] = since(t4);
    st["quad_paths"] = {{"triangles_in", ps2.triangles_in}, {"paths", ps2.paths},
                        {"triangles_left", ps2.triangles_left}, {"vertices_added", ps2.vertices_added},
                        {"smoothed_moves", ps2.smoothed}, {"refused_moves", ps2.refused},
                        {"merges", ps2.merges}};
    auto t5 = Clock::now();
    QuadFlipStats fs;
    flip_quads_for_valence(r.mesh, src, 4, &fs);
    st["seconds"]["quad_flips"] = since(t5);
    st["quad_flips"] = {{"flips", fs.flips}, {"irregular_before", fs.irregular_before},
                        {"irregular_after", fs.irregular_after}};
  }
  return r;
}

}  // namespace hpv::ldi
