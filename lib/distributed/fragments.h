// Sort-last compositing: the partial images ("fragments") that render jobs produce, and their
// exact front-to-back over-operator blend.
#pragma once
#include <cstdint>
#include <vector>

#include "core/vec.h"
#include "distributed/pixel_rect.h"
#include "render/image.h"

namespace hpv {

// One job's output: per pixel of rect, premultiplied RGBA and the index of the first segment the
// brick owns along that pixel's ray (-1: the ray owns no segment there).
struct Fragment {
  int brick = -1;
  PixelRect rect;
  std::vector<float> rgba;          // 4 per pixel, rows of rect
  std::vector<std::int32_t> first;  // 1 per pixel

  Fragment() = default;
  Fragment(int b, PixelRect r) : brick(b), rect(r), rgba(std::size_t(r.area()) * 4, 0.f), first(std::size_t(r.area()), -1) {}
  std::size_t index(int x, int y) const { return std::size_t(y - rect.y0) * rect.width() + (x - rect.x0); }
};

// The bounding rectangle of f's pixels with non-zero opacity (the only ones compositing needs:
// premultiplied colour is zero where opacity is); empty if none.
PixelRect covered_rect(const Fragment& f);

// The part of f inside r (empty rect if none).
Fragment crop(const Fragment& f, const PixelRect& r);

// Blends the fragments over the pixels of `region` of img, front to back in the bricks' order
// (order[brick]: brick_visibility_order), C += T c_k, T *= 1 - a_k in double, then the
// background behind: C + T bg, alpha 1 - T. A pixel a fragment's ray owns no segment of holds
// zeros there and changes nothing. Fragments may arrive in any order and cover any rectangles;
// the result depends only on their contents (deterministic whatever the schedule).
void composite_fragments(const std::vector<Fragment>& frags, const std::vector<int>& order, const PixelRect& region,
                         Vec3f background, Image* img);

// Byte serialization for sending fragments between ranks.
void append_fragment(const Fragment& f, std::vector<char>* out);
// Reads the fragments of `bytes` (as append_fragment wrote them); throws Error if malformed.
std::vector<Fragment> read_fragments(const char* bytes, std::size_t size);

}  // namespace hpv
