#include "image.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace hpv {

ImageError compare_images(const Image& a, const Image& b, bool include_alpha) {
  if (a.width != b.width || a.height != b.height)
    throw InputError("cannot compare images of different sizes (" + std::to_string(a.width) + "x" +
                     std::to_string(a.height) + " vs " + std::to_string(b.width) + "x" +
                     std::to_string(b.height) + ")");
  double sum = 0, mx = 0;
  std::size_t count = 0;
  const int channels = include_alpha ? 4 : 3;
  for (std::size_t p = 0; p < a.rgba.size(); p += 4) {
    for (int c = 0; c < channels; ++c) {
      double d = std::fabs(double(a.rgba[p + c]) - double(b.rgba[p + c]));
      sum += d * d;
      mx = std::max(mx, d);
      ++count;
    }
  }
  ImageError e;
  e.rmse = count ? std::sqrt(sum / count) : 0.0;
  e.max_abs = mx;
  return e;
}

}  // namespace hpv
