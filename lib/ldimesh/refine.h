// Mesh refinement of the preview (thesis Sec. 5.2.2): each preview quad is a cell of its LDI's
// pixel grid; cells whose midpoint lies farther than a tolerance from the surface (or that hold
// an invalid sample) are split in four with LDI extension samples at sub-pixel positions,
// requested in batches per pass; a 1-level-difference pass and six triangle templates (quadtree,
// Fig. 5.8(a)-(b)) keep the mesh free of hanging vertices; cells grown across the open edges of
// the patches (one ring of top-level cells, Fig. 5.9) refine toward boundaries and silhouettes.
// For quad output the 2-refinement quad templates replace the balance pass (Fig. 5.8(d)-(e)).
// Files: refine_cells.h (cells, balance, triangle templates), refine_quads.h (quad
// 2-refinement), refine_samples.h (extension-sample batches), refine_growth.h (growth).
#pragma once
#include <cstddef>
#include <vector>

#include "ldimesh/ldi.h"
#include "ldimesh/mesh.h"
#include "ldimesh/source.h"

namespace hpv::ldi {

struct RefineParams {
  int levels = 2;      // most subdivisions of a preview cell (its edges shrink to pixel / 2^levels)
  double tol = 0.02;   // a cell is split where its midpoint is farther than tol pixels from the surface
  double max_match_pixels = 4.0;  // as the preview: the largest accepted depth-prediction error
  double trim = 0.5;   // the preview's trimming r, applied to the faces of grown cells
  double step = 0.5;   // ray step in pixel spacings (as build_ldi)
  bool grow = true;    // grow one ring of cells across the patches' open edges
  // Quad output: the 2-refinement quad templates with chessboard edge nodes (refine_quads.h)
  // instead of the 1-level-difference pass and the triangle templates.
  bool quad_templates = false;
  int threads = 0;     // 0: all
};

struct RefineStats {
  std::size_t cells_in = 0, cells_grown = 0;
  std::vector<std::size_t> split_per_pass;     // cells split (criterion + 1-level balance)
  std::vector<std::size_t> balance_per_pass;   // of these, split only for the 1-level difference
  std::size_t rays = 0;           // extension ray segments cast (all batches)
  std::size_t batches = 0;        // ray batches
  std::size_t samples_ray = 0;    // new vertices from an extension ray's crossing
  std::size_t samples_snapped = 0;  // no acceptable crossing: projected onto the surface instead
  std::size_t samples_invalid = 0;  // neither: interpolated stand-ins (their faces are dropped)
  std::size_t faces_dropped_invalid = 0, faces_dropped_trim = 0;
  std::size_t quads = 0, triangles = 0;  // faces out
  // Wall seconds of the parts (all passes): cells from the preview, growth, sample requests and
  // their resolution (rays, projections), the criterion, the level balance (or the quad
  // templates' transition cells), splitting, and the faces out (templates, trim, compaction).
  double seconds_cells = 0, seconds_grow = 0, seconds_samples = 0, seconds_criterion = 0, seconds_balance = 0,
         seconds_split = 0, seconds_faces = 0;
};

// `preview` and `face_axes` as preview_mesh returns them, `ldis` the LDIs it was built from.
// Returns the refined mesh (quads where a cell has no hanging neighbour, template triangles and
// quads elsewhere; every vertex on the surface) and, in out_face_axes, each face's LDI axis.
// Deterministic for any thread count.
Mesh refine_mesh(const Mesh& preview, const std::vector<int>& face_axes, const std::vector<Ldi>& ldis,
                 const ScalarSource& src, double iso, const RefineParams& p, RefineStats* st,
                 std::vector<int>* out_face_axes);

}  // namespace hpv::ldi
