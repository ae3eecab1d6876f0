// Random choices that every MPI rank reproduces bit for bit: std::mt19937_64's output sequence
// is fixed by the standard, but std::uniform_int_distribution and std::shuffle are not (each
// standard library maps the raw numbers differently), so the mapping is done here.
#pragma once
#include <cstdint>
#include <random>
#include <utility>
#include <vector>

namespace hpv {

// Uniform in [0, n) for n >= 1: modulo with rejection of the raw values below 2^64 mod n (the
// incomplete last block of n values), so every residue is equally likely.
inline std::uint64_t uniform_below(std::mt19937_64& rng, std::uint64_t n) {
  const std::uint64_t reject_below = (0 - n) % n;  // == 2^64 mod n
  std::uint64_t x = rng();
  while (x < reject_below) x = rng();
  return x % n;
}

// Fisher-Yates: a uniformly random permutation of v.
template <class T>
void deterministic_shuffle(std::vector<T>& v, std::mt19937_64& rng) {
  for (std::size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[uniform_below(rng, i)]);
}

}  // namespace hpv
