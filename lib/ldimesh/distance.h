// Geometric accuracy of meshes (thesis Sec. 5.2.4): forward (candidate vertices to the true
// surface) and backward (points on the true surface to the candidate mesh) distances.
#pragma once
#include <vector>

#include <nlohmann/json.hpp>

#include "ldimesh/mesh.h"
#include "ldimesh/source.h"

namespace hpv::ldi {

struct ErrorStats {
  std::size_t count = 0;
  double mean = 0, rms = 0, max = 0;  // in units of the domain size (Box::size)
};
nlohmann::json to_json(const ErrorStats& e);
// Summation in index order: the same numbers for any thread count.
ErrorStats summarize(const std::vector<double>& d, double unit);

// Exact point-to-triangle-mesh distances through a uniform grid of triangle bounding boxes
// (quads are split first).
class TriangleIndex {
 public:
  explicit TriangleIndex(const Mesh& m);
  double distance(const Vec3d& p) const;
  bool empty() const { return tris_.empty(); }

 private:
  std::vector<Vec3d> v_;
  std::vector<std::array<int, 3>> tris_;
  Vec3d lo_;
  double cell_ = 1;
  std::array<int, 3> n_{1, 1, 1};
  std::vector<std::uint32_t> start_, items_;  // cell c holds items_[start_[c] .. start_[c+1])
};

double point_triangle_distance(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c);

// Moves p onto f = iso by Newton steps along the gradient; returns the projected point.
Vec3d project_to_surface(const ScalarSource& src, double iso, Vec3d p);

// Moves p onto f = iso, at most max_move away: Newton steps (project_to_surface), and where they
// do not converge within max_move, bisection on the gradient line through p over
// [-max_move, max_move]. False (q untouched) if neither finds the surface. grad_q, if given,
// receives src.gradient(*q) (the Newton path has it already).
bool snap_to_surface(const ScalarSource& src, double iso, const Vec3d& p, double max_move, Vec3d* q,
                     Vec3d* grad_q = nullptr);

// The crossing of f = iso on the line p + t dir (dir a unit vector) nearest to p with
// |t| <= max_move: scanned outward in steps of max_move / 8, then bisected. False if none.
bool snap_along(const ScalarSource& src, double iso, const Vec3d& p, const Vec3d& dir, double max_move, Vec3d* q);

struct Reference {
  Mesh mesh;      // dense MC mesh of the source
  int cells = 0;  // its lattice resolution (longest axis)
  // Points on the true surface: the reference vertices, projected by Newton steps for implicit
  // sources (exact), as they are for volumes (the dense MC approximation).
  std::vector<Vec3d> surface_points;
};
Reference make_reference(const ScalarSource& src, double iso, int cells, int threads);

struct Accuracy {
  ErrorStats forward, backward;
  // Forward distance of the triangle centroids (quads split): how far the faces between the
  // vertices stray from the surface, which the vertex measure cannot see.
  ErrorStats forward_centroids;
};
// Forward: implicit sources project each vertex by Newton steps; volumes measure the exact
// distance to the reference mesh. Backward: reference surface points to the candidate mesh.
Accuracy measure_accuracy(const Mesh& m, const ScalarSource& src, double iso, const Reference& ref,
                          int threads);

}  // namespace hpv::ldi
