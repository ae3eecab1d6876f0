#include "vdi/half.h"

#include <cmath>
#include <cstring>

namespace hpv {

std::uint16_t float_to_half(float f) {
  std::uint32_t x;
  std::memcpy(&x, &f, sizeof x);
  const std::uint32_t sign = (x >> 16) & 0x8000u;
  const std::uint32_t ax = x & 0x7fffffffu;
  if (ax >= 0x7f800000u)  // infinity, or NaN (forced quiet so that truncating its payload keeps it NaN)
    return std::uint16_t(sign | 0x7c00u | (ax > 0x7f800000u ? 0x200u | ((ax >> 13) & 0x3ffu) : 0u));
  if (ax >= 0x477ff000u) return std::uint16_t(sign | 0x7c00u);  // >= 65520 rounds past 65504
  if (ax >= 0x38800000u) {
    // Normal: rebias the exponent (127 -> 15) and round the 13 dropped mantissa bits to even; a
    // carry out of the mantissa correctly increments the exponent.
    const std::uint32_t r = ax - 0x38000000u;
    return std::uint16_t(sign | ((r + 0x0fffu + ((r >> 13) & 1u)) >> 13));
  }
  if (ax <= 0x33000000u) return std::uint16_t(sign);  // <= 2^-25: rounds to zero (the tie to even)
  // Subnormal: the value in units of 2^-24 is m * 2^(e - 126) with the 24-bit mantissa m.
  const std::uint32_t e = ax >> 23;
  const std::uint32_t m = (ax & 0x7fffffu) | 0x800000u;
  const std::uint32_t shift = 126u - e;  // 14 .. 24
  std::uint32_t q = m >> shift;
  const std::uint32_t rem = m & ((1u << shift) - 1u), half = 1u << (shift - 1u);
  if (rem > half || (rem == half && (q & 1u))) ++q;  // q may become 0x400: the smallest normal
  return std::uint16_t(sign | q);
}

float half_to_float(std::uint16_t h) {
  const std::uint32_t sign = std::uint32_t(h & 0x8000u) << 16;
  const std::uint32_t e = (h >> 10) & 0x1fu, m = h & 0x3ffu;
  std::uint32_t x;
  if (e == 0) {
    float v = std::ldexp(float(m), -24);  // zero or subnormal, exact
    std::memcpy(&x, &v, sizeof x);
    x |= sign;
  } else if (e == 31) {
    x = sign | 0x7f800000u | (m << 13);
  } else {
    x = sign | ((e + 112u) << 23) | (m << 13);
  }
  float f;
  std::memcpy(&f, &x, sizeof f);
  return f;
}

}  // namespace hpv
