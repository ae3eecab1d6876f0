// A slab of constant density: nx = ny = n voxels of 1/n across [0,1]^2 and nz voxels across the
// thickness, origin 0, every voxel = value. The whole box is the slab, so a ray along z crosses
// exactly `thickness` of homogeneous medium, and the composited opacity is known in closed form:
// with transfer-function alpha a (the opacity of one reference length l = min spacing),
// 1 - (1 - a)^(thickness / l). The opacity-correction tests rely on that.
#include <limits>

#include "synthetic.h"

namespace hpv {
namespace synthetic {

Volume<float> make_slab(int n, double thickness, int nz, double value) {
  Volume<float> v;
  v.grid.dims = {n, n, nz};
  v.grid.spacing = {1.0 / n, 1.0 / n, thickness / nz};
  v.grid.origin = {0, 0, 0};
  fill(v, [&](int, int, int) { return value; });
  return v;
}

namespace {
Volume<float> make_from_args(const Args& a) {
  return make_slab(int(a.at("n")), a.at("thickness"), int(a.at("nz")), a.at("value"));
}
}  // namespace

DataSet slab_data_set() {
  const double inf = std::numeric_limits<double>::infinity();
  // value is stored as float: bound it well inside the float range (3.4e38).
  const double fmax = 1e38;
  return {"slab",
          "n x n x nz box [0,1]x[0,1]x[0,thickness] of constant value (opacity-correction tests)",
          {size_key(32),
           {"thickness", 0.25, false, 0, true, inf, "extent along z, world units"},
           {"nz", 8.0, true, 1, false, 2048, "voxels across the thickness"},
           {"value", 1.0, false, -fmax, false, fmax, "density of every voxel"}},
          &make_from_args};
}

}  // namespace synthetic
}  // namespace hpv
