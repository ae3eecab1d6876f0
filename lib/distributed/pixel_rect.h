// A half-open rectangle of image pixels [x0, x1) x [y0, y1): the screen footprint of a brick and
// the region of one render job.
#pragma once
#include <algorithm>
#include <cstdint>

namespace hpv {

struct PixelRect {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;

  int width() const { return std::max(0, x1 - x0); }
  int height() const { return std::max(0, y1 - y0); }
  std::int64_t area() const { return std::int64_t(width()) * height(); }
  bool empty() const { return width() == 0 || height() == 0; }
  bool operator==(const PixelRect& o) const { return x0 == o.x0 && y0 == o.y0 && x1 == o.x1 && y1 == o.y1; }
};

inline PixelRect intersect(const PixelRect& a, const PixelRect& b) {
  return {std::max(a.x0, b.x0), std::max(a.y0, b.y0), std::min(a.x1, b.x1), std::min(a.y1, b.y1)};
}

}  // namespace hpv
