// Embedded synthetic data sets, addressed by a spec "name?key=value&key=value" (the caller
// strips the "synthetic:" prefix of an input path). They need no files, so tests, benchmarks
// and examples can render known signals anywhere.
//
// Every data set is a Volume<float> whose voxel (i,j,k) is centred at origin + (i+0.5)*s (the
// convention of volume.h) and is sampled at that centre. Filling runs in parallel over z and is
// bit-identical for any OpenMP thread count: noise comes from a counter-based hash of
// (seed, voxel index), never from a shared sequential generator.
//
// Data sets (defaults in brackets; synthetic_help() prints the same table):
//   marschner-lobb  n[128] fm[6] alpha[0.25]  Marschner & Lobb (1994) test signal on [-1,1]^3,
//                   values in [0,1]; its high-frequency rings expose reconstruction filters.
//   hydrogen        n[128] extent[20]  |psi_{3,2,1}|^2 of the hydrogen atom on [-extent,extent]^3
//                   (Bohr radii), maximum 1; zero on the z axis and in the plane z = 0.
//   shepp-logan     n[256] noise[0] seed[1]  3-D modified Shepp-Logan head phantom on [-1,1]^3:
//                   piecewise-constant (homogeneous materials) plus optional Gaussian noise of
//                   standard deviation noise*(max-min).
//   sphere          n[64]  value 1 - |p| on [-1,1]^3: every isosurface v = c is the sphere of
//                   radius 1 - c about the origin, the gradient is -p/|p| (length exactly 1, pointing
//                   inwards), the maximum 1 is at the centre and the corners reach 1 - sqrt(3).
//   slab            n[32] thickness[0.25] nz[8] value[1]  an n x n x nz box of constant `value`,
//                   spacing (1/n, 1/n, thickness/nz), origin 0: a ray along z crosses exactly
//                   `thickness` of homogeneous medium (for opacity-correction tests).
#pragma once
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/volume.h"

namespace hpv {

// Builds the data set named by `spec`. Throws InputError("synthetic:<spec>: ...") for an unknown
// name or key, a repeated key, a value that is not a finite number, or one outside the key's
// range (n must be an integer in [2, 2048], noise >= 0, ...); the message lists what is valid.
AnyVolume make_synthetic(const std::string& spec);

// The data set names, in the order of synthetic_help().
std::vector<std::string> synthetic_names();

// One line per data set: name, keys with their defaults, and a short description.
std::string synthetic_help();

namespace synthetic {

// ---------------------------------------------------------------- data set descriptions
// A key of a spec: its default and the values it accepts (checked before the maker runs).
struct Key {
  std::string name;
  double default_value;
  bool integer;          // value must be integral
  double min;            // lower bound (inclusive unless min_exclusive)
  bool min_exclusive;
  double max;            // upper bound, inclusive; +inf for none
  std::string meaning;    // a few words for error messages
};

// The validated values of every key of a data set, defaults filled in.
using Args = std::map<std::string, double>;

struct DataSet {
  std::string name;
  std::string summary;
  std::vector<Key> keys;
  Volume<float> (*make)(const Args& args);
};

// Parses "key=value&key=value" against the keys of data set `set` (unknown or repeated keys,
// non-finite values and values outside a key's range throw InputError naming `where`);
// defaults fill the keys not given. Shared with other spec-addressed generators (lccvd).
Args parse_query(const std::string& set, const std::vector<Key>& keys, const std::string& query,
                 const std::string& where);

// The key `n` that every data set shares: n voxels per axis, 2 <= n <= 2048.
Key size_key(int default_n);

// Registration: one function per data set file.
DataSet marschner_lobb_data_set();
DataSet hydrogen_data_set();
DataSet shepp_logan_data_set();
DataSet sphere_data_set();
DataSet slab_data_set();

// ---------------------------------------------------------------- makers (usable directly)
Volume<float> make_marschner_lobb(int n, double fm, double alpha);
Volume<float> make_hydrogen(int n, double extent);
Volume<float> make_shepp_logan(int n, double noise, std::uint64_t seed);
Volume<float> make_sphere(int n);
Volume<float> make_slab(int n, double thickness, int nz, double value);

// The continuous fields the makers sample, exposed so tests compare against the formula.
double marschner_lobb_value(double x, double y, double z, double fm, double alpha);
double hydrogen_unnormalized(double x, double y, double z);  // (x^2+y^2) z^2 exp(-2r/3)
double shepp_logan_value(double x, double y, double z);       // sum over containing ellipsoids

// ---------------------------------------------------------------- shared helpers
// An n^3 grid on the cube [-h, h]^3 (origin -h, spacing 2h/n).
Grid cube_grid(int n, double half_extent);

// Centre of cell i of n on [-h, h], written as h(2i+1-n)/n so that centres are exactly mirror
// symmetric (x_i == -x_{n-1-i}) and, for odd n, the middle one is exactly 0.
inline double cell_centre(int i, int n, double half_extent) {
  return half_extent * double(2 * i + 1 - n) / double(n);
}

// Sets v.data[(k*ny + j)*nx + i] = value_at(i, j, k) for every voxel, in parallel over k. Each
// voxel depends only on its own indices, so the result is independent of the thread count.
template <class F>
void fill(Volume<float>& v, F value_at) {
  const int nx = v.grid.dims[0], ny = v.grid.dims[1], nz = v.grid.dims[2];
  v.data.assign(v.grid.voxel_count(), 0.0f);
  float* out = v.data.data();
#pragma omp parallel for schedule(static)
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        out[(std::size_t(k) * ny + j) * nx + i] = float(value_at(i, j, k));
}

// Output number `index` of a SplitMix64 stream seeded with `seed` (Steele et al. 2014): a pure
// function of its arguments, so voxels draw their noise independently and in any order.
std::uint64_t splitmix64_at(std::uint64_t seed, std::uint64_t index);

// A standard normal deviate for voxel `index` under `seed`: Box-Muller on two SplitMix64
// outputs (numbers 2*index and 2*index+1 of the stream).
double gaussian_at(std::uint64_t seed, std::uint64_t index);

}  // namespace synthetic
}  // namespace hpv
