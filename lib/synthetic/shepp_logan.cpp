// The 3-D modified Shepp-Logan head phantom on [-1,1]^3: ten ellipsoids, each adding its
// density to the points it contains. The 2-D phantom of L. A. Shepp and B. F. Logan ("The
// Fourier reconstruction of a head section", IEEE Trans. Nucl. Sci. 21, 1974) was extended to
// 3-D by Kak & Slaney ("Principles of Computerized Tomographic Imaging", 1988, ch. 3) and by
// P. Toft (PhD thesis, 1996, pp. 199-200); the table below is Toft's, as distributed with
// M. Schabel's Matlab phantom3d ("Modified Shepp-Logan") and ODL. "Modified" means the higher
// contrasts (1, -0.8, -0.2, ...) instead of (2, -0.98, -0.02, ...), so that the inner
// structures are visible without windowing.
//
// Every ellipsoid is rotated about the z axis only: the table's Euler angles (phi, theta, psi)
// all have theta = 0, and then the z-x-z rotation Rz(phi) Rx(0) Rz(psi) is Rz(phi + psi).
// Centres are geometric (world coordinates), as in the 2-D phantom and Kak & Slaney.
//
// The phantom is piecewise constant: every voxel holds the sum of a subset of the ten
// densities, so it consists of a few homogeneous materials (space-skipping relies on that).
// Optional noise is additive Gaussian with standard deviation noise * (max - min), drawn per
// voxel from (seed, voxel index).
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "synthetic.h"

namespace hpv {
namespace synthetic {

namespace {

struct Ellipsoid {
  int density_tenths;  // the density is a multiple of 0.1; see shepp_logan_value
  double a, b, c;     // semi-axes along the ellipsoid's own x, y, z
  double x0, y0, z0;  // centre
  double phi_deg, psi_deg;  // Euler angles; the rotation about z is phi + psi (theta = 0)
};

// clang-format off
const Ellipsoid kEllipsoids[10] = {
    // A*10   a      b      c      x0     y0      z0    phi  psi
    {  10, .6900, .9200, .8100,  0.00,  0.0000,  0.00,   0,   0},  // skull
    {  -8, .6624, .8740, .7800,  0.00, -0.0184,  0.00,   0,   0},  // brain
    {  -2, .1100, .3100, .2200,  0.22,  0.0000,  0.00, -18,  10},  // ventricles
    {  -2, .1600, .4100, .2800, -0.22,  0.0000,  0.00,  18,  10},
    {   1, .2100, .2500, .4100,  0.00,  0.3500, -0.15,   0,   0},
    {   1, .0460, .0460, .0500,  0.00,  0.1000,  0.25,   0,   0},
    {   1, .0460, .0460, .0500,  0.00, -0.1000,  0.25,   0,   0},
    {   1, .0460, .0230, .0500, -0.08, -0.6050,  0.00,   0,   0},
    {   1, .0230, .0230, .0200,  0.00, -0.6060,  0.00,   0,   0},
    {   1, .0230, .0460, .0200,  0.06, -0.6050,  0.00,   0,   0},
};
// clang-format on

// An ellipsoid prepared for point tests: the rotation's cosine and sine are computed once,
// not per voxel and ellipsoid.
struct PlacedEllipsoid {
  int density_tenths;
  double inv_a2, inv_b2, inv_c2, x0, y0, z0, cb, sb;
};

const std::vector<PlacedEllipsoid>& placed_ellipsoids() {
  static const std::vector<PlacedEllipsoid> placed = [] {
    std::vector<PlacedEllipsoid> p;
    for (const Ellipsoid& e : kEllipsoids) {
      double beta = (e.phi_deg + e.psi_deg) * M_PI / 180.0;
      p.push_back({e.density_tenths, 1 / (e.a * e.a), 1 / (e.b * e.b), 1 / (e.c * e.c), e.x0, e.y0, e.z0,
                   std::cos(beta), std::sin(beta)});
    }
    return p;
  }();
  return placed;
}

// Whether p lies in the ellipsoid: rotate p - centre by -angle about z into the ellipsoid's
// frame and test the quadric (the boundary counts as inside, as in phantom3d).
bool contains(const PlacedEllipsoid& e, double x, double y, double z) {
  double dx = x - e.x0, dy = y - e.y0, dz = z - e.z0;
  double u = e.cb * dx + e.sb * dy, v = -e.sb * dx + e.cb * dy;
  return u * u * e.inv_a2 + v * v * e.inv_b2 + dz * dz * e.inv_c2 <= 1.0;
}

// Adds deterministic Gaussian noise of standard deviation sigma to every voxel.
void add_noise(Volume<float>& v, double sigma, std::uint64_t seed) {
  const std::size_t per_slice = std::size_t(v.grid.dims[0]) * v.grid.dims[1];
  const int nz = v.grid.dims[2];
  float* d = v.data.data();
#pragma omp parallel for schedule(static)
  for (int k = 0; k < nz; ++k)
    for (std::size_t idx = k * per_slice; idx < (k + 1) * per_slice; ++idx)
      d[idx] = float(double(d[idx]) + sigma * gaussian_at(seed, idx));
}

}  // namespace

double shepp_logan_value(double x, double y, double z) {
  // Summing integer tenths keeps every material exact: skull + brain + ventricle is 0, not the
  // -5.6e-17 of 1 - 0.8 - 0.2 in floating point, so equal materials get equal values.
  int tenths = 0;
  for (const PlacedEllipsoid& e : placed_ellipsoids())
    if (contains(e, x, y, z)) tenths += e.density_tenths;
  return tenths / 10.0;
}

Volume<float> make_shepp_logan(int n, double noise, std::uint64_t seed) {
  Volume<float> v;
  v.grid = cube_grid(n, 1.0);
  fill(v, [&](int i, int j, int k) {
    return shepp_logan_value(cell_centre(i, n, 1.0), cell_centre(j, n, 1.0), cell_centre(k, n, 1.0));
  });
  if (noise > 0) {
    auto mm = std::minmax_element(v.data.begin(), v.data.end());
    add_noise(v, noise * (double(*mm.second) - double(*mm.first)), seed);
  }
  return v;
}

namespace {
Volume<float> make_from_args(const Args& a) {
  return make_shepp_logan(int(a.at("n")), a.at("noise"), std::uint64_t(a.at("seed")));
}
}  // namespace

DataSet shepp_logan_data_set() {
  const double inf = std::numeric_limits<double>::infinity();
  return {"shepp-logan",
          "3-D modified Shepp-Logan head phantom on [-1,1]^3 (homogeneous materials), optional "
          "Gaussian noise of std noise*(max-min)",
          {size_key(256),
           {"noise", 0.0, false, 0, false, inf, "noise std as a fraction of max - min"},
           // Integral doubles are exact up to 2^53, so the seed is read without rounding.
           {"seed", 1.0, true, 0, false, 9007199254740992.0, "noise seed"}},
          &make_from_args};
}

}  // namespace synthetic
}  // namespace hpv
