// Preview mesh of thesis Sec. 5.2.1: quads between LDI samples of neighbouring pixels, matched
// by normal-based depth prediction, then trimmed by the vertex-normal / view-direction test.
#pragma once
#include <vector>

#include "ldimesh/ldi.h"
#include "ldimesh/mesh.h"

namespace hpv::ldi {

struct PreviewParams {
  // Trimming parameter r: a quad corner is valid if |n.d_q| / max_d |n.d| >= r over the LDI
  // directions d (r = 0 keeps everything; r = 1 keeps only corners best seen from d_q).
  double trim = 0.5;
  // A match is refused when its two-sided prediction error exceeds this many pixel spacings
  // (no quad bridges distant layers).
  double max_match_pixels = 4.0;
  int threads = 0;  // 0: all
};

struct PreviewStats {
  std::size_t quads_untrimmed = 0, quads = 0;
};

// Quads of all LDIs (one vertex per LDI sample; unused samples are dropped), each quad
// oriented so its normal agrees with the field's gradient.
// face_axes, if given, receives the LDI axis of each face.
Mesh preview_mesh(const std::vector<Ldi>& ldis, const PreviewParams& p, PreviewStats* st = nullptr,
                  std::vector<int>* face_axes = nullptr);

// The corner test of Sec. 5.2.1 on one quad (or triangle) generated from axis `axis`; `axes` are the LDI
// directions present.
bool quad_passes_trim(const Mesh& m, const std::array<int, 4>& q, int axis,
                      const std::vector<int>& axes, double r);

}  // namespace hpv::ldi
