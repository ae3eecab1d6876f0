#include "fragments.h"

#include <algorithm>
#include <cstring>

#include "core/error.h"

namespace hpv {

Fragment crop(const Fragment& f, const PixelRect& r) {
  const PixelRect c = intersect(f.rect, r);
  if (c.empty()) return Fragment(f.brick, PixelRect{});
  Fragment out(f.brick, c);
  for (int y = c.y0; y < c.y1; ++y) {
    const std::size_t src = f.index(c.x0, y), dst = out.index(c.x0, y);
    std::copy_n(&f.rgba[src * 4], std::size_t(c.width()) * 4, &out.rgba[dst * 4]);
    std::copy_n(&f.first[src], std::size_t(c.width()), &out.first[dst]);
  }
  return out;
}

namespace {

struct Layer {
  std::int32_t first;
  const float* rgba;
};

}  // namespace

void composite_fragments(const std::vector<Fragment>& frags, const PixelRect& region, Vec3f background, Image* img) {
  const PixelRect reg = intersect(region, PixelRect{0, 0, img->width, img->height});
  if (reg.empty()) return;
  // Counting sort of the layers by pixel, then each pixel's few layers by `first`.
  const std::size_t w = reg.width(), n = std::size_t(reg.area());
  std::vector<std::uint32_t> offset(n + 1, 0);
  auto for_each_layer = [&](const auto& fn) {
    for (const Fragment& f : frags) {
      const PixelRect c = intersect(f.rect, reg);
      for (int y = c.y0; y < c.y1; ++y)
        for (int x = c.x0; x < c.x1; ++x) {
          const std::size_t i = f.index(x, y);
          if (f.first[i] >= 0) fn(std::size_t(y - reg.y0) * w + (x - reg.x0), Layer{f.first[i], &f.rgba[i * 4]});
        }
    }
  };
  for_each_layer([&](std::size_t p, const Layer&) { ++offset[p + 1]; });
  for (std::size_t p = 0; p < n; ++p) offset[p + 1] += offset[p];
  std::vector<Layer> layers(offset[n]);
  std::vector<std::uint32_t> fill(offset.begin(), offset.end() - 1);
  for_each_layer([&](std::size_t p, const Layer& l) { layers[fill[p]++] = l; });
#pragma omp parallel for schedule(static)
  for (int y = reg.y0; y < reg.y1; ++y)
    for (int x = reg.x0; x < reg.x1; ++x) {
      const std::size_t p = std::size_t(y - reg.y0) * w + (x - reg.x0);
      Layer* b = layers.data() + offset[p];
      Layer* e = layers.data() + offset[p + 1];
      std::sort(b, e, [](const Layer& a, const Layer& c) { return a.first < c.first; });
      double c[3] = {0, 0, 0}, t = 1;
      for (Layer* l = b; l != e; ++l) {
        for (int k = 0; k < 3; ++k) c[k] += t * l->rgba[k];
        t *= 1.0 - l->rgba[3];
      }
      float* px = img->pixel(x, y);
      px[0] = float(c[0] + t * background.x);
      px[1] = float(c[1] + t * background.y);
      px[2] = float(c[2] + t * background.z);
      px[3] = float(1 - t);
    }
}

void append_fragment(const Fragment& f, std::vector<char>* out) {
  const std::int32_t head[5] = {f.brick, f.rect.x0, f.rect.y0, f.rect.x1, f.rect.y1};
  const std::size_t at = out->size();
  out->resize(at + sizeof head + f.rgba.size() * sizeof(float) + f.first.size() * sizeof(std::int32_t));
  char* p = out->data() + at;
  std::memcpy(p, head, sizeof head);
  p += sizeof head;
  std::memcpy(p, f.rgba.data(), f.rgba.size() * sizeof(float));
  p += f.rgba.size() * sizeof(float);
  std::memcpy(p, f.first.data(), f.first.size() * sizeof(std::int32_t));
}

std::vector<Fragment> read_fragments(const char* bytes, std::size_t size) {
  std::vector<Fragment> out;
  std::size_t at = 0;
  while (at < size) {
    std::int32_t head[5];
    if (size - at < sizeof head) throw Error("compositing: truncated fragment header");
    std::memcpy(head, bytes + at, sizeof head);
    at += sizeof head;
    const PixelRect r{head[1], head[2], head[3], head[4]};
    if (r.x1 < r.x0 || r.y1 < r.y0) throw Error("compositing: malformed fragment rectangle");
    Fragment f(head[0], r);
    const std::size_t need = f.rgba.size() * sizeof(float) + f.first.size() * sizeof(std::int32_t);
    if (size - at < need) throw Error("compositing: truncated fragment");
    std::memcpy(f.rgba.data(), bytes + at, f.rgba.size() * sizeof(float));
    at += f.rgba.size() * sizeof(float);
    std::memcpy(f.first.data(), bytes + at, f.first.size() * sizeof(std::int32_t));
    at += f.first.size() * sizeof(std::int32_t);
    out.push_back(std::move(f));
  }
  return out;
}

}  // namespace hpv
