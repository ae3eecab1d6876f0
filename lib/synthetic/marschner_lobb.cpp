// The Marschner-Lobb test signal (S. R. Marschner and R. J. Lobb, "An evaluation of
// reconstruction filters for volume rendering", IEEE Visualization 1994):
//
//   rho(x,y,z) = (1 - sin(pi z / 2) + alpha (1 + rho_r(sqrt(x^2 + y^2)))) / (2 (1 + alpha)),
//   rho_r(r)   = cos(2 pi f_M cos(pi r / 2)),
//
// on [-1,1]^3 with f_M = 6 and alpha = 0.25. Most of its energy lies close to the Nyquist
// limit of a 40^3 sampling, so reconstruction and gradient filters show their aliasing as
// broken rings. Values lie in [0, 1]: 1 - sin in [0, 2], alpha (1 + rho_r) in [0, 2 alpha].
#include <cmath>
#include <limits>

#include "synthetic.h"

namespace hpv {
namespace synthetic {

double marschner_lobb_value(double x, double y, double z, double fm, double alpha) {
  double r = std::sqrt(x * x + y * y);
  double rho_r = std::cos(2 * M_PI * fm * std::cos(M_PI * r / 2));
  return (1 - std::sin(M_PI * z / 2) + alpha * (1 + rho_r)) / (2 * (1 + alpha));
}

Volume<float> make_marschner_lobb(int n, double fm, double alpha) {
  Volume<float> v;
  v.grid = cube_grid(n, 1.0);
  fill(v, [&](int i, int j, int k) {
    return marschner_lobb_value(cell_centre(i, n, 1.0), cell_centre(j, n, 1.0),
                                cell_centre(k, n, 1.0), fm, alpha);
  });
  return v;
}

namespace {
Volume<float> make_from_args(const Args& a) {
  return make_marschner_lobb(int(a.at("n")), a.at("fm"), a.at("alpha"));
}
}  // namespace

DataSet marschner_lobb_data_set() {
  const double inf = std::numeric_limits<double>::infinity();
  return {"marschner-lobb",
          "Marschner-Lobb test signal on [-1,1]^3, values in [0,1] (IEEE Vis 1994)",
          {size_key(128),
           {"fm", 6.0, false, 0, false, inf, "ring frequency f_M"},
           {"alpha", 0.25, false, 0, false, inf, "weight of the radial rings"}},
          &make_from_args};
}

}  // namespace synthetic
}  // namespace hpv
