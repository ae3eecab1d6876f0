// Transfer functions: piecewise-linear maps from the normalized value x in [0,1] (over the
// TF domain) to non-premultiplied RGBA. Alpha is the opacity of a slab one reference length
// thick (Eq. 2.18); the raycaster corrects it for the actual step.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "hd.h"
#include "vec.h"

namespace hpv {

struct TFPoint {
  double x;           // position in [0, 1] over the domain
  double r, g, b, a;  // non-premultiplied colour and alpha, each in [0, 1]
};

class TransferFunction {
 public:
  // Domain in physical units; has_domain false means "use the data range".
  bool has_domain = false;
  double domain_lo = 0, domain_hi = 1;
  std::vector<TFPoint> points;  // sorted by x, at least one

  // Exact piecewise-linear evaluation; x outside [0,1] takes the end values.
  Vec4d eval(double x) const;
  // Throws InputError naming `where` if points are missing, unsorted, out of [0,1] or non-finite.
  void validate(const std::string& where) const;
  // A table of n entries at x = i/(n-1) for the fast path.
  std::vector<Vec4f> make_lut(int n) const;
};

// Resolves the TF domain against the data range. A degenerate domain (constant volume) is
// widened to [v - 0.5, v + 0.5] so that the constant maps to x = 0.5 instead of dividing by 0.
void resolve_domain(const TransferFunction& tf, double data_lo, double data_hi, double* lo, double* hi);

// Loaders (files are our own JSON format or a ParaView colour-map preset; see README).
TransferFunction load_transfer_function(const std::string& path);
TransferFunction parse_transfer_function(const std::string& json_text, const std::string& where);
TransferFunction transfer_function_preset(const std::string& name);
std::vector<std::string> transfer_function_preset_names();
std::string transfer_function_to_json(const TransferFunction& tf);

// 4097 entries put a node at every multiple of 1/4096, so control points at 0.5, 0.25, ... are
// reproduced exactly by the table.
constexpr int kTFLutSize = 4097;

// Fast path: linear interpolation in a table.
struct TFLutView {
  const Vec4f* lut = nullptr;
  int n = 0;
  template <class R>
  HPV_HD_HOT Vec4<R> lookup(R x) const {
    R u = hclamp(x, R(0), R(1)) * R(n - 1);
    int i = hmin(int(u), n - 2);
    R f = u - R(i);
    Vec4f a = lut[i], b = lut[i + 1];
    return Vec4<R>(R(a.x) + f * (R(b.x) - R(a.x)), R(a.y) + f * (R(b.y) - R(a.y)),
                   R(a.z) + f * (R(b.z) - R(a.z)), R(a.w) + f * (R(b.w) - R(a.w)));
  }
};

// Reference path: the exact control points in double precision.
struct TFExactView {
  const TFPoint* pts = nullptr;
  int n = 0;
  template <class R>
  HPV_HD Vec4<R> lookup(R x) const {
    if (x <= R(pts[0].x)) return Vec4<R>(pts[0].r, pts[0].g, pts[0].b, pts[0].a);
    if (x >= R(pts[n - 1].x)) return Vec4<R>(pts[n - 1].r, pts[n - 1].g, pts[n - 1].b, pts[n - 1].a);
    int i = 0;
    while (i + 1 < n - 1 && R(pts[i + 1].x) <= x) ++i;
    const TFPoint& a = pts[i];
    const TFPoint& b = pts[i + 1];
    R w = b.x > a.x ? (x - R(a.x)) / R(b.x - a.x) : R(1);
    return Vec4<R>(R(a.r + w * (b.r - a.r)), R(a.g + w * (b.g - a.g)), R(a.b + w * (b.b - a.b)),
                   R(a.a + w * (b.a - a.a)));
  }
};

}  // namespace hpv
