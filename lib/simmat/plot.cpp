#include "simmat/plot.h"

#include <algorithm>
#include <cmath>

namespace hpv::simmat {

namespace {

constexpr int kMargin = 64;  // room for a signal plot beside each axis

void put(Image& img, int x, int y, float r, float g, float b) {
  if (x < 0 || y < 0 || x >= img.width || y >= img.height) return;
  float* p = img.pixel(x, y);
  p[0] = r; p[1] = g; p[2] = b; p[3] = 1.f;
}

void draw_segment(Image& img, double x0, double y0, double x1, double y1, const float* c) {
  const int steps = int(std::ceil(std::max(std::abs(x1 - x0), std::abs(y1 - y0)) * 2)) + 1;
  for (int k = 0; k <= steps; ++k) {
    const double t = double(k) / steps;
    put(img, int(std::lround(x0 + t * (x1 - x0))), int(std::lround(y0 + t * (y1 - y0))), c[0], c[1], c[2]);
  }
}

}  // namespace

Image plot_matrix(const float* a, const float* b, int T, bool self, const LineParams& p) {
  if (self) b = a;
  const int n = state_count(T, p);
  Image img(n + kMargin, n + kMargin);
  for (float& v : img.rgba) v = 1.f;
  // matrix cell (i, j) at pixel (kMargin + j, n - 1 - i): time runs right and up
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const float grey = float(std::min(1.0, state_distance(a, b, i, j, p) / 0.5));
      put(img, kMargin + j, n - 1 - i, grey, grey, grey);
    }
  const float red[3] = {0.85f, 0.1f, 0.1f}, blue[3] = {0.1f, 0.2f, 0.9f};
  // normalized signals: a left of the matrix (value to the left), b below it (value downwards)
  for (int t = 0; t + 1 < n; ++t) {
    draw_segment(img, kMargin - 4 - a[t] * (kMargin - 8), n - 1 - t, kMargin - 4 - a[t + 1] * (kMargin - 8), n - 2 - t, blue);
    draw_segment(img, kMargin + t, n + 4 + b[t] * (kMargin - 8), kMargin + t + 1, n + 4 + b[t + 1] * (kMargin - 8), red);
  }
  auto lines = similarity_lines(a, b, T, self, p, true);
  for (std::size_t k = 0; k < lines.size(); ++k) {
    // distinct, deterministic hues per line
    const double h = std::fmod(k * 0.61803398875, 1.0) * 6.0;
    const float c[3] = {float(std::clamp(std::abs(h - 3) - 1, 0.0, 1.0)), float(std::clamp(2 - std::abs(h - 2), 0.0, 1.0)),
                        float(std::clamp(2 - std::abs(h - 4), 0.0, 1.0))};
    const auto& pts = lines[k].pts;
    for (std::size_t q = 0; q + 1 < pts.size(); ++q)
      draw_segment(img, kMargin + pts[q][1], n - 1 - pts[q][0], kMargin + pts[q + 1][1], n - 1 - pts[q + 1][0], c);
  }
  return img;
}

}  // namespace hpv::simmat
