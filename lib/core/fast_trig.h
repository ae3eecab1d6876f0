#pragma once
// Inline double-precision sin, cos and sincos for moderate arguments (|x| <= kFastTrigMaxArg).
//
// Why: the analytic ldimesh sources (Marschner-Lobb above all) evaluate sines and cosines tens
// of millions of times per mesh; libm's out-of-line calls (~9.5 ns a cos, ~11 ns a sincos in a
// throughput loop, ~12 ns and ~20 ns of latency for small and large arguments) were ~28% of an
// N = 512 run. The ray marches are chains of dependent evaluations, so latency is what counts:
// these versions are inline, skip the reduction below pi/4, reduce in one round nearly always,
// evaluate the polynomials in Estrin's form, and share one reduction in sincos.
//
// How (the classic fdlibm scheme, written here for the bounded range only):
// - Reduction by pi/2, Cody-Waite: n = nearest integer to x 2/pi, t = x - n P1 exactly (P1 the
//   first 33 bits of pi/2: n P1 exact for |n| < 2^20, the difference by Sterbenz's lemma), then
//   hi + lo = t - n P1t (P1t the next 53 bits, ~85 bits of pi/2 in all, error <= |n| 2^-87 +
//   2^-81 absolute). Where |hi| < 2^-16 (x within 2^-16 of a nonzero multiple of pi/2) a second
//   round uses the 3-part split P1 + P2 + P2t instead (~118 bits): for |x| <= 128 no double lies
//   closer than 6.2e-19 to a nonzero multiple of pi/2 (x = 45.553093477052002; the test finds
//   it), where the second round's error (~|n| 2^-121) is still below 0.2 ulp of hi.
// - Kernels on [-pi/4, pi/4] (plus rounding slack) with the tail lo: fdlibm's minimax
//   polynomials (k_sin.c: |sin(x)/x - poly| <= 2^-58, k_cos.c: |cos(x) - poly| <= 2^-58),
//   coefficients as published there.
// Bound: error <= 1 ulp over the whole fast range, checked by tests/test_fast_trig.cpp against
// long double sinl/cosl (dense sweeps, random and tiny arguments, the doubles nearest and
// around the multiples of pi/4 and pi/2); measured max 0.83 ulp (glibc on the same sweep:
// 0.52). Beyond the range, and for Inf/NaN, the functions call std::sin / std::cos. Only +, -,
// * in double, no FMA (the build has none and must give the same bits on every x86-64),
// round-to-nearest assumed (the default). fast_sincos(x) gives exactly fast_sin(x), fast_cos(x).
#include <cmath>

namespace hpv {

constexpr double kFastTrigMaxArg = 128;

namespace fast_trig_detail {

// 2/pi and pieces of pi/2 (fdlibm e_rem_pio2.c: invpio2, pio2_1, pio2_1t, pio2_2, pio2_2t).
constexpr double kInvPio2 = 0x1.45f306dc9c883p-1;
constexpr double kPio2_1 = 0x1.921fb544p+0;          // first 33 bits of pi/2
constexpr double kPio2_1t = 0x1.0b4611a626331p-34;   // pi/2 - kPio2_1, rounded
constexpr double kPio2_2 = 0x1.0b4611a6p-34;         // next 33 bits
constexpr double kPio2_2t = 0x1.3198a2e037073p-69;   // pi/2 - kPio2_1 - kPio2_2, rounded

struct Reduced {
  double hi, lo;  // x - n pi/2 = hi + lo, |hi| <= pi/4 (1 + 2^-50), |lo| <= ulp(hi) / 2
  int n;
};

// Below this |hi| the one-round reduction's error (|n| 2^-87 + 2^-81 absolute: the rounding of
// kPio2_1t and of n kPio2_1t) could exceed 2^-62 relative; such x (within 2^-16 of a nonzero
// multiple of pi/2, about 1 in 50000) take the second round.
constexpr double kOneRoundMin = 0x1p-16;

inline Reduced reduce_pio2(double x) {
  // Round to nearest by the 1.5 * 2^52 shift (exact: |x * 2/pi| < 2^51).
  constexpr double kShift = 0x1.8p52;
  const double fn = (x * kInvPio2 + kShift) - kShift;
  const double t = x - fn * kPio2_1;  // exact: fn kPio2_1 has <= 41 bits, Sterbenz's lemma
  const int n = static_cast<int>(fn);
  {
    const double w = fn * kPio2_1t;
    const double hi = t - w;
    if (std::fabs(hi) >= kOneRoundMin) return {hi, (t - hi) - w, n};  // Fast2Sum: |t| >> |w|
  }
  // Second round (~118 bits of pi/2): t - n kPio2_2 - n kPio2_2t.
  const double w2 = fn * kPio2_2;  // exact
  const double r = t - w2;
  // (t - r) - w2 is the rounding error of r: exact either because |t| >= |w2| (Fast2Sum) or
  // because t - w2 is small enough to be representable (then r = t - w2 and the error is 0).
  const double w = fn * kPio2_2t - ((t - r) - w2);
  const double hi = r - w;
  return {hi, (r - hi) - w, n};  // Fast2Sum: |r| >> |w| ~ |n| 2e-21 in the fast range
}

// sin(x + y) for |x| <= ~pi/4, |y| <= ulp(x)/2: x + x^3 P(x^2) + y (1 - x^2/2), P fdlibm's
// k_sin.c polynomial (S1..S6, |sin(x)/x - (1 + x^2 P)| <= 2^-58 on [-pi/4, pi/4]), evaluated
// in Estrin's form (shorter dependency chain than Horner's; the ray marches are latency-bound).
inline double sin_kernel(double x, double y) {
  constexpr double S1 = -0x1.5555555555549p-3, S2 = 0x1.111111110f8a6p-7,
                   S3 = -0x1.a01a019c161d5p-13, S4 = 0x1.71de357b1fe7dp-19,
                   S5 = -0x1.ae5e68a2b9cebp-26, S6 = 0x1.5d93a5acfd57cp-33;
  const double z = x * x, z2 = z * z, z4 = z2 * z2;
  const double p = ((S1 + z * S2) + z2 * (S3 + z * S4)) + z4 * (S5 + z * S6);
  const double v = z * x;
  return x - ((0.5 * z * y - y) - v * p);  // x - (...): sin(-0) = -0
}

// cos(x + y) for |x| <= ~pi/4, |y| <= ulp(x)/2: 1 - x^2/2 + x^4 Q(x^2) - x y, Q fdlibm's k_cos.c
// polynomial (C1..C6, |cos(x) - (1 - x^2/2 + x^4 Q)| <= 2^-58), 1 - x^2/2 compensated as there,
// Q in Estrin's form.
inline double cos_kernel(double x, double y) {
  constexpr double C1 = 0x1.555555555554cp-5, C2 = -0x1.6c16c16c15177p-10,
                   C3 = 0x1.a01a019cb159p-16, C4 = -0x1.27e4f809c52adp-22,
                   C5 = 0x1.1ee9ebdb4b1c4p-29, C6 = -0x1.8fae9be8838d4p-37;
  const double z = x * x, z2 = z * z, z4 = z2 * z2;
  const double q = ((C1 + z * C2) + z2 * (C3 + z * C4)) + z4 * (C5 + z * C6);
  const double hz = 0.5 * z;
  const double w = 1 - hz;
  return w + (((1 - w) - hz) + (z2 * q - x * y));
}

}  // namespace fast_trig_detail

// sin(x) (kCos false) or cos(x) (kCos true): cos(x) = sin(x + pi/2), so cos takes sin's kernel
// and sign at the quadrant n + 1. |x| < pi/4 needs no reduction (n = 0, and the reduction would
// give hi = x, lo = 0 exactly: the shortcut changes no bit). The kernel and the sign are chosen
// by branches: along the rays the quadrant changes slowly and they predict well.
template <bool kCos>
inline double fast_sin_or_cos(double x) {
  using namespace fast_trig_detail;
  const double ax = std::fabs(x);
  if (ax < 0x1.921fb54442d18p-1) return kCos ? cos_kernel(x, 0) : sin_kernel(x, 0);
  if (!(ax <= kFastTrigMaxArg)) return kCos ? std::cos(x) : std::sin(x);
  const Reduced a = reduce_pio2(x);
  const int q = a.n + (kCos ? 1 : 0);
  const double v = (q & 1) ? cos_kernel(a.hi, a.lo) : sin_kernel(a.hi, a.lo);
  return (q & 2) ? -v : v;
}

inline double fast_sin(double x) { return fast_sin_or_cos<false>(x); }
inline double fast_cos(double x) { return fast_sin_or_cos<true>(x); }

inline void fast_sincos(double x, double* s, double* c) {
  using namespace fast_trig_detail;
  const double ax = std::fabs(x);
  if (ax < 0x1.921fb54442d18p-1) {
    *s = sin_kernel(x, 0);
    *c = cos_kernel(x, 0);
    return;
  }
  if (!(ax <= kFastTrigMaxArg)) {
    *s = std::sin(x);
    *c = std::cos(x);
    return;
  }
  const Reduced a = reduce_pio2(x);
  const double ks = sin_kernel(a.hi, a.lo), kc = cos_kernel(a.hi, a.lo);
  const double sv = (a.n & 1) ? kc : ks, cv = (a.n & 1) ? ks : kc;
  *s = (a.n & 2) ? -sv : sv;
  *c = ((a.n + 1) & 2) ? -cv : cv;
}

}  // namespace hpv
