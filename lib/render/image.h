// A float RGBA image; row 0 is the top row. Colour is linear, already composited over the
// background; alpha is the accumulated opacity of the ray.
#pragma once
#include <vector>

namespace hpv {

struct Image {
  int width = 0, height = 0;
  std::vector<float> rgba;  // 4 floats per pixel, row-major from the top

  Image() = default;
  Image(int w, int h) : width(w), height(h), rgba(std::size_t(w) * h * 4, 0.f) {}
  float* pixel(int x, int y) { return &rgba[(std::size_t(y) * width + x) * 4]; }
  const float* pixel(int x, int y) const { return &rgba[(std::size_t(y) * width + x) * 4]; }
};

// Root-mean-square and maximum absolute difference over the RGB channels (alpha too if asked).
struct ImageError {
  double rmse = 0, max_abs = 0;
};
ImageError compare_images(const Image& a, const Image& b, bool include_alpha = false);

}  // namespace hpv
