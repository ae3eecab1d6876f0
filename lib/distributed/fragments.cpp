#include "fragments.h"

#include <algorithm>
#include <cstring>

#include "core/error.h"

namespace hpv {

PixelRect covered_rect(const Fragment& f) {
  PixelRect c{f.rect.x1, f.rect.y1, f.rect.x0, f.rect.y0};
  for (int y = f.rect.y0; y < f.rect.y1; ++y) {
    const float* px = &f.rgba[f.index(f.rect.x0, y) * 4];
    for (int x = f.rect.x0; x < f.rect.x1; ++x, px += 4)
      if (px[3] > 0) {
        c.x0 = std::min(c.x0, x);
        c.x1 = std::max(c.x1, x + 1);
        c.y0 = std::min(c.y0, y);
        c.y1 = std::max(c.y1, y + 1);
      }
  }
  return c.empty() ? PixelRect{} : c;
}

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

void composite_fragments(const std::vector<Fragment>& frags, const std::vector<int>& order, const PixelRect& region,
                         Vec3f background, Image* img) {
  const PixelRect reg = intersect(region, PixelRect{0, 0, img->width, img->height});
  if (reg.empty()) return;
  // Front to back; the pieces of a split brick cover disjoint pixels, so their order is free.
  std::vector<const Fragment*> sorted;
  for (const Fragment& f : frags)
    if (!intersect(f.rect, reg).empty()) sorted.push_back(&f);
  std::stable_sort(sorted.begin(), sorted.end(),
                   [&](const Fragment* a, const Fragment* b) { return order.at(a->brick) < order.at(b->brick); });
  const int w = reg.width();
  // Row by row, every fragment over the row: the row's accumulators stay in cache.
#pragma omp parallel
  {
    std::vector<double> c(static_cast<std::size_t>(w) * 3), t(static_cast<std::size_t>(w));
#pragma omp for schedule(dynamic, 4)
    for (int y = reg.y0; y < reg.y1; ++y) {
      std::fill(c.begin(), c.end(), 0.0);
      std::fill(t.begin(), t.end(), 1.0);
      for (const Fragment* f : sorted) {
        if (y < f->rect.y0 || y >= f->rect.y1) continue;
        const int x0 = std::max(f->rect.x0, reg.x0), x1 = std::min(f->rect.x1, reg.x1);
        const float* px = &f->rgba[f->index(x0, y) * 4];
        for (int x = x0; x < x1; ++x, px += 4) {
          const std::size_t i = std::size_t(x - reg.x0);
          c[i * 3 + 0] += t[i] * px[0];
          c[i * 3 + 1] += t[i] * px[1];
          c[i * 3 + 2] += t[i] * px[2];
          t[i] *= 1.0 - px[3];
        }
      }
      for (int x = reg.x0; x < reg.x1; ++x) {
        const std::size_t i = std::size_t(x - reg.x0);
        float* out = img->pixel(x, y);
        out[0] = float(c[i * 3 + 0] + t[i] * background.x);
        out[1] = float(c[i * 3 + 1] + t[i] * background.y);
        out[2] = float(c[i * 3 + 2] + t[i] * background.z);
        out[3] = float(1 - t[i]);
      }
    }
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
