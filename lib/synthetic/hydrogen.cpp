// Probability density of the hydrogen atom in the state n = 3, l = 2, m = 1.
//
// Derivation (e.g. D. J. Griffiths, "Introduction to Quantum Mechanics", Tables 4.3 and 4.7):
//   psi_{3,2,1}(r, theta, phi) = R_{3,2}(r) Y_2^1(theta, phi),
//   R_{3,2}(r)  = 4 / (81 sqrt(30)) a^{-3/2} (r/a)^2 exp(-r / (3a)),
//   Y_2^1       = -sqrt(15 / (8 pi)) sin(theta) cos(theta) exp(i phi),
// so, in Bohr radii (a = 1) and up to the constant factor,
//   |psi|^2 ~ r^4 exp(-2r/3) sin^2(theta) cos^2(theta) = (x^2 + y^2) z^2 exp(-2r/3),
// using r sin(theta) = sqrt(x^2 + y^2) and r cos(theta) = z. The Cartesian form needs no
// angles (no 0/0 at the origin). The density vanishes on the z axis (sin theta = 0) and in the
// plane z = 0 (cos theta = 0); its maximum 324 exp(-4) lies at r = 6 (d/dr r^4 e^{-2r/3} = 0),
// theta = 45 or 135 degrees: a double ring of lobes above and below the xy plane.
//
// The volume is normalized by its largest sample, so that its maximum is exactly 1 whatever
// the grid (the analytic maximum is not generally a voxel centre).
#include <algorithm>
#include <cmath>
#include <string>

#include "core/error.h"
#include "synthetic.h"

namespace hpv {
namespace synthetic {

double hydrogen_unnormalized(double x, double y, double z) {
  double r = std::sqrt(x * x + y * y + z * z);
  return (x * x + y * y) * z * z * std::exp(-2.0 * r / 3.0);
}

namespace {
// Largest sample of the density over the grid; max is exact, so the reduction order (and the
// thread count) cannot change it.
double largest_sample(int n, double extent) {
  double m = 0;
#pragma omp parallel for reduction(max : m) schedule(static)
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i)
        m = std::max(m, hydrogen_unnormalized(cell_centre(i, n, extent), cell_centre(j, n, extent),
                                              cell_centre(k, n, extent)));
  return m;
}
}  // namespace

Volume<float> make_hydrogen(int n, double extent) {
  // Normalizing in double (two passes) keeps far-out samples from underflowing in float first.
  double peak = largest_sample(n, extent);
  if (!(peak > 0))
    throw InputError("the density underflows to 0 at every voxel centre (extent " +
                     std::to_string(extent) + " is too large for n = " + std::to_string(n) + ")");
  Volume<float> v;
  v.grid = cube_grid(n, extent);
  fill(v, [&](int i, int j, int k) {
    return hydrogen_unnormalized(cell_centre(i, n, extent), cell_centre(j, n, extent),
                                 cell_centre(k, n, extent)) / peak;
  });
  return v;
}

namespace {
Volume<float> make_from_args(const Args& a) { return make_hydrogen(int(a.at("n")), a.at("extent")); }
}  // namespace

DataSet hydrogen_data_set() {
  return {"hydrogen",
          "|psi_{3,2,1}|^2 of the hydrogen atom on [-extent,extent]^3 (Bohr radii), maximum 1",
          {size_key(128), {"extent", 20.0, false, 0, true, 1e4, "half width of the cube, Bohr radii"}},
          &make_from_args};
}

}  // namespace synthetic
}  // namespace hpv
