// HPV_HD marks functions that run on the host and, under nvcc, on the device too.
// Per-ray and per-sample code is written once with it and called by both the OpenMP
// and the CUDA drivers, so that the two compute the same function.
#pragma once
#include <math.h>

#if defined(__CUDACC__)
#define HPV_HD __host__ __device__ __forceinline__
#else
#define HPV_HD inline
#endif

// HPV_HD_HOT: per-sample helpers that must inline into the ray loops on the host as they do
// under nvcc (GCC left the leap stencil reads and the TF table lookup out of line there: 10 %
// and 12 % of a CT-head frame).
#if defined(__CUDACC__) || !defined(__GNUC__)
#define HPV_HD_HOT HPV_HD
#else
#define HPV_HD_HOT inline __attribute__((always_inline))
#endif

namespace hpv {
// Overloads for float and double that map to the C math functions available both on the
// host and on the device (std:: overloads are not guaranteed in device code).
HPV_HD float hsqrt(float x) { return sqrtf(x); }
HPV_HD double hsqrt(double x) { return sqrt(x); }
HPV_HD float hfloor(float x) { return floorf(x); }
HPV_HD double hfloor(double x) { return floor(x); }
HPV_HD float hceil(float x) { return ceilf(x); }
HPV_HD double hceil(double x) { return ceil(x); }
HPV_HD float habs(float x) { return fabsf(x); }
HPV_HD double habs(double x) { return fabs(x); }
HPV_HD float hpow(float x, float y) { return powf(x, y); }
HPV_HD double hpow(double x, double y) { return pow(x, y); }
HPV_HD float hexpm1(float x) { return expm1f(x); }
HPV_HD double hexpm1(double x) { return expm1(x); }
HPV_HD float hlog1p(float x) { return log1pf(x); }
HPV_HD double hlog1p(double x) { return log1p(x); }
// 2^n for -126 <= n <= 127, exactly, from the exponent bits.
HPV_HD float hexp2_int(int n) {
#if defined(__CUDA_ARCH__)
  return __int_as_float((n + 127) << 23);
#else
  unsigned bits = unsigned(n + 127) << 23;
  float f;
  __builtin_memcpy(&f, &bits, sizeof f);
  return f;
#endif
}
template <class T> HPV_HD T hmin(T a, T b) { return b < a ? b : a; }
template <class T> HPV_HD T hmax(T a, T b) { return a < b ? b : a; }
template <class T> HPV_HD T hclamp(T x, T lo, T hi) { return hmin(hmax(x, lo), hi); }
}  // namespace hpv
