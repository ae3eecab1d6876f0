#include "leap/quantize.h"

#include <cmath>

#include "leap/leap_volume.h"
#include "leap/lines.h"

namespace hpv::leap {
namespace {

// q for the physical value x: round((x - min) / (max - min) * 32767) clamped to [0, 32767]
// (the clamp only catches rounding at the ends of the range).
struct Quantizer {
  double min, inv;  // inv = 32767 / (max - min), or 0 for a constant volume
  std::uint16_t operator()(double x) const {
    const double t = (x - min) * inv + 0.5;
    // floor(t) by truncation, which equals it for t >= 0 (and is cheaper without SSE4.1).
    return std::uint16_t(t <= 0 ? 0 : t >= kLeapQuantMax ? kLeapQuantMax : int(t));
  }
};

template <class T>
void quantize_samples(const Volume<T>& v, const Quantizer& qz, std::vector<std::uint16_t>& out, int threads) {
  const std::size_t n = v.data.size();
  const T* src = v.data.data();
  std::uint16_t* dst = out.data();
  if constexpr (sizeof(T) <= 2) {
    // Integer samples: one lookup table over all stored values.
    std::vector<std::uint16_t> lut(std::size_t(1) << (8 * sizeof(T)));
    for (std::size_t s = 0; s < lut.size(); ++s) lut[s] = qz(v.physical(T(s)));
#pragma omp parallel for schedule(static) num_threads(threads)
    for (std::ptrdiff_t i = 0; i < std::ptrdiff_t(n); ++i) dst[i] = lut[src[i]];
  } else {
#pragma omp parallel for schedule(static) num_threads(threads)
    for (std::ptrdiff_t i = 0; i < std::ptrdiff_t(n); ++i) dst[i] = qz(v.physical(src[i]));
  }
}

}  // namespace

Quantized quantize_volume(const AnyVolume& v, int threads) {
  Quantized out;
  out.min_value = min_value_of(v);
  out.max_value = max_value_of(v);
  const double range = out.max_value - out.min_value;
  const bool constant = !(range > 0);
  out.offset = out.min_value;
  out.scale = constant ? 1.0 : range / kLeapQuantMax;
  const Quantizer qz{out.min_value, constant ? 0.0 : kLeapQuantMax / range};
  std::visit(
      [&](const auto& x) {
        // Huge pages for the output too (it becomes the leap volume's data); see WorkAllocator.
        out.q.reserve(x.data.size());
        advise_huge_pages(out.q.data(), x.data.size() * sizeof(std::uint16_t));
        out.q.resize(x.data.size());
        quantize_samples(x, qz, out.q, threads);
      },
      v);
  return out;
}

}  // namespace hpv::leap
