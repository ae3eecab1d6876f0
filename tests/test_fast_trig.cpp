// core/fast_trig.h against long double sinl/cosl (x87, 64-bit significand: its own error is
// ~2^-11 of a double ulp). The bound asserted is 1 ulp of the correctly rounded result over the
// whole fast range |x| <= kFastTrigMaxArg; beyond it the functions must be std::sin/std::cos.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "core/fast_trig.h"

namespace {

using hpv::fast_cos;
using hpv::fast_sin;
using hpv::fast_sincos;
using hpv::kFastTrigMaxArg;

constexpr long double kPio2L = 1.5707963267948966192313216916397514L;

// |got - ref| in units of the double ulp of ref's binade (2^-1074 below the normal range).
double ulp_error(double got, long double ref) {
  if (ref == 0) return got == 0 ? 0 : std::numeric_limits<double>::infinity();
  int e;
  (void)std::frexp(ref, &e);  // ref = m 2^e, m in [0.5, 1): the double ulp there is 2^(e-53)
  long double ulp = std::ldexp(1.0L, e - 53);
  if (ulp < 0x1p-1074L) ulp = 0x1p-1074L;
  return static_cast<double>(std::fabs(static_cast<long double>(got) - ref) / ulp);
}

uint64_t bits(double d) {
  uint64_t u;
  std::memcpy(&u, &d, 8);
  return u;
}

struct MaxError {
  double sin = 0, cos = 0, sin_at = 0, cos_at = 0;
  long sincos_mismatch = 0, count = 0;
  void check(double x) {
    const double s = fast_sin(x), c = fast_cos(x);
    const double es = ulp_error(s, sinl(x)), ec = ulp_error(c, cosl(x));
    if (es > sin) sin = es, sin_at = x;
    if (ec > cos) cos = ec, cos_at = x;
    double s2, c2;
    fast_sincos(x, &s2, &c2);
    if (bits(s2) != bits(s) || bits(c2) != bits(c)) ++sincos_mismatch;
    ++count;
  }
  void expect_within(double bound, const char* what) const {
    EXPECT_LE(sin, bound) << what << ": sin at " << sin_at;
    EXPECT_LE(cos, bound) << what << ": cos at " << cos_at;
    EXPECT_EQ(sincos_mismatch, 0) << what << ": fast_sincos differs from fast_sin/fast_cos";
    std::printf("[ fast_trig] %-34s %9ld points: max sin %.4f ulp (x = %.17g), cos %.4f ulp (x = %.17g)\n",
                what, count, sin, sin_at, cos, cos_at);
  }
};

double step_ulps(double x, int k) {
  for (int i = 0; i < std::abs(k); ++i) x = std::nextafter(x, k > 0 ? HUGE_VAL : -HUGE_VAL);
  return x;
}

TEST(FastTrig, DenseSweepOfTheWholeRange) {
  MaxError m;
  const long n = 6000000;
  // An offset keeps the points off the round numbers; both signs.
  for (long i = 0; i <= n; ++i) m.check(-kFastTrigMaxArg + (2 * kFastTrigMaxArg) * (double(i) / n) + 3.3e-7);
  m.check(kFastTrigMaxArg);
  m.check(-kFastTrigMaxArg);
  m.expect_within(1.0, "sweep |x| <= 128");
}

TEST(FastTrig, DenseSweepOfTheSourcesArguments) {
  // Marschner-Lobb: pi r / 2 (r up to ~1.8) and the phase 2 pi 6 cos(.) in [-37.7, 37.7];
  // slices: 5x + 15y + 6z on [-1.5, 1.5]^3 (|.| <= 39).
  MaxError m;
  const long n = 4000000;
  for (long i = 0; i <= n; ++i) m.check(-40 + 80 * (double(i) / n) + 1.1e-8);
  m.expect_within(1.0, "sweep |x| <= 40");
}

TEST(FastTrig, KernelIntervalAndRandomArguments) {
  MaxError k;
  const long n = 2000000;
  for (long i = 0; i <= n; ++i) k.check(-0.8 + 1.6 * (double(i) / n));
  k.expect_within(1.0, "sweep |x| <= 0.8 (no reduction)");
  // Random: uniform over the range, and log-uniform magnitudes from 2^-1074 up.
  MaxError r;
  std::mt19937_64 gen(12345);
  std::uniform_real_distribution<double> uni(-kFastTrigMaxArg, kFastTrigMaxArg);
  std::uniform_real_distribution<double> expo(-1074, 7);
  for (int i = 0; i < 1000000; ++i) {
    r.check(uni(gen));
    const double x = std::ldexp(1.0, int(expo(gen))) * (1 + double(gen() >> 12) * 0x1p-52);
    if (x <= kFastTrigMaxArg) {
      r.check(x);
      r.check(-x);
    }
  }
  r.expect_within(1.0, "random uniform and log-uniform");
}

// The doubles nearest the multiples of pi/4 (quadrant boundaries at odd multiples, zeros of sin
// or cos at the multiples of pi/2, where the reduction's precision matters most) and their
// neighbours.
TEST(FastTrig, NearMultiplesOfPiOver4) {
  MaxError m;
  double closest = HUGE_VAL, closest_at = 0;  // min |x - n pi/2| over nonzero n
  const int nmax = int(kFastTrigMaxArg / (kPio2L / 2)) + 1;
  for (int k = -nmax; k <= nmax; ++k) {
    const double x0 = static_cast<double>(k * (kPio2L / 2));
    for (int d = -64; d <= 64; ++d) {
      const double x = step_ulps(x0, d);
      if (std::fabs(x) > kFastTrigMaxArg) continue;
      m.check(x);
      if (k != 0 && k % 2 == 0) {
        // |x - n pi/2| = |sin| or |cos| of x to far below the sizes involved.
        const long double dist = (k / 2) % 2 == 0 ? std::fabs(sinl(x)) : std::fabs(cosl(x));
        if (dist < closest) closest = static_cast<double>(dist), closest_at = x;
      }
    }
  }
  m.expect_within(1.0, "near k pi/4, +-64 ulps");
  std::printf("[ fast_trig] closest double to a nonzero multiple of pi/2: %.3g (x = %.17g)\n", closest,
              closest_at);
  // The reduction's error is about |n| 2^-121 absolute (pi/2's 3-part split and the product
  // n P2t), i.e. at most ~0.2 ulp of hi at the closest approach, measured 6.19e-19 at
  // x = 45.553093477052002 (n = 29); its Fast2Sum needs |r| >> |n P2t| ~ 6e-20 there.
  EXPECT_GT(closest, 5e-19);
}

// Around the switch between one and two reduction rounds (|x - n pi/2| = 2^-16) and closer in.
TEST(FastTrig, AroundTheSecondReductionRound) {
  MaxError m;
  const int nmax = int(kFastTrigMaxArg / kPio2L);
  for (int n = -nmax; n <= nmax; ++n) {
    if (n == 0) continue;
    const long double c = n * kPio2L;
    for (int k = -2000; k <= 2000; ++k) {
      const double x = static_cast<double>(c + k * 0x1p-25L);  // |offset| up to ~2^-14
      if (std::fabs(x) <= kFastTrigMaxArg) m.check(x);
    }
  }
  m.expect_within(1.0, "|x - n pi/2| <= 2^-14");
}

TEST(FastTrig, SpecialPoints) {
  MaxError m;
  const double pts[] = {0.0, 1e-300, 0x1p-1074, 0x1p-1022, 0x1p-27, 0x1p-26, 1e-8, 1e-5, 0.5, 1.0,
                        0.78539816339744828, 0.78539816339744839, 2.3561944901923448, 3.1415926535897931,
                        1.5707963267948966, 4.7123889803846897, 6.2831853071795862, 100.0, 127.99999999999999};
  for (double x : pts) {
    m.check(x);
    m.check(-x);
  }
  m.expect_within(1.0, "special points");
  // Exact values and the sign of zero.
  EXPECT_EQ(bits(fast_sin(0.0)), bits(0.0));
  EXPECT_EQ(bits(fast_sin(-0.0)), bits(-0.0));
  EXPECT_EQ(fast_cos(0.0), 1.0);
  EXPECT_EQ(fast_cos(-0.0), 1.0);
  EXPECT_EQ(fast_sin(0x1p-1074), 0x1p-1074);
  EXPECT_EQ(fast_sin(-1e-300), -1e-300);
  EXPECT_EQ(fast_cos(1e-300), 1.0);
  EXPECT_EQ(fast_sin(0x1p-27), std::sin(0x1p-27));
  // Odd and even.
  for (double x : {0.3, 1.0, 2.0, 3.0, 5.5, 37.7, 100.0}) {
    EXPECT_EQ(fast_sin(-x), -fast_sin(x)) << x;
    EXPECT_EQ(fast_cos(-x), fast_cos(x)) << x;
  }
}

TEST(FastTrig, OutOfRangeFallsBackToLibm) {
  const double big = std::nextafter(kFastTrigMaxArg, HUGE_VAL);
  const double pts[] = {big, 128.5, 200.0, 1e3, 1e6, 1e22, 1e300, std::numeric_limits<double>::max()};
  for (double p : pts) {
    for (double x : {p, -p}) {
      EXPECT_EQ(bits(fast_sin(x)), bits(std::sin(x))) << x;
      EXPECT_EQ(bits(fast_cos(x)), bits(std::cos(x))) << x;
      double s, c;
      fast_sincos(x, &s, &c);
      EXPECT_EQ(bits(s), bits(std::sin(x))) << x;
      EXPECT_EQ(bits(c), bits(std::cos(x))) << x;
    }
  }
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  for (double x : {inf, -inf, nan}) {
    EXPECT_TRUE(std::isnan(fast_sin(x))) << x;
    EXPECT_TRUE(std::isnan(fast_cos(x))) << x;
    double s, c;
    fast_sincos(x, &s, &c);
    EXPECT_TRUE(std::isnan(s) && std::isnan(c)) << x;
  }
}

}  // namespace
