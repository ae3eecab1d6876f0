// Combination of the per-direction patches into one mesh (thesis Sec. 5.2.3 (i), (ii)): trimming
// with r = 1, removal of the boundary layer, bridges between close boundary loops (a doubled
// connecting edge, spanning-forest order by length), and ear-cutting hole filling (shortest new
// edge first). The quality pass (iii) is sew_quality.h, quad conversion (iv) quads.h and
// quad_paths.h.
#pragma once
#include <vector>

#include "ldimesh/mesh.h"
#include "ldimesh/source.h"

namespace hpv::ldi {

struct CombineParams {
  // Longest bridge and longest hole-filling edge, in units of `spacing` (the LDI pixel size):
  // gaps wider than this stay open (e.g. where the surface leaves the domain).
  double max_edge = 3.0;
  double spacing = 0.01;
  // Hole filling runs in rounds with the edge limit max_edge * widen[k] (shortest edges first,
  // the wider ones only where a hole cannot close otherwise).
  std::vector<double> widen{1.0, 1.5, 2.0};
  // LDI resolution and the band along the domain walls (in pixels of the LDI grid) where hole
  // edges are the surface's border and stay open.
  int res = 100;
  double wall_band = 2.5;
  // Border faces closer than this many pixels to another LDI's patch border are dropped after
  // the boundary layer (combine.cpp crowded_border_faces). Pixel quads never come this close
  // (measured: no border vertex within 1 pixel of another patch's at N = 64); refined patches do
  // at the sphere's cube corners (0.1 pixel). A quarter pixel (the finest refined edge at the
  // default 2 levels) rather than half: Marschner-Lobb 128 and 512 kept their forward centroid
  // mean (half a pixel dropped 3x the faces and raised it 1.6x at 128; bench/RESULTS.md).
  double min_gap = 0.25;
  int threads = 0;  // 0: all
};

struct CombineStats {
  std::size_t quads_trimmed = 0, quads_boundary_layer = 0, loops = 0, bridges = 0;
  std::size_t faces_crowded = 0;  // border faces dropped for almost touching another patch
  std::size_t fill_triangles = 0;
  std::size_t open_loops = 0;  // loops the filling could not close
  std::size_t wall_loops = 0;  // loops left open only along the domain walls (the surface's border)
  std::size_t wall_edges = 0, open_edges = 0;  // edges left open along the walls / elsewhere
  // Ears refused (attempts; an ear can be tried again) because the triangle would repeat a
  // half-edge of a patch face or an earlier fill triangle: a third face on that edge, or a face
  // stacked on a patch face (combine.cpp fill_loop). The hole stays open there.
  std::size_t ears_refused_nonmanifold = 0;
};

// `quads` are the preview quads (any trimming), `face_axes` their LDI axes, `axes` the LDI
// directions. The source orients fill triangles (their normal must agree with the gradient).
// Takes quads by value: pass it with std::move where it is not needed after (its arrays are reused).
Mesh combine_patches(Mesh quads, const std::vector<int>& face_axes, const std::vector<int>& axes,
                     const ScalarSource& src, double iso, const CombineParams& p, CombineStats* st);

}  // namespace hpv::ldi
