// Triangle mesh enhancement of the sewing region after hole filling (thesis Sec. 5.2.3 (iii)):
// quads next to fill triangles (and patch quads straddling a feature sharper than a pixel, the
// marking criterion of the refinement, Sec. 5.2.2) are split into triangles, edges are flipped toward the shorter
// diagonal, long edges are split at new points of the exact surface, almost coplanar triples of triangles around a valence-3 vertex are merged into one
// (3-to-1), and Laplacian smoothing moves the region's vertices, each projected back onto the
// isosurface of the exact source (the LDI samples are on it, so the mesh stays on it).
#pragma once
#include <cstddef>

#include "ldimesh/mesh.h"
#include "ldimesh/source.h"

namespace hpv::ldi {

struct SewQualityParams {
  double spacing = 0.01;  // LDI pixel size: the scale of lengths and tolerances
  // Quads within this many vertex rings of a fill triangle are split (and join the region).
  int rings = 2;
  // Region edges longer than split_pixels * spacing are split at a new surface point (0: no
  // splits), as are edges longer than min_split_pixels whose chord deviates from the surface by
  // more than max_deviation_pixels (estimated from the end normals).
  double split_pixels = 1.5;
  double min_split_pixels = 0.25;
  double max_deviation_pixels = 0.05;
  // 3-to-1 merge where the removed vertex lies within merge_tol * spacing of the plane of its
  // three neighbours (the height of the tetrahedron they span).
  double merge_tol = 0.01;
  int smooth_iterations = 5;  // 0: no smoothing
  double smooth_lambda = 0.5;
  int threads = 0;  // 0: all
};

struct SewQualityStats {
  std::size_t region_triangles = 0, quads_split = 0, flips = 0, splits = 0, merges = 0;
  std::size_t smoothed = 0;   // vertex moves accepted over all iterations
  std::size_t refused = 0;    // moves refused (a face would flip, or no surface point nearby)
  // Wall seconds of the parts: normals and region split, flips (all rounds), splits, merges,
  // smoothing, output assembly.
  double seconds_region = 0, seconds_flips = 0, seconds_splits = 0, seconds_merges = 0, seconds_smooth = 0,
         seconds_output = 0;
};

// `m`: quads and fill triangles from combine_patches. Quads away from the fill stay as they are.
// Takes m by value: pass it with std::move where it is not needed after (its arrays are reused).
Mesh improve_sewing(Mesh m, const ScalarSource& src, double iso, const SewQualityParams& p,
                    SewQualityStats* st = nullptr);

}  // namespace hpv::ldi
