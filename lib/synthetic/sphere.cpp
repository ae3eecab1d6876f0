// A smooth solid ball: value 1 - |p| on [-1,1]^3. Its analytic properties make it the reference
// for shading and isosurface tests: the isosurface v = c is the sphere of radius 1 - c, the
// gradient is -p/|p| (unit length everywhere but the centre, pointing inwards, so shading
// normals point outwards), the maximum 1 is at the centre and the corners reach 1 - sqrt(3).
#include <cmath>

#include "synthetic.h"

namespace hpv {
namespace synthetic {

Volume<float> make_sphere(int n) {
  Volume<float> v;
  v.grid = cube_grid(n, 1.0);
  fill(v, [&](int i, int j, int k) {
    double x = cell_centre(i, n, 1.0), y = cell_centre(j, n, 1.0), z = cell_centre(k, n, 1.0);
    return 1.0 - std::sqrt(x * x + y * y + z * z);
  });
  return v;
}

namespace {
Volume<float> make_from_args(const Args& a) { return make_sphere(int(a.at("n"))); }
}  // namespace

DataSet sphere_data_set() {
  return {"sphere", "smooth ball 1 - |p| on [-1,1]^3: spherical isosurfaces, unit radial gradient",
          {size_key(64)}, &make_from_args};
}

}  // namespace synthetic
}  // namespace hpv
