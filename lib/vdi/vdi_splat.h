// Rendering a VDI by splatting its supersegments' frustums (thesis Sec. 5.1.2, the rasterizing
// method), written once for the OpenMP driver (vdi_splat_cpu.cpp) and the CUDA kernel.
//
// Why a second renderer next to the march (vdi_march.h): the march's cost per new ray grows with
// the generating cells it crosses, most of which hold supersegments at other depths, so at
// 45-90 degrees it is hardly faster than raycasting. Splatting costs in proportion to the
// supersegments and the pixels they cover, whatever the angle.
//
// Method. Each supersegment is a convex frustum (geometry: the comment at the top of
// vdi_march.h). Its footprint in the new view is the convex hull of its 8 projected corners
// (a convex polyhedron in front of the eye projects to the hull of its projected vertices),
// scan-converted conservatively (a small pad in pixels). For every covered pixel the new ray is
// clipped exactly against the frustum's 6 half-spaces and the volume box (the march's clip);
// a non-empty interval [s_in, s_out] is a fragment. The frustums are pairwise disjoint, so a
// pixel's fragments sorted by s_in are in exact front-to-back order, and compositing them with
// VdiAccum::over (length l = s_out - s_in, the supersegment's extinction) gives the march's
// result up to rounding. The footprint only decides which pixels are tried: an over-large one
// costs time, never accuracy; a corner at or behind a perspective eye (a camera inside or at
// the volume) makes it the whole screen.
#pragma once
#include <cstdint>

#include "core/camera.h"
#include "core/supersegments.h"
#include "vdi/vdi_march.h"

namespace hpv {

// Pixels of slack on every side of a footprint: corners and projections are computed in float,
// the clip is exact, so being generous only costs a few rejected pixels.
constexpr float kSplatPad = 0.05f;

// Tangent-plane bounds of generating pixel (px, py): u in [u0, u1], v in [v0, v1]. The same
// arithmetic as the march's cell boundaries (GridAxis: lo + k * step), so that neighbouring
// pixels share their boundary values bit for bit.
template <class R>
struct PixelBounds {
  R u0, u1, v0, v1;
};

template <class R>
HPV_HD PixelBounds<R> pixel_bounds(const RayGen<R>& g, int px, int py) {
  const R su = R(2) * g.half_w / R(g.width), sv = -R(2) * g.half_h / R(g.height);
  PixelBounds<R> b;
  b.u0 = -g.half_w + R(px) * su;
  b.u1 = -g.half_w + R(px + 1) * su;
  b.v1 = g.half_h + R(py) * sv;  // row 0 is the top: v decreases with the row
  b.v0 = g.half_h + R(py + 1) * sv;
  return b;
}

// One supersegment's frustum: its generating pixel's bounds and central ray, and its depths.
template <class R>
struct SegFrustum {
  PixelBounds<R> pb;
  Vec3<R> oc, dc;  // central ray: D(x) = dot(x - oc, dc)
  R tf, tb;
};

template <class R>
HPV_HD SegFrustum<R> seg_frustum(const RayGen<R>& g, int px, int py, const Supersegment& s) {
  SegFrustum<R> f;
  f.pb = pixel_bounds(g, px, py);
  g.ray(px, py, &f.oc, &f.dc);
  f.tf = R(s.t_front);
  f.tb = R(s.t_back);
  return f;
}

// Corner k of the frustum: bit 0 picks u1 over u0, bit 1 v1 over v0, bit 2 the back plane.
template <class R>
HPV_HD Vec3<R> frustum_corner(const RayGen<R>& g, const SegFrustum<R>& f, int k) {
  const R u = (k & 1) ? f.pb.u1 : f.pb.u0, v = (k & 2) ? f.pb.v1 : f.pb.v0, D = (k & 4) ? f.tb : f.tf;
  if (g.ortho) return g.eye + g.right * u + g.up * v + g.forward * D;
  // The corner ray eye + lambda q meets the plane D at lambda = D / dot(q, dc).
  const Vec3<R> q = g.forward + g.right * u + g.up * v;
  return g.eye + q * (D / dot(q, f.dc));
}

// Restricts [s0, s1] to a side plane a + b s <= 0 that the cell shares with its neighbour (the
// two see it as f and -f, bit for bit). A ray lying exactly in the plane belongs to the cell
// that owns the boundary only (the march's floor() puts boundary k in cell k), so that it is
// not composited twice.
template <class R>
HPV_HD bool clip_side(Lin<R> f, bool owns_boundary, R* s0, R* s1) {
  if (f.b == R(0) && f.a == R(0)) return owns_boundary && *s1 > *s0;
  return clip_halfspace(f, s0, s1);
}

// The new ray as the clip needs it: origin, direction, the generating-frame form and the part
// inside the volume box [s0, s1] (hit false: it misses the box). The origin is moved to where
// the ray enters the box (s0 = 0 there): fragment lengths are differences of clip parameters,
// and measuring them from the box rather than from a distant eye keeps float's cancellation
// small (measured on the test scenes: the RMSE against a double-precision march drops about 3x).
template <class R>
struct SplatRay {
  Vec3<R> o, d;
  GenFrameRay<R> f;
  R s0 = R(0), s1 = R(0);
  bool hit = false;
};

template <class R>
HPV_HD SplatRay<R> splat_ray(const RayGen<R>& gen, const RayGen<R>& rg, const RayParams& p, int x, int y) {
  SplatRay<R> r;
  rg.ray(x, y, &r.o, &r.d);
  r.hit = intersect_box(r.o, r.d, Vec3<R>(p.box_min), Vec3<R>(p.box_max), &r.s0, &r.s1);
  if (r.hit) {
    r.o = r.o + r.d * r.s0;
    r.s1 = r.s1 - r.s0;
    r.s0 = R(0);
  }
  r.f = to_gen_frame(gen, r.o, r.d);
  return r;
}

// Clips the ray to the frustum: the 2 depth planes, the 4 side planes (through the generating
// eye, or parallel for an orthographic one) and the box. True with the fragment [*s_in, *s_out].
template <class R>
HPV_HD bool clip_to_frustum(const SegFrustum<R>& fr, const SplatRay<R>& r, R* s_in, R* s_out) {
  if (!r.hit) return false;
  R s0 = r.s0, s1 = r.s1;
  const R d0 = dot(r.o - fr.oc, fr.dc), dd = dot(r.d, fr.dc);
  if (!clip_halfspace(Lin<R>{fr.tf - d0, -dd}, &s0, &s1)) return false;  // D >= t_front
  if (!clip_halfspace(Lin<R>{d0 - fr.tb, dd}, &s0, &s1)) return false;   // D <= t_back
  const GenFrameRay<R>& f = r.f;
  const PixelBounds<R>& b = fr.pb;
  // The same products as the neighbouring cell's planes, negated: p - X is -(X - p) exactly.
  const R pu0a = b.u0 * f.w.a, pu0b = b.u0 * f.w.b, pu1a = b.u1 * f.w.a, pu1b = b.u1 * f.w.b;
  const R pv0a = b.v0 * f.w.a, pv0b = b.v0 * f.w.b, pv1a = b.v1 * f.w.a, pv1b = b.v1 * f.w.b;
  // Boundary ownership follows the march's cell indices: u0 is boundary px (owned), u1 is
  // px + 1; rows count downwards in v, so v1 is boundary py (owned) and v0 is py + 1.
  if (!clip_side(Lin<R>{pu0a - f.X.a, pu0b - f.X.b}, true, &s0, &s1)) return false;   // u >= u0
  if (!clip_side(Lin<R>{f.X.a - pu1a, f.X.b - pu1b}, false, &s0, &s1)) return false;  // u <= u1
  if (!clip_side(Lin<R>{f.Y.a - pv1a, f.Y.b - pv1b}, true, &s0, &s1)) return false;   // v <= v1
  if (!clip_side(Lin<R>{pv0a - f.Y.a, pv0b - f.Y.b}, false, &s0, &s1)) return false;  // v >= v0
  *s_in = s0;
  *s_out = s1;
  return true;
}

// The footprint of a frustum in the new view, in continuous pixel coordinates (pixel (x, y)'s
// centre ray passes through (x, y)): a convex polygon, or the whole screen.
template <class R>
struct Footprint {
  int n = 0;           // hull vertices, counter-clockwise; 0: nothing on screen
  bool whole = false;  // a corner at or behind a perspective eye: every pixel may be covered
  R x[8], y[8];
  int row0 = 0, row1 = -1;  // rows that may be covered, inclusive, clamped to the screen
};

// Projects x to continuous pixel coordinates of rg; false if it lies at or behind a perspective
// eye (closer than min_z along the view direction).
template <class R>
HPV_HD bool project_point(const RayGen<R>& rg, Vec3<R> x, R min_z, R* px, R* py) {
  const Vec3<R> rel = x - rg.eye;
  R u = dot(rel, rg.right), v = dot(rel, rg.up);
  if (!rg.ortho) {
    const R z = dot(rel, rg.forward);
    if (!(z > min_z)) return false;
    u = u / z;
    v = v / z;
  }
  *px = (u / rg.half_w + R(1)) * R(0.5) * R(rg.width) - R(0.5);
  *py = (R(1) - v / rg.half_h) * R(0.5) * R(rg.height) - R(0.5);
  return true;
}

// Twice the signed area of the triangle (a, b, p): > 0 when p lies left of a -> b.
template <class R>
HPV_HD R cross2(R ax, R ay, R bx, R by, R px, R py) {
  return (bx - ax) * (py - ay) - (by - ay) * (px - ax);
}

// Andrew's monotone chain over n <= 8 points, in place: the hull's vertices counter-clockwise
// (collinear points dropped); returns their number.
template <class R>
HPV_HD int convex_hull(R* x, R* y, int n) {
  for (int i = 1; i < n; ++i)  // insertion sort by (x, y)
    for (int j = i; j > 0 && (x[j] < x[j - 1] || (x[j] == x[j - 1] && y[j] < y[j - 1])); --j) {
      R t = x[j]; x[j] = x[j - 1]; x[j - 1] = t;
      t = y[j]; y[j] = y[j - 1]; y[j - 1] = t;
    }
  if (n < 3) return n;
  R hx[16], hy[16];
  int k = 0;
  for (int i = 0; i < n; ++i) {  // lower chain
    while (k >= 2 && cross2(hx[k - 2], hy[k - 2], hx[k - 1], hy[k - 1], x[i], y[i]) <= R(0)) --k;
    hx[k] = x[i]; hy[k] = y[i]; ++k;
  }
  for (int i = n - 2, lo = k + 1; i >= 0; --i) {  // upper chain
    while (k >= lo && cross2(hx[k - 2], hy[k - 2], hx[k - 1], hy[k - 1], x[i], y[i]) <= R(0)) --k;
    hx[k] = x[i]; hy[k] = y[i]; ++k;
  }
  --k;  // the last point repeats the first
  if (k < 1) k = 1;  // all points equal
  for (int i = 0; i < k; ++i) { x[i] = hx[i]; y[i] = hy[i]; }
  return k;
}

// The footprint of frustum fr in the new view rg. min_z: how close to a perspective eye a corner
// may come before the footprint becomes the whole screen (projections blow up there).
template <class R>
HPV_HD Footprint<R> frustum_footprint(const RayGen<R>& gen, const SegFrustum<R>& fr, const RayGen<R>& rg, R min_z) {
  Footprint<R> fp;
  for (int k = 0; k < 8; ++k)
    if (!project_point(rg, frustum_corner(gen, fr, k), min_z, &fp.x[k], &fp.y[k])) {
      fp.whole = true;
      fp.n = 0;
      fp.row0 = 0;
      fp.row1 = rg.height - 1;
      return fp;
    }
  fp.n = convex_hull(fp.x, fp.y, 8);
  R ylo = fp.y[0], yhi = fp.y[0], xlo = fp.x[0], xhi = fp.x[0];
  for (int i = 1; i < fp.n; ++i) {
    ylo = hmin(ylo, fp.y[i]); yhi = hmax(yhi, fp.y[i]);
    xlo = hmin(xlo, fp.x[i]); xhi = hmax(xhi, fp.x[i]);
  }
  // Off screen (or not finite): nothing to do. Comparisons are written so that NaN fails them.
  if (!(xhi >= -R(kSplatPad) && xlo <= R(rg.width - 1) + R(kSplatPad) && yhi >= -R(kSplatPad) &&
        ylo <= R(rg.height - 1) + R(kSplatPad))) {
    fp.n = 0;
    return fp;
  }
  fp.row0 = int(hmax(R(0), hceil(ylo - R(kSplatPad))));
  fp.row1 = int(hmin(R(rg.height - 1), hfloor(yhi + R(kSplatPad))));
  return fp;
}

// The pixel columns [*x0, *x1] of the footprint within rows [y0, y1] (inclusive, padded);
// false if none. The hull's x-range within a horizontal slab is reached on its edges, clipped
// to the slab.
template <class R>
HPV_HD bool footprint_columns(const Footprint<R>& fp, int width, int y0, int y1, int* x0, int* x1) {
  if (fp.whole) {
    *x0 = 0;
    *x1 = width - 1;
    return true;
  }
  const R ylo = R(y0) - R(kSplatPad), yhi = R(y1) + R(kSplatPad);
  R xlo = R(1e30), xhi = -R(1e30);
  for (int i = 0; i < fp.n; ++i) {
    const int j = i + 1 < fp.n ? i + 1 : 0;
    R ax = fp.x[i], ay = fp.y[i], bx = fp.x[j], by = fp.y[j];
    if (ay > by) { R t = ax; ax = bx; bx = t; t = ay; ay = by; by = t; }
    if (by < ylo || ay > yhi) continue;
    if (by - ay > R(0)) {  // the part of the edge inside the slab
      const R ta = hmax(R(0), (ylo - ay) / (by - ay)), tb = hmin(R(1), (yhi - ay) / (by - ay));
      const R xa = ax + (bx - ax) * ta, xb = ax + (bx - ax) * tb;
      xlo = hmin(xlo, hmin(xa, xb));
      xhi = hmax(xhi, hmax(xa, xb));
    } else {
      xlo = hmin(xlo, hmin(ax, bx));
      xhi = hmax(xhi, hmax(ax, bx));
    }
  }
  if (!(xhi >= xlo)) return false;
  *x0 = int(hmax(R(0), hceil(xlo - R(kSplatPad))));
  *x1 = int(hmin(R(width - 1), hfloor(xhi + R(kSplatPad))));
  return *x1 >= *x0;
}

// Calls emit(t) for every tile t (tile x tile pixels, tiles_x across, row-major) of a width-wide
// image that footprint fp may touch: per band of tile rows, the columns of the hull there.
template <class R, class Emit>
HPV_HD void for_each_footprint_tile(const Footprint<R>& fp, int width, int tile, int tiles_x, Emit&& emit) {
  if (fp.n == 0 && !fp.whole) return;
  for (int ty = fp.row0 / tile; ty <= fp.row1 / tile; ++ty) {
    const int y0 = hmax(fp.row0, ty * tile), y1 = hmin(fp.row1, ty * tile + tile - 1);
    int x0, x1;
    if (!footprint_columns(fp, width, y0, y1, &x0, &x1)) continue;
    for (int tx = x0 / tile; tx <= x1 / tile; ++tx) emit(ty * tiles_x + tx);
  }
}

// min_z for frustum_footprint: a millionth of the box diagonal (float corners closer to the
// eye plane than that may even lie behind it).
template <class R>
R splat_min_z(Vec3d box_min, Vec3d box_max) {
  return R(1e-6 * length(box_max - box_min));
}

// One fragment of a pixel: where the ray enters the supersegment, the length inside, which one.
struct SplatFragment {
  float s_in, len;
  std::uint32_t seg;
};

// Front-to-back order of a pixel's fragments; the index breaks ties (only zero-length contacts
// can tie: the frustums are disjoint), so that the order never depends on the emission order.
HPV_HD bool fragment_before(const SplatFragment& a, const SplatFragment& b) {
  return a.s_in < b.s_in || (a.s_in == b.s_in && a.seg < b.seg);
}

// Sorts a pixel's fragments by fragment_before in place, without allocating (the CUDA kernel's
// per-thread sort; the OpenMP driver uses std::sort, which gives the same order because the
// order is total): insertion sort for short lists, heap sort for long ones.
HPV_HD void sort_fragments(SplatFragment* a, int n) {
  if (n <= 24) {
    for (int i = 1; i < n; ++i) {
      const SplatFragment x = a[i];
      int j = i;
      for (; j > 0 && fragment_before(x, a[j - 1]); --j) a[j] = a[j - 1];
      a[j] = x;
    }
    return;
  }
  auto sift = [&](int root, int end) {  // max-heap on fragment_before over a[0, end)
    for (int child; (child = 2 * root + 1) < end; root = child) {
      if (child + 1 < end && fragment_before(a[child], a[child + 1])) ++child;
      if (!fragment_before(a[root], a[child])) return;
      const SplatFragment t = a[root]; a[root] = a[child]; a[child] = t;
    }
  };
  for (int i = n / 2 - 1; i >= 0; --i) sift(i, n);
  for (int end = n - 1; end > 0; --end) {
    const SplatFragment t = a[0]; a[0] = a[end]; a[end] = t;
    sift(0, end);
  }
}

// Composites a pixel's fragments, sorted front to back, as march_vdi_ray composites its pieces.
template <class R>
HPV_HD Vec4<R> composite_fragments(const SplatFragment* fr, int n, const Supersegment* segs, const float* sigma,
                                   const RayParams& p, std::uint64_t* composited) {
  VdiAccum<R> acc;
  acc.ert_on = p.ert < 1.0;
  acc.ert = R(p.ert);
  for (int i = 0; i < n && !acc.terminated(); ++i) {
    acc.over(segs[fr[i].seg], R(sigma[fr[i].seg]), R(fr[i].len));
    ++*composited;
  }
  return acc.result(p.background);
}

}  // namespace hpv
