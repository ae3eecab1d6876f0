// Scalar sources of isosurfaces for ldimesh (README-ldimesh): analytic implicit functions with
// analytic gradients ("implicit:NAME"), or any volume load_volume reads (trilinear, physical
// values, central-difference gradients as in core/sampler.h).
#pragma once
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/vec.h"
#include "io/volume_io.h"

namespace hpv::ldi {

struct Box {
  Vec3d lo, hi;
  Vec3d extent() const { return hi - lo; }
  // The largest edge: distances are reported in units of this "domain size".
  double size() const;
};

class ScalarSource {
 public:
  virtual ~ScalarSource() = default;
  virtual double value(const Vec3d& p) const = 0;
  virtual Vec3d gradient(const Vec3d& p) const = 0;
  // value(p), with gradient(p) stored in *g: bit for bit the same numbers. The Newton steps of
  // the crossing search and the projections need both at every point, and sources whose two
  // share terms (Marschner-Lobb: the radius and its trigonometry) compute those once.
  virtual double value_and_gradient(const Vec3d& p, Vec3d* g) const;
  // Meshes live in this box (world coordinates).
  virtual Box domain() const = 0;
  // True for implicit functions: the surface is exact, so distances project by Newton steps.
  virtual bool analytic() const = 0;
  virtual double default_iso() const = 0;
  virtual std::string name() const = 0;
  // Value range of a volume (a crossing of iso is impossible outside it); implicit: -inf..inf.
  virtual double min_value() const;
  virtual double max_value() const;
  // Voxels along the longest axis of a volume (the reference lattice scales with it); 0 for
  // implicit functions.
  virtual int native_cells() const { return 0; }
  // An upper bound of |df/dx_axis| over the domain, or +inf if none is known. Rays take steps
  // of |f - iso| / bound where that is longer than their fixed step: no crossing can lie within.
  virtual double lipschitz(int axis) const;
  // Bounds {lo, hi} of the value on the line through p along `axis` inside the domain
  // (p[axis] is ignored): a ray whose line cannot reach iso has no crossing and is not marched.
  // Default: {-inf, +inf} (no bound known).
  virtual std::pair<double, double> line_range(const Vec3d& p, int axis) const;

  // Evaluation along one line parallel to `axis` (the LDI rays): line_terms(p, axis) computes,
  // once per line, the terms that do not change along it (p[axis] is ignored), and the *_on_line
  // functions evaluate points p of that line with them, bit for bit as value() and
  // value_and_gradient() (test LdimeshSource.LineEvaluationMatches). Default: no terms kept.
  struct LineTerms {
    double c[3] = {0, 0, 0};
  };
  virtual LineTerms line_terms(const Vec3d& p, int axis) const;
  virtual double value_on_line(const LineTerms& t, const Vec3d& p, int axis) const;
  virtual double value_and_gradient_on_line(const LineTerms& t, const Vec3d& p, int axis, Vec3d* g) const;
};

// The names implicit:NAME accepts.
std::vector<std::string> implicit_names();
bool is_implicit_spec(const std::string& spec);
// "implicit:NAME" or a volume spec (load_volume: NaN/Inf are refused there).
std::unique_ptr<ScalarSource> make_source(const std::string& spec, const ReaderOptions& reader = {});

}  // namespace hpv::ldi
