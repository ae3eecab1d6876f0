// The ldimesh pipeline (thesis Sec. 5.2, Strategy 23): LDIs -> preview mesh -> optional later
// stages. Only the requested stages run; a preview-only run builds nothing else.
#pragma once
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "ldimesh/mesh.h"
#include "ldimesh/source.h"

namespace hpv::ldi {

// Stage names in pipeline order.
const std::vector<std::string>& all_stages();
const std::vector<std::string>& implemented_stages();
// "preview,refine" -> stages; InputError for an unknown stage, a missing "preview", or a stage
// this version does not implement (never silently skipped).
std::vector<std::string> parse_stages(const std::string& list);
// "x,y,z" -> axes 0..2; InputError if malformed or repeated.
std::vector<int> parse_dirs(const std::string& list);

struct PipelineParams {
  int res = 128;
  std::vector<int> axes{0, 1, 2};
  double trim = 0.5;
  double step = 0.5;  // ray step in pixel spacings
  double max_match_pixels = 4.0;
  // refine: subdivision levels of a preview cell, and the midpoint distance (pixels) above which
  // a cell is split.
  int refine_levels = 2;
  double refine_tol = 0.02;
  bool refine_grow = true;  // refine: grow cells across the patches' open edges
  bool refine_quad_templates = false;  // refine: quad 2-refinement instead of triangle templates
  // combine: longest bridge / hole-filling edge in pixel spacings.
  double max_bridge_pixels = 5.0;
  // combine and quads: Laplacian smoothing iterations (projected onto the surface) of the sewing
  // region and of the faces the quad paths made (0: none).
  int smooth_iterations = 5;
  // quads: longest Dijkstra path between two leftover triangles, in pixel spacings.
  double max_quad_path_pixels = 20.0;
  std::vector<std::string> stages{"preview"};
  int threads = 0;
};
// InputError naming the option for an out-of-range parameter.
void validate(const PipelineParams& p);

struct PipelineResult {
  Mesh mesh;  // quads (preview)
  nlohmann::json stats;  // seconds per stage, sample and face counts
  std::string message;   // non-empty when the mesh is empty, saying why
};

PipelineResult run_pipeline(const ScalarSource& src, double iso, const PipelineParams& p);

}  // namespace hpv::ldi
