// Rendering a VDI from a new camera (thesis Sec. 5.1.2), per ray, written once for the OpenMP
// driver and the CUDA kernel.
//
// Geometry. Supersegment k of generating pixel (px, py) is the frustum of that pixel's pyramid
// (apex at the generating eye; a prism for an orthographic camera) between the two planes
// perpendicular to the pixel's central ray at depths t_front and t_back. Depth is measured along
// the central ray: D(x) = dot(x - o_c, d_c) with the pixel's ray origin o_c and unit direction
// d_c, so that on the central ray itself D is the ray parameter t the generator stored.
//
// Method: marching the VDI's perspective grid per new ray. The new ray x(s) = o + s d is clipped
// to the volume box and to the generating view frustum; then a 2D DDA walks the generating pixel
// cells it crosses, in order of s. The cells' boundaries are planes through the generating eye,
// so the crossing parameters come from one division each, and the projected coordinate is
// monotonic along the ray, so every cell is visited once (at most W + H cells). Within a cell D
// is linear in s; the cell's list (sorted by depth) is searched for the first supersegment that
// overlaps the ray's depth interval and walked in the ray's direction of depth (reversed when the
// list is seen from behind). Each overlap of length l (along the new ray) is composited with the
// over operator (Eq. 5.3) after correcting the supersegment's opacity by l relative to its
// original length mu = t_back - t_front: alpha' = 1 - (1 - alpha)^(l / mu).
//
// (A second, exact renderer rasterizes the frustums instead: vdi_splat.h; render --vdi-method
// picks one.) Why this rather than rasterizing frustums and sorting lists by distance to the new eye: the
// march visits the frustums along each new ray in exact front-to-back order (the cells' s
// intervals are disjoint and ordered, and so are the depth intervals within a cell), so no sort
// is needed at all (neither O(L log L) over lists nor per pixel), there is no ordering error
// where lists interleave, the length l is exact, and the same per-ray function runs on the CPU
// and in CUDA. At the generating camera each ray stays in its own cell and reproduces the
// raycast (tests: RMSE < 1e-4 for every gamma). The price: a ray's cost grows with the number of
// cells it crosses (the rotation angle times the VDI's resolution), not with the supersegment
// count; empty-space skipping (VdiSkip below) leaps over blocks of cells that are empty or whose
// lists lie in front of or behind the ray, without changing a pixel. Measured before that
// skipping (bench/vdi_bench.py, 2 shared cores, gamma 1, bench/out/vdi.json): at 512^2, 0.03-0.04 s
// at 0 deg against 0.4 s for the raycast; at 45 deg 0.43 s against 0.42 s
// (Marschner-Lobb 128^3), 0.28 s against 0.38 s (CT head) and 0.28 s against 2.2 s (Shepp-Logan
// 512^3, which a ray crosses 512 voxels deep); at 1024^2 and 45 deg 3.6 s against 1.5 s on
// Marschner-Lobb 128^3. So it pays off for volumes with more voxels along a ray than the VDI has
// pixels across it, which is where VDIs are meant to be used.
#pragma once
#include <cstdint>

#include "core/camera.h"
#include "core/raycast.h"
#include "core/supersegments.h"

namespace hpv {

// The precision of the march's geometry and compositing, in both drivers. Float lost whole
// generating cells at large rotations: Marschner-Lobb 512^3 at 512^2, rotated 90 degrees, had
// 23 pixels off by more than 0.1 (max 0.83, RMSE 3.0e-3) against the exact splat; double gives
// max 7.8e-5, RMSE 1.3e-7 there. The VDI's data stay float.
using MarchReal = double;

// Empty-space skipping over the generating pixel grid. A new ray crossing a generating cell can
// only meet a supersegment of its list if the ray's depth (along that pixel's central ray) there
// reaches the list's depth range; at large rotations most cells a ray crosses are empty, or their
// lists lie wholly in front of or behind the ray (lists end where the generating rays terminated).
// A pyramid of depth ranges over square blocks of pixels lets the march leap over whole blocks.

// The depth range of a block of generating pixels: the smallest t_front and the largest t_back of
// their lists (+inf, -inf when all are empty), and which of 64 bins of the VDI's whole depth
// range (VdiSkip::bin) their supersegments reach, so that gaps in the lists (transparent layers
// between the supersegments) are skipped too, not only the space before and after them.
struct VdiDepthRange {
  float front, back;
  std::uint64_t bins;
  HPV_HD bool empty() const { return !(front <= back); }
};

// Level l of the pyramid holds one range per block of 8^l x 8^l pixels, row-major: level 0 per
// pixel (the others' base; the march tests a cell by its VdiCellHead, exactly), 8x8 and 64x64
// blocks (leapt over).
constexpr int kVdiSkipLevels = 3;
constexpr int kVdiBlockShift = 3;

struct VdiSkip {
  const VdiDepthRange* range[kVdiSkipLevels] = {};  // null: no skipping (every cell visited)
  int blocks_x[kVdiSkipLevels] = {};                // blocks per row at each level
  double bin_origin = 0, bin_scale = 0;             // bin of depth t: floor((t - origin) * scale)

  HPV_HD bool on() const { return range[1] != nullptr; }  // the march leaps over levels 1 and 2
  HPV_HD VdiDepthRange at(int level, int cx, int cy) const {
    const int shift = level * kVdiBlockShift;
    return range[level][std::size_t(cy >> shift) * std::size_t(blocks_x[level]) + std::size_t(cx >> shift)];
  }
  // The bin of depth t, clamped to 0..63. Monotonic in t, and the same function marks the
  // supersegments' bins and the ray's, so a ray depth inside a supersegment always finds its bit.
  HPV_HD int bin(double t) const {
    const double b = hfloor((t - bin_origin) * bin_scale);
    if (!(b > 0.0)) return 0;  // NaN included
    return b >= 63.0 ? 63 : int(b);
  }
  // The bits of the bins of [lo, hi] (all of them if the interval is not ordered).
  HPV_HD std::uint64_t bins_between(double lo, double hi) const {
    if (!(lo <= hi)) return ~std::uint64_t(0);
    return (~std::uint64_t(0) >> (63 - bin(hi))) & (~std::uint64_t(0) << bin(lo));
  }
};

// What the march reads of a generating pixel before its list, in one 16-byte load: where its
// list starts and how long it is, and its smallest front and largest back depth (+inf, -inf when
// empty), so that a cell whose list the ray's depth range misses costs no further load. (Separate
// offset and count arrays plus a range took three loads from three arrays per cell; at large
// rotations most cells a ray crosses are such misses.) Built by vdi_cell_heads (vdi.h).
struct alignas(16) VdiCellHead {
  std::uint32_t first = 0, count = 0;
  float front = HUGE_VALF, back = -HUGE_VALF;
};

// A VDI as the per-ray code sees it (host or device pointers).
template <class R>
struct VdiView {
  const VdiCellHead* heads = nullptr;      // per generating pixel, row-major from the top (march)
  const std::uint64_t* offsets = nullptr;  // the same lists as offsets and counts (splat)
  const std::uint32_t* counts = nullptr;
  const Supersegment* segs = nullptr;
  VdiSkip skip;  // the depth pyramid (vdi_skip_pyramid in vdi.h), or none
  // Per supersegment its extinction sigma = -log(1 - alpha) / (t_back - t_front) (vdi_extinction):
  // the length-corrected opacity 1 - (1 - alpha)^(l / mu) is then 1 - exp(-sigma l), one
  // transcendental per composited piece instead of two (the march composites many pieces of each
  // supersegment from oblique views).
  const float* sigma = nullptr;
  RayGen<R> gen;  // the generating camera (its width x height is the grid of lists)
};

// sigma of one supersegment (see VdiView); 0 for an empty depth range, which no ray can cross.
HPV_HD float supersegment_extinction(const Supersegment& s) {
  float mu = s.t_back - s.t_front;
  if (!(mu > 0.f)) return 0.f;
  return s.a >= 1.f ? float(HUGE_VAL) : -hlog1p(-s.a) / mu;
}

struct VdiRayStats {
  std::uint64_t steps = 0;       // DDA steps: cells stepped into plus blocks leapt over
  std::uint64_t cells = 0;       // generating cells whose lists were searched
  std::uint64_t composited = 0;  // supersegment overlaps composited
};

// A linear function a + b s of the ray parameter.
template <class R>
struct Lin {
  R a, b;
  HPV_HD R at(R s) const { return a + b * s; }
};

// The new ray in the generating camera's frame: X, Y, Z along right, up and forward, w the
// homogeneous coordinate (Z for a perspective camera, 1 for an orthographic one), so that the
// tangent-plane coordinates are u = X / w and v = Y / w.
template <class R>
struct GenFrameRay {
  Lin<R> X, Y, Z, w;
};

template <class R>
HPV_HD GenFrameRay<R> to_gen_frame(const RayGen<R>& g, Vec3<R> o, Vec3<R> d) {
  Vec3<R> rel = o - g.eye;
  GenFrameRay<R> f;
  f.X = Lin<R>{dot(rel, g.right), dot(d, g.right)};
  f.Y = Lin<R>{dot(rel, g.up), dot(d, g.up)};
  f.Z = Lin<R>{dot(rel, g.forward), dot(d, g.forward)};
  f.w = g.ortho ? Lin<R>{R(1), R(0)} : f.Z;
  return f;
}

// The depth D (see the top) along generating pixel (px, py)'s central ray of the new ray's points,
// D(s) = d0 + s dd, from the ray's frame coordinates: the central ray through tangent-plane point
// (u, v) = (u0 + px du, v0 + py dv) is (forward + u right + v up) / n, n = sqrt(1 + u^2 + v^2)
// (the frame is orthonormal), from the eye; an orthographic pixel's ray is forward from
// eye + u right + v up, so D = Z there. One square root and one division per cell, where
// RayGen::ray and two dot products took three divisions, a square root and six products more.
template <class R>
struct CentralDepth {
  R u0 = 0, du = 0, v0 = 0, dv = 0;
  bool ortho = false;

  HPV_HD static CentralDepth of(const RayGen<R>& g) {
    CentralDepth c;
    c.du = R(2) * g.half_w / R(g.width);
    c.u0 = R(0.5) * c.du - g.half_w;
    c.dv = -R(2) * g.half_h / R(g.height);  // row 0 is the top
    c.v0 = g.half_h + R(0.5) * c.dv;
    c.ortho = g.ortho;
    return c;
  }
  HPV_HD Lin<R> at(const GenFrameRay<R>& f, int px, int py) const {
    if (ortho) return f.Z;
    const R u = u0 + R(px) * du, v = v0 + R(py) * dv;
    const R inv_n = R(1) / hsqrt(R(1) + u * u + v * v);
    return Lin<R>{(f.Z.a + u * f.X.a + v * f.Y.a) * inv_n, (f.Z.b + u * f.X.b + v * f.Y.b) * inv_n};
  }
};

// Restricts [s0, s1] to a + b s <= 0; false if that leaves nothing.
template <class R>
HPV_HD bool clip_halfspace(Lin<R> f, R* s0, R* s1) {
  if (f.b == R(0)) return f.a <= R(0);
  R s = -f.a / f.b;
  if (f.b > R(0))
    *s1 = hmin(*s1, s);
  else
    *s0 = hmax(*s0, s);
  return *s1 > *s0;
}

// Clips [s0, s1] to the generating view frustum |u| <= half_w, |v| <= half_h (and w >= 0).
template <class R>
HPV_HD bool clip_to_view(const RayGen<R>& g, const GenFrameRay<R>& f, R* s0, R* s1) {
  const Lin<R> planes[5] = {
      {f.X.a - g.half_w * f.w.a, f.X.b - g.half_w * f.w.b},    // u <= half_w
      {-f.X.a - g.half_w * f.w.a, -f.X.b - g.half_w * f.w.b},  // u >= -half_w
      {f.Y.a - g.half_h * f.w.a, f.Y.b - g.half_h * f.w.b},    // v <= half_h
      {-f.Y.a - g.half_h * f.w.a, -f.Y.b - g.half_h * f.w.b},  // v >= -half_h
      {-f.w.a, -f.w.b}};                                       // in front of a perspective eye
  for (int q = 0; q < 5; ++q)
    if (!clip_halfspace(planes[q], s0, s1)) return false;
  return true;
}

// One axis of the 2D DDA over the generating pixel grid. Boundary k of n cells lies at the
// tangent coordinate c_k = (lo + k * step_c); the ray crosses it where P(s) - c_k w(s) = 0.
template <class R>
struct GridAxis {
  Lin<R> P, w;     // numerator (X or Y) and w of the projected coordinate P / w
  R lo, step_c;    // c_k = lo + k * step_c
  int n = 0;       // cells along this axis
  int cell = 0;    // current cell
  int dir = 0;     // +1 / -1: direction of travel in cell index; 0: never crosses
  R next = R(0);   // s of the next boundary crossing (huge if none)

  HPV_HD void start(R s, Lin<R> P_, Lin<R> w_, R lo_, R step_, int n_) {
    P = P_;
    w = w_;
    lo = lo_;
    step_c = step_;
    n = n_;
    R ws = w.at(s);
    R c = ws > R(0) ? P.at(s) / ws : R(0);
    cell = hclamp(int(hfloor((c - lo) / step_c)), 0, n - 1);
    // d(P/w)/ds has the constant sign of P.b w.a - P.a w.b; step_c's sign maps it to cells.
    R slope = (P.b * w.a - P.a * w.b) * step_c;
    dir = slope > R(0) ? 1 : (slope < R(0) ? -1 : 0);
    next = crossing();
  }
  HPV_HD R crossing() const { return exit_of(cell); }
  // s where the ray leaves cell c in the direction of travel (huge if it never does).
  HPV_HD R exit_of(int c) const {
    if (dir == 0) return R(1e30);
    R ck = lo + R(c + (dir > 0 ? 1 : 0)) * step_c;
    // P(s) - c_k w(s) is linear in s; the ray reaches the boundary ahead only if that function
    // moves towards zero (in a perspective grid u may approach a vanishing point short of c_k).
    R den = P.b - ck * w.b;
    // (The boundary ahead lies on the side of increasing c when dir * step_c > 0.)
    if (!(R(dir) * step_c * den > R(0))) return R(1e30);
    return (ck * w.a - P.a) / den;
  }
  // Moves to the next cell; false when the ray leaves the grid.
  HPV_HD bool advance() {
    cell += dir;
    if (cell < 0 || cell >= n) return false;
    next = crossing();
    return true;
  }
  // The last cell, in the direction of travel, of the aligned block of 2^shift cells holding the
  // current one.
  HPV_HD int block_last(int shift) const {
    if (dir == 0) return cell;
    const int first = (cell >> shift) << shift;
    return dir > 0 ? hmin(first + (1 << shift), n) - 1 : first;
  }
  // Moves to the cell that stepping would hold when the other axis crosses a boundary at s, among
  // the cells from the current one to `last`: stepping leaves a cell whose exit comes before s,
  // or at s too when `ties_pass` (advance's tie rule: the x axis moves first). The exits are the
  // ones advance computes (exit_of), so the DDA goes on from there exactly as if it had stepped.
  // One guess from the projected coordinate, then a few exits to confirm it.
  HPV_HD void jump_to(R s, int last, bool ties_pass) {
    if (dir == 0) return;
    const int from = cell;
    const R ws = w.at(s);
    if (ws > R(0)) {
      const R g = hfloor((P.at(s) / ws - lo) / step_c);
      const R a = R(hmin(from, last)), b = R(hmax(from, last));
      if (g >= a && g <= b) cell = int(g);  // NaN keeps the current cell
      else if (g > b) cell = int(b);
      else if (g < a) cell = int(a);
    }
    while (cell != from && !passes(exit_of(cell - dir), s, ties_pass)) cell -= dir;
    R e = exit_of(cell);
    while (cell != last && passes(e, s, ties_pass)) {
      cell += dir;
      e = exit_of(cell);
    }
    next = e;
  }
  HPV_HD static bool passes(R exit, R s, bool ties_pass) { return ties_pass ? exit <= s : exit < s; }
};

// The length along the new ray of the overlap of [lo, hi] (the ray's depth range in the cell,
// which it covers over a length len_s with depth slope dd per unit s) with [tf, tb].
template <class R>
HPV_HD R overlap_length(R lo, R hi, R dd, R len_s, R tf, R tb) {
  if (habs(dd) > R(1e-6)) {
    R f = hmax(tf, lo), b = hmin(tb, hi);
    return b > f ? hmin((b - f) / habs(dd), len_s) : R(0);
  }
  // The ray runs (almost) at constant depth through the cell.
  R mid = R(0.5) * (lo + hi);
  return (mid >= tf && mid <= tb) ? len_s : R(0);
}

// Bounds on the depth D(x) = dot(x - o_c, d_c) (see the top) of the new ray's points x(s) over an
// interval of s, valid whichever generating cell holds x, so that blocks of cells can be tested
// against their depth range without the per-pixel rays.
// - Orthographic: o_c - eye is perpendicular to d_c = forward, so D = dot(x - eye, forward),
//   linear in s.
// - Perspective: o_c = eye and |d_c| = 1, so D <= |x - eye|; and D >= |x - eye| cos(theta), theta
//   the angle between d_c and x - eye. x lies in its pixel's pyramid, whose tangent-plane square
//   is within the half diagonal delta of d_c's point, and the map from the tangent plane to
//   directions shrinks distances (its differential's singular values are 1 / (1 + r^2) and
//   1 / sqrt(1 + r^2)), so theta <= delta and cos(theta) >= 1 - delta^2 / 2.
// The margins (relative 1e-9 and `slack`) are far above the rounding of the depths composite_cell
// computes (a few ulps of the coordinates), so a block is only skipped where none of its cells
// could composite anything: the image is the same as without skipping.
// (A cos(theta) bound from the half diagonal needs delta < sqrt(2); wider pixels get none.)
template <class R>
struct RayDepthBound {
  bool ortho = false;
  Lin<R> depth{R(0), R(0)};  // orthographic: D = depth.at(s)
  R q0 = 0, q1 = 0, q2 = 0;  // perspective: |x(s) - eye|^2 = q0 + 2 q1 s + q2 s^2
  R s_near = 0;              // where that is smallest
  R cos_min = 0;             // a lower bound of cos(theta), margin included; 0: none
  R slack = 0;               // absolute margin

  HPV_HD R dist2(R s) const { return q0 + (R(2) * q1 + q2 * s) * s; }
  // [*lo, *hi] holds D(x(s)) for every s in [sa, sb].
  HPV_HD void interval(R sa, R sb, R* lo, R* hi) const {
    if (ortho) {
      const R da = depth.at(sa), db = depth.at(sb);
      *lo = hmin(da, db) - slack;
      *hi = hmax(da, db) + slack;
      return;
    }
    *hi = hsqrt(hmax(R(0), hmax(dist2(sa), dist2(sb)))) * (R(1) + R(1e-9)) + slack;
    *lo = cos_min > R(0) ? hsqrt(hmax(R(0), dist2(hclamp(s_near, sa, sb)))) * cos_min - slack : R(-1e300);
  }
  // False only if D stays outside r's depth range, or in its empty bins, for every s in [sa, sb].
  HPV_HD bool may_meet(const VdiSkip& sk, const VdiDepthRange& r, R sa, R sb) const {
    if (r.empty()) return false;
    if (!(sb >= sa)) return true;
    R lo, hi;
    interval(sa, sb, &lo, &hi);
    return hi >= R(r.front) && lo <= R(r.back) && (r.bins & sk.bins_between(double(lo), double(hi))) != 0;
  }
};

// The bound for the ray o + s d, s in [0, s1], in the generating camera g.
template <class R>
HPV_HD RayDepthBound<R> ray_depth_bound(const RayGen<R>& g, Vec3<R> o, Vec3<R> d, R s1) {
  RayDepthBound<R> b;
  const Vec3<R> rel = o - g.eye;
  b.ortho = g.ortho;
  b.q0 = dot(rel, rel);
  b.q1 = dot(rel, d);
  b.q2 = dot(d, d);
  b.s_near = b.q2 > R(0) ? -b.q1 / b.q2 : R(0);
  R scale = hsqrt(b.q0) + habs(s1) * hsqrt(b.q2);
  if (g.ortho) {
    b.depth = Lin<R>{dot(rel, g.forward), dot(d, g.forward)};
    scale = scale + habs(g.half_w) + habs(g.half_h);  // |o_c - eye|
  } else {
    const R dw = g.half_w / R(g.width), dh = g.half_h / R(g.height);
    const R c = R(1) - R(0.5) * (dw * dw + dh * dh);
    b.cos_min = c > R(0) ? c * (R(1) - R(1e-9)) : R(0);
  }
  b.slack = R(1e-9) * scale;
  return b;
}

// Front-to-back compositing state of the new ray.
template <class R>
struct VdiAccum {
  Vec3<R> c{R(0), R(0), R(0)};
  R trans = R(1);
  R ert = R(1);
  bool ert_on = false;
  HPV_HD bool terminated() const { return ert_on && R(1) - trans >= ert; }
  // The over operator (Eq. 5.3) for a piece of length len of a supersegment of extinction sigma.
  HPV_HD void over(const Supersegment& s, R sigma, R len) {
    R a = -hexpm1(-sigma * len);
    c = c + Vec3<R>(R(s.r), R(s.g), R(s.b)) * (trans * a);
    trans = trans * (R(1) - a);
  }
  // The ray's colour over the background, and its opacity.
  HPV_HD Vec4<R> result(Vec3f background) const {
    return Vec4<R>(c.x + trans * R(background.x), c.y + trans * R(background.y), c.z + trans * R(background.z),
                   R(1) - trans);
  }
};

// First index in list[0, n) whose t_back exceeds x (lists are sorted and disjoint).
HPV_HD std::uint32_t first_back_after(const Supersegment* list, std::uint32_t n, float x) {
  std::uint32_t lo = 0, hi = n;
  while (lo < hi) {
    std::uint32_t mid = (lo + hi) / 2;
    if (list[mid].t_back > x) hi = mid; else lo = mid + 1;
  }
  return lo;
}

// Composites the supersegments of cell (px, py) that the ray meets over [sa, sb]. The list is
// read only if the ray's depth range there reaches the list's (head.front, head.back); the search
// below would find nothing otherwise (a range that only touches an end is searched). Returns
// false if the list was not searched (the cell is empty or the ray misses its depth range): the
// march then tries to leap over the cell's blocks.
template <class R>
HPV_HD bool composite_cell(const VdiView<R>& v, const CentralDepth<R>& cd, const GenFrameRay<R>& f, int px, int py,
                           R sa, R sb, VdiAccum<R>* acc, VdiRayStats* st) {
  const VdiCellHead h = v.heads[std::size_t(py) * std::size_t(v.gen.width) + std::size_t(px)];
  if (h.count == 0) return false;
  const Lin<R> depth = cd.at(f, px, py);
  const R dd = depth.b;
  const R da = depth.at(sa), db = depth.at(sb);
  const R lo = hmin(da, db), hi = hmax(da, db), len_s = sb - sa;
  if (!(hi >= R(h.front) && lo <= R(h.back))) return false;
  ++st->cells;
  const std::uint32_t n = h.count;
  const Supersegment* list = v.segs + h.first;
  const float* sigma = v.sigma + h.first;
  if (dd >= R(0)) {
    for (std::uint32_t k = first_back_after(list, n, float(lo)); k < n && R(list[k].t_front) <= hi; ++k) {
      R l = overlap_length(lo, hi, dd, len_s, R(list[k].t_front), R(list[k].t_back));
      if (l > R(0)) {
        acc->over(list[k], R(sigma[k]), l);
        ++st->composited;
        if (acc->terminated()) return true;
      }
    }
  } else {
    // Seen from behind: walk the list backwards from the last supersegment starting before hi.
    std::uint32_t k = first_back_after(list, n, float(hi));
    if (k < n && R(list[k].t_front) <= hi) ++k;
    while (k > 0) {
      --k;
      if (R(list[k].t_back) < lo) break;
      R l = overlap_length(lo, hi, dd, len_s, R(list[k].t_front), R(list[k].t_back));
      if (l > R(0)) {
        acc->over(list[k], R(sigma[k]), l);
        ++st->composited;
        if (acc->terminated()) return true;
      }
    }
  }
  return true;
}

// Outcome of testing a block holding the ray's cell (leap_block).
enum class BlockLeap { None, Leapt, RayDone };

// Tests the level-`level` block holding the DDA's current cell, once per block and ray (`*known`:
// the block last found meetable). If the ray cannot meet it over the rest of its way through it
// (it is empty, or its depth range misses the ray's), the DDA moves to the block's last cell
// along the ray, where stepping through it would have arrived; that cell is then left as usual
// without compositing. RayDone: the ray ends inside the block.
template <class R>
HPV_HD BlockLeap leap_block(const VdiSkip& sk, int level, const RayDepthBound<R>& bound, R sa, R s1, GridAxis<R>* ax,
                            GridAxis<R>* ay, int* known) {
  const int shift = level * kVdiBlockShift;
  const int block = (ay->cell >> shift) * sk.blocks_x[level] + (ax->cell >> shift);
  if (block == *known) return BlockLeap::None;
  const int lx = ax->block_last(shift), ly = ay->block_last(shift);
  const R ex = ax->exit_of(lx), ey = ay->exit_of(ly);
  const R se = hmin(hmin(ex, ey), s1);
  if (bound.may_meet(sk, sk.at(level, ax->cell, ay->cell), sa, se)) {
    *known = block;
    return BlockLeap::None;
  }
  if (se >= s1) return BlockLeap::RayDone;
  if (ex <= ey) {  // leaves through an x boundary (ties: x first, as in the DDA)
    ay->jump_to(ex, ly, false);
    ax->cell = lx;
    ax->next = ex;
  } else {
    ax->jump_to(ey, lx, true);
    ay->cell = ly;
    ay->next = ey;
  }
  return BlockLeap::Leapt;
}

// Renders one new ray through the VDI: its colour composited over p.background and its opacity.
// p supplies the volume box (box_min/box_max), ert and background. With v.skip on, blocks and
// cells that cannot contribute are skipped (same image; tests: VdiSkip.*).
template <class R>
HPV_HD Vec4<R> march_vdi_ray(const VdiView<R>& v, Vec3<R> o, Vec3<R> d, const RayParams& p, VdiRayStats* st) {
  VdiAccum<R> acc;
  acc.ert_on = p.ert < 1.0;
  acc.ert = R(p.ert);
  R s0, s1;
  const GenFrameRay<R> f = to_gen_frame(v.gen, o, d);
  if (intersect_box(o, d, Vec3<R>(p.box_min), Vec3<R>(p.box_max), &s0, &s1) && clip_to_view(v.gen, f, &s0, &s1)) {
    // Start the DDA a hair inside the clipped interval: the entry point may lie exactly on a
    // frustum side or at a perspective apex, where the cell is ambiguous.
    const R s_cell = s0 + R(1e-6) * (s1 - s0);
    const R W = R(v.gen.width), H = R(v.gen.height);
    GridAxis<R> ax, ay;
    ax.start(s_cell, f.X, f.w, -v.gen.half_w, R(2) * v.gen.half_w / W, v.gen.width);
    // Row 0 is the top: v decreases with the row index.
    ay.start(s_cell, f.Y, f.w, v.gen.half_h, -R(2) * v.gen.half_h / H, v.gen.height);
    const bool skipping = v.skip.on();
    const RayDepthBound<R> bound = ray_depth_bound(v.gen, o, d, s1);
    const CentralDepth<R> cd = CentralDepth<R>::of(v.gen);
    // The blocks of levels 2 and 1 last found meetable (plain variables, not an array, so that
    // the CUDA kernel keeps them in registers).
    static_assert(kVdiSkipLevels == 3, "levels 2 and 1 are leapt over; a cell's own test is its head's");
    int known2 = -1, known1 = -1;
    R sa = s0;
    for (int guard = 0; guard <= v.gen.width + v.gen.height + 2; ++guard) {
      ++st->steps;
      const R sb = hmin(hmin(ax.next, ay.next), s1);
      bool searched = false;
      if (sb > sa) {
        searched = composite_cell(v, cd, f, ax.cell, ay.cell, sa, sb, &acc, st);
        if (acc.terminated()) break;
        sa = sb;
      }
      if (sb >= s1) break;
      // The blocks only from a cell whose list the ray missed, so that rays in occupied regions
      // (and short rays at small rotations) pay nothing for them.
      if (skipping && !searched) {
        BlockLeap leap = leap_block(v.skip, 2, bound, sa, s1, &ax, &ay, &known2);
        if (leap == BlockLeap::None) leap = leap_block(v.skip, 1, bound, sa, s1, &ax, &ay, &known1);
        if (leap == BlockLeap::RayDone) break;
        if (leap == BlockLeap::Leapt) {
          // The DDA holds the block's last cell now, which the ray leaves without compositing.
          sa = hmax(sa, hmin(hmin(ax.next, ay.next), s1));
          if (sa >= s1) break;
        }
      }
      if (!(ax.next <= ay.next ? ax.advance() : ay.advance())) break;
    }
  }
  return acc.result(p.background);
}

}  // namespace hpv
