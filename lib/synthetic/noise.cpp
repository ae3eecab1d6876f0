// Counter-based noise for the synthetic data sets: each voxel's deviate is a pure function of
// (seed, voxel index), so parallel filling gives the same volume for any thread count and any
// schedule, which a shared sequential generator could not.
#include <cmath>

#include "synthetic.h"

namespace hpv {
namespace synthetic {

namespace {
constexpr std::uint64_t kGoldenGamma = 0x9E3779B97F4A7C15ull;

// The SplitMix64 output function (Steele, Lea & Flood, "Fast splittable pseudorandom number
// generators", OOPSLA 2014), a bijective 64-bit mixer with full avalanche.
std::uint64_t mix64(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// A uniform deviate in (0, 1]: the top 53 bits, shifted by one ulp so that log() below never
// sees 0.
double unit_interval(std::uint64_t h) { return double((h >> 11) + 1) * 0x1.0p-53; }
}  // namespace

std::uint64_t splitmix64_at(std::uint64_t seed, std::uint64_t index) {
  // The sequential generator advances its state by the golden gamma before each output, so
  // output number `index` is mix(seed + (index + 1) * gamma) (arithmetic mod 2^64).
  return mix64(seed + (index + 1) * kGoldenGamma);
}

double gaussian_at(std::uint64_t seed, std::uint64_t index) {
  double u1 = unit_interval(splitmix64_at(seed, 2 * index));
  double u2 = unit_interval(splitmix64_at(seed, 2 * index + 1));
  // Box-Muller: sqrt(-2 ln u1) cos(2 pi u2) is standard normal for independent uniforms.
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

}  // namespace synthetic
}  // namespace hpv
