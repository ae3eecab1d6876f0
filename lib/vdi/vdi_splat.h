// Rendering a VDI by splatting its supersegments' frustums (thesis Sec. 5.1.2, the rasterizing
// method), written once for the OpenMP driver (vdi_splat_cpu.cpp) and the CUDA kernel.
//
// Why a second renderer next to the march (vdi_march.h): the march's cost per new ray grows with
// the generating cells it crosses, most of which hold supersegments at other depths, so at
// 45-90 degrees it is hardly faster than raycasting. Splatting costs in proportion to the
// supersegments and the pixels they cover, not to the cells crossed. Measured on 2 CPU cores
// at 512^2 (bench/RESULTS.md, VDI): faster than the march from about 10 degrees on Shepp-Logan
// 512^3 and the CT head (1.3-2x at 45-90 degrees), slower at 0-5 degrees (binning every
// supersegment costs more than a ray that stays in its cell); both composite the same
// fragments, which at 90 degrees are 18-33 per pixel on the benchmark scenes.
//
// Method. Each supersegment is a convex frustum (geometry: the comment at the top of
// vdi_march.h). Its footprint in the new view is the convex hull of its 8 projected corners
// (a convex polyhedron in front of the eye projects to the hull of its projected vertices),
// scan-converted conservatively (a small pad in pixels). For every covered pixel the new ray is
// clipped exactly against the frustum's 6 half-spaces and the volume box (the march's clip);
// a non-empty interval [s_in, s_out] is a fragment, composited with the over operator (length
// l = s_out - s_in, the supersegment's extinction). The frustums are pairwise disjoint, and the
// drivers visit them in one visibility order valid for every new ray (CellOrder below: cells by
// their distance from the epipole, each cell's list in order), so each pixel composites its
// fragments as they come, front to back (a list seen from behind walked backwards); no pixel
// stores or sorts its fragments, and a pixel whose opacity reached ert skips the rest, as the
// march's ray stops. The result is the march's up to rounding. (Before, each pixel stored its
// fragments and sorted them by s_in: on the GPU that meant two tile passes and a device buffer
// of every fragment.) The footprint only decides which pixels are tried: an over-large one
// costs time, never accuracy; a corner at or behind a perspective eye (a camera inside or at
// the volume) makes it the whole screen.
//
// The drivers' units differ: the CUDA kernel splats each supersegment's frustum; the OpenMP
// driver splats runs of a list's consecutive supersegments (one footprint and one pyramid clip
// per pixel for the run, then depth_candidates and clip_to_depths per supersegment; see
// vdi_splat_cpu.cpp). Both produce the same fragments.
#pragma once
#include <cstdint>

#include "core/camera.h"
#include "core/supersegments.h"
#include "vdi/vdi_march.h"

namespace hpv {

// The precision of the splat's geometry (corners, footprints, clips) in both drivers. Double:
// a grazing ray's fragment length is a difference of two plane intersections -a / b with small
// b, and in float that cancellation left errors up to 5e-3 in single pixels at 512^2 (the float
// march has the same problem: up to 7e-2 at 90 degrees, against the double march). Scalar double
// costs the CPU about what float does; compositing stays in float, as the march's.
using SplatReal = double;

// Pixels of slack on every side of a footprint: corners and projections are rounded, the clip
// decides, so being generous only costs a few rejected pixels.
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

// The new camera as the footprints need it: a point x projects to the continuous pixel
// coordinates (P.x / P.z + cx, P.y / P.z + cy), P = (dot(r, ax), dot(r, ay), dot(r, az)),
// r = x - eye (P.z read as 1 for an orthographic camera), pixel (x, y)'s centre ray passing
// through (x, y). The pixel scale is folded into ax and ay.
template <class R>
struct SplatView {
  Vec3<R> eye, ax, ay, az;
  R cx, cy;
  R min_z;  // how close to a perspective eye a corner may come (see frustum_footprint)
  int width, height;
  bool ortho;
};

template <class R>
HPV_HD SplatView<R> splat_view(const RayGen<R>& rg, R min_z) {
  SplatView<R> v;
  v.eye = rg.eye;
  v.ax = rg.right * (R(rg.width) / (R(2) * rg.half_w));
  v.ay = rg.up * (-R(rg.height) / (R(2) * rg.half_h));
  v.az = rg.forward;
  v.cx = R(0.5) * R(rg.width) - R(0.5);
  v.cy = R(0.5) * R(rg.height) - R(0.5);
  v.min_z = min_z;
  v.width = rg.width;
  v.height = rg.height;
  v.ortho = rg.ortho;
  return v;
}

template <class R>
HPV_HD Vec3<R> to_splat_frame(const SplatView<R>& v, Vec3<R> r) {
  return Vec3<R>(dot(r, v.ax), dot(r, v.ay), dot(r, v.az));
}

// A generating pixel: its bounds, its central ray and its pyramid in the new camera's frame,
// shared by all supersegments of its list: the corner k (bit 0: u1 over u0, bit 1: v1 over v0)
// of the cross-section at depth D lies at base[k] + D * dir[k] (frame of SplatView).
template <class R>
struct GenPixel {
  PixelBounds<R> pb;
  Vec3<R> oc, dc;  // central ray: D(x) = dot(x - oc, dc)
  Vec3<R> base[4], dir[4];
};

template <class R>
HPV_HD GenPixel<R> gen_pixel(const RayGen<R>& g, const SplatView<R>& nv, int px, int py) {
  GenPixel<R> gp;
  gp.pb = pixel_bounds(g, px, py);
  g.ray(px, py, &gp.oc, &gp.dc);
  for (int k = 0; k < 4; ++k) {
    const R u = (k & 1) ? gp.pb.u1 : gp.pb.u0, v = (k & 2) ? gp.pb.v1 : gp.pb.v0;
    if (g.ortho) {  // the prism's edge: eye + right u + up v + forward D
      gp.base[k] = to_splat_frame(nv, g.eye + g.right * u + g.up * v - nv.eye);
      gp.dir[k] = to_splat_frame(nv, g.forward);
    } else {  // the pyramid's edge eye + lambda q meets the plane D at lambda = D / dot(q, dc)
      const Vec3<R> q = g.forward + g.right * u + g.up * v;
      gp.base[k] = to_splat_frame(nv, g.eye - nv.eye);
      gp.dir[k] = to_splat_frame(nv, q) * (R(1) / dot(q, gp.dc));
    }
  }
  return gp;
}

// One supersegment's frustum as the clip needs it: its pixel's bounds and central ray, its depths.
template <class R>
struct SegFrustum {
  PixelBounds<R> pb;
  Vec3<R> oc, dc;
  R tf, tb;
};

template <class R>
HPV_HD SegFrustum<R> seg_frustum(const GenPixel<R>& gp, const Supersegment& s) {
  SegFrustum<R> f;
  f.pb = gp.pb;
  f.oc = gp.oc;
  f.dc = gp.dc;
  f.tf = R(s.t_front);
  f.tb = R(s.t_back);
  return f;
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

// The part of the ray inside the box and a generating pixel's pyramid (its 4 side planes), and
// the ray's depth along the pixel's central ray, D(s) = d0 + dd s: what the supersegments of one
// list share (the CPU driver caches it per pixel while it walks a list).
template <class R>
struct PyramidClip {
  R s0, s1, d0, dd;
  bool hit;
};

template <class R>
HPV_HD PyramidClip<R> clip_to_pyramid(const PixelBounds<R>& b, Vec3<R> oc, Vec3<R> dc, const SplatRay<R>& r) {
  PyramidClip<R> c;
  c.s0 = r.s0;
  c.s1 = r.s1;
  c.d0 = dot(r.o - oc, dc);
  c.dd = dot(r.d, dc);
  const GenFrameRay<R>& f = r.f;
  // The same products as the neighbouring cell's planes, negated: p - X is -(X - p) exactly.
  const R pu0a = b.u0 * f.w.a, pu0b = b.u0 * f.w.b, pu1a = b.u1 * f.w.a, pu1b = b.u1 * f.w.b;
  const R pv0a = b.v0 * f.w.a, pv0b = b.v0 * f.w.b, pv1a = b.v1 * f.w.a, pv1b = b.v1 * f.w.b;
  // Boundary ownership follows the march's cell indices: u0 is boundary px (owned), u1 is
  // px + 1; rows count downwards in v, so v1 is boundary py (owned) and v0 is py + 1.
  c.hit = r.hit && clip_side(Lin<R>{pu0a - f.X.a, pu0b - f.X.b}, true, &c.s0, &c.s1) &&  // u >= u0
          clip_side(Lin<R>{f.X.a - pu1a, f.X.b - pu1b}, false, &c.s0, &c.s1) &&         // u <= u1
          clip_side(Lin<R>{f.Y.a - pv1a, f.Y.b - pv1b}, true, &c.s0, &c.s1) &&          // v <= v1
          clip_side(Lin<R>{pv0a - f.Y.a, pv0b - f.Y.b}, false, &c.s0, &c.s1);           // v >= v0
  return c;
}

// Restricts a pyramid clip to the depth planes D = tf and D = tb: the fragment [*s_in, *s_out].
template <class R>
HPV_HD bool clip_to_depths(const PyramidClip<R>& c, R tf, R tb, R* s_in, R* s_out) {
  if (!c.hit) return false;
  R s0 = c.s0, s1 = c.s1;
  if (!clip_halfspace(Lin<R>{tf - c.d0, -c.dd}, &s0, &s1)) return false;  // D >= t_front
  if (!clip_halfspace(Lin<R>{c.d0 - tb, c.dd}, &s0, &s1)) return false;   // D <= t_back
  *s_in = s0;
  *s_out = s1;
  return true;
}

// The supersegments [*k0, *k1) of a depth-sorted, disjoint list that a ray clipped to the list's
// pyramid (c, hit) may meet: those whose depth range comes within a margin m of the ray's,
// [D(s0), D(s1)] ordered. clip_to_depths decides for each; the margin (1e-9 of the magnitudes
// D is computed from, far above the rounding of D and of the clip's division) only keeps a
// borderline supersegment among the candidates, so restricting the clips to the candidates
// leaves every fragment, and so the image, unchanged.
template <class R>
HPV_HD void depth_candidates(const PyramidClip<R>& c, const Supersegment* list, std::uint32_t n, std::uint32_t* k0,
                             std::uint32_t* k1) {
  const R da = c.d0 + c.dd * c.s0, db = c.d0 + c.dd * c.s1;
  const R m = R(1e-9) * (habs(c.d0) + habs(c.dd) * (habs(c.s0) + habs(c.s1)));
  const R lo = hmin(da, db) - m, hi = hmax(da, db) + m;
  std::uint32_t a = 0, b = n;  // the first t_back >= lo (t_back ascends along the list)
  while (a < b) {
    const std::uint32_t mid = (a + b) / 2;
    if (R(list[mid].t_back) >= lo) b = mid; else a = mid + 1;
  }
  *k0 = a;
  while (a < n && R(list[a].t_front) <= hi) ++a;
  *k1 = a;
}

// Clips the ray to the frustum: the 4 side planes (through the generating eye, or parallel for
// an orthographic one), the box and the 2 depth planes. True with the fragment [*s_in, *s_out].
// (Clipping is a max of lower and a min of upper bounds, so the order of the planes does not
// change the result: cached and uncached clips agree bit for bit.)
template <class R>
HPV_HD bool clip_to_frustum(const SegFrustum<R>& fr, const SplatRay<R>& r, R* s_in, R* s_out) {
  return clip_to_depths(clip_to_pyramid(fr.pb, fr.oc, fr.dc, r), fr.tf, fr.tb, s_in, s_out);
}

// The footprint of a frustum in the new view, in continuous pixel coordinates (pixel (x, y)'s
// centre ray passes through (x, y)): the convex hull of the 8 projected corners, or the whole
// screen. The hull is not built: its boundary consists of projected edges of the frustum (the
// silhouette), and every projected edge lies inside it, so within any horizontal slab the hull's
// x-range is that of the 12 projected edges clipped to the slab. That needs no sorting (an
// explicit monotone-chain hull took a third of a render's time, mostly in its sort).
template <class R>
struct Footprint {
  bool on_screen = false;  // false: nothing to rasterize
  bool whole = false;      // a corner at or behind a perspective eye: every pixel may be covered
  // The projected edges, each from (ax, ay) to (bx, by) with ay <= by, and dx/dy (0 if flat):
  // what every row's query needs, with the divisions done once.
  R ax[12], ay[12], bx[12], by[12], slope[12];
  int row0 = 0, row1 = -1; // rows that may be covered, inclusive, clamped to the screen
};

// The frustum's 12 edges: corner pairs that differ in one bit.
HPV_HD int frustum_edge(int e, int end) {
  const int bit = 1 << (e >> 2), low = e & 3;  // the 4 corners without `bit`, in order
  const int a = bit == 1 ? low << 1 : (bit == 2 ? ((low & 2) << 1) | (low & 1) : low);
  return end ? a | bit : a;
}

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

// The 8 corners of the frustum of gp's pyramid between depths tf and tb, projected into nv
// (corner k: bit 0 u1 over u0, bit 1 v1 over v0, bit 2 the back plane); false if one lies
// closer than nv.min_z to a perspective eye's plane.
template <class R>
HPV_HD bool frustum_corners(const GenPixel<R>& gp, const SplatView<R>& nv, R tf, R tb, R* x, R* y) {
  for (int k = 0; k < 8; ++k) {
    const Vec3<R> P = gp.base[k & 3] + gp.dir[k & 3] * ((k & 4) ? tb : tf);
    if (nv.ortho) {
      x[k] = P.x + nv.cx;
      y[k] = P.y + nv.cy;
    } else if (P.z > nv.min_z) {
      const R iz = R(1) / P.z;
      x[k] = P.x * iz + nv.cx;
      y[k] = P.y * iz + nv.cy;
    } else {
      return false;
    }
  }
  return true;
}

// The footprint in the new view nv of the frustum of gp's pyramid between depths tf and tb. A
// corner closer than nv.min_z to a perspective eye's plane (a camera inside or next to the
// volume; projections blow up there) makes it the whole screen.
template <class R>
HPV_HD Footprint<R> frustum_footprint(const GenPixel<R>& gp, const SplatView<R>& nv, R tf, R tb) {
  Footprint<R> fp;
  R x[8], y[8];
  if (!frustum_corners(gp, nv, tf, tb, x, y)) {
    fp.whole = true;
    fp.row0 = 0;
    fp.row1 = nv.height - 1;
    return fp;
  }
  R ylo = y[0], yhi = y[0], xlo = x[0], xhi = x[0];
  for (int i = 1; i < 8; ++i) {
    ylo = hmin(ylo, y[i]); yhi = hmax(yhi, y[i]);
    xlo = hmin(xlo, x[i]); xhi = hmax(xhi, x[i]);
  }
  // Off screen (or not finite): nothing to do. Comparisons are written so that NaN fails them.
  if (!(xhi >= -R(kSplatPad) && xlo <= R(nv.width - 1) + R(kSplatPad) && yhi >= -R(kSplatPad) &&
        ylo <= R(nv.height - 1) + R(kSplatPad)))
    return fp;
  fp.on_screen = true;
  for (int e = 0; e < 12; ++e) {
    int i = frustum_edge(e, 0), j = frustum_edge(e, 1);
    if (y[i] > y[j]) { const int t = i; i = j; j = t; }
    fp.ax[e] = x[i];
    fp.ay[e] = y[i];
    fp.bx[e] = x[j];
    fp.by[e] = y[j];
    fp.slope[e] = y[j] > y[i] ? (x[j] - x[i]) / (y[j] - y[i]) : R(0);
  }
  fp.row0 = int(hmax(R(0), hceil(ylo - R(kSplatPad))));
  fp.row1 = int(hmin(R(nv.height - 1), hfloor(yhi + R(kSplatPad))));
  return fp;
}

// The pixel columns [*x0, *x1] of the footprint within rows [y0, y1] (inclusive, padded);
// false if none (see Footprint: the projected edges clipped to the slab).
template <class R>
HPV_HD bool footprint_columns(const Footprint<R>& fp, int width, int y0, int y1, int* x0, int* x1) {
  if (fp.whole) {
    *x0 = 0;
    *x1 = width - 1;
    return true;
  }
  const R ylo = R(y0) - R(kSplatPad), yhi = R(y1) + R(kSplatPad);
  R xlo = R(1e30), xhi = -R(1e30);
  for (int e = 0; e < 12; ++e) {
    const R ay = fp.ay[e], by = fp.by[e];
    if (by < ylo || ay > yhi) continue;
    R xa, xb;
    if (by > ay) {  // the part of the edge inside the slab
      xa = fp.ax[e] + (hmax(ylo, ay) - ay) * fp.slope[e];
      xb = fp.ax[e] + (hmin(yhi, by) - ay) * fp.slope[e];
    } else {
      xa = fp.ax[e];
      xb = fp.bx[e];
    }
    xlo = hmin(xlo, hmin(xa, xb));
    xhi = hmax(xhi, hmax(xa, xb));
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
  if (!fp.on_screen && !fp.whole) return;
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

// The visibility order of the generating cells (pixel pyramids) for the new camera, one order
// for every new ray at once, so that a tile's pixels can composite fragments as they come instead
// of storing and sorting them per pixel.
//
// Why it exists: all new rays come from one source, the new eye (or, for an orthographic camera,
// the point at infinity behind its rays). In the generating camera's tangent plane (the plane of
// its pixel cells) every new ray's part in front of the generating eye projects to a segment of
// a line through the source's projection e, the epipole, and moves along it monotonically:
// away from e if the source lies in front of the generating eye's plane (or on it: e is then at
// infinity), towards e if it lies behind. (A projective map is monotonic on each side of its pole;
// everything a VDI holds lies in front of the generating eye.) So along each new ray both cell
// indices move monotonically away from (towards) e's cell, and every step into a neighbouring
// cell changes the Manhattan distance |px - ie| + |py - je| by one or two in that direction: the
// cells a ray meets have strictly increasing (decreasing) distance. Sorting cells by it orders
// every ray's cells front to back; cells of equal distance never share a ray. Within a cell the
// ray's depth along the pixel's central ray is linear (PyramidClip::dd), so its supersegments come
// in list order or, seen from behind (dd < 0), reversed (composite_candidates). A driver that
// splits a list into several pieces (the CPU's runs) must hand a pixel that sees the list from
// behind those pieces in reverse order too.
// (A coordinate of e outside the image is clamped to one cell outside it: every cell then lies on
// the same side of it, so the distances keep their order; an e at infinity clamps the same way.)
// A ray whose projection passes within rounding (1e-13 pixels) of a cell boundary through e could
// see two cells with their distances swapped; outside that sliver the order is exact.
struct CellOrder {
  int ie = 0, je = 0;       // the epipole's cell, each index clamped to [-1, width] / [-1, height]
  bool inward = false;      // the rays approach e: keys count down
  std::uint32_t kmax = 0;   // width + height + 2, above every distance
  HPV_HD std::uint32_t key(int px, int py) const {
    const int dx = px > ie ? px - ie : ie - px, dy = py > je ? py - je : je - py;
    const std::uint32_t k = std::uint32_t(dx + dy);
    return inward ? kmax - k : k;
  }
};

// Clamps continuous cell coordinate c (possibly infinite) to a cell index in [-1, n].
inline int clamp_cell(double c, int n) {
  if (c != c) return 0;  // NaN: the rays do not move along this axis, any index orders them
  if (c < 0.0) return -1;
  if (c >= double(n)) return n;
  return int(c);
}

// The order for new camera rg over generating camera g (both perspective or orthographic).
template <class R>
CellOrder cell_order(const RayGen<R>& g, const RayGen<R>& rg) {
  // The source in the generating camera's homogeneous tangent-plane coordinates (sx, sy, sw):
  // the new eye (a point, sw the depth along g's view direction, or 1 for an orthographic g),
  // or the direction the orthographic rays come from (sw 0 for an orthographic g).
  const Vec3<R> s = rg.ortho ? rg.forward * R(-1) : rg.eye - g.eye;
  const double sx = double(dot(s, g.right)), sy = double(dot(s, g.up));
  const double sw = g.ortho ? (rg.ortho ? 0.0 : 1.0) : double(dot(s, g.forward));
  const double inf = HUGE_VAL;
  double u, v;  // e in the tangent plane, possibly at infinity
  if (sw != 0.0) {
    u = sx / sw;
    v = sy / sw;
  } else {
    u = sx > 0.0 ? inf : (sx < 0.0 ? -inf : 0.0);
    v = sy > 0.0 ? inf : (sy < 0.0 ? -inf : 0.0);
  }
  // Pixel coordinates as pixel_bounds lays them out: u from -half_w, rows downwards in v.
  const double cx = (u + double(g.half_w)) * double(g.width) / (2.0 * double(g.half_w));
  const double cy = (double(g.half_h) - v) * double(g.height) / (2.0 * double(g.half_h));
  CellOrder o;
  o.ie = clamp_cell(hfloor(cx), g.width);
  o.je = clamp_cell(hfloor(cy), g.height);
  o.inward = sw < 0.0;
  o.kmax = std::uint32_t(g.width) + std::uint32_t(g.height) + 2u;
  return o;
}

// Composites the supersegments list[k0, k1) (depth_candidates of pc) that pc's ray meets, in
// the ray's order: list order, or reversed where the list is seen from behind (pc.dd < 0).
// Stops where the opacity reaches ert, as march_vdi_ray does; returns the pieces composited.
template <class R>
HPV_HD std::uint32_t composite_candidates(const PyramidClip<SplatReal>& pc, const Supersegment* list, const float* sigma,
                                          std::uint32_t k0, std::uint32_t k1, VdiAccum<R>* acc) {
  std::uint32_t n = 0;
  const bool behind = pc.dd < SplatReal(0);
  for (std::uint32_t i = k0; i < k1 && !acc->terminated(); ++i) {
    const std::uint32_t k = behind ? k1 - 1 - (i - k0) : i;
    SplatReal s_in, s_out;
    if (clip_to_depths(pc, SplatReal(list[k].t_front), SplatReal(list[k].t_back), &s_in, &s_out)) {
      acc->over(list[k], R(sigma[k]), R(s_out - s_in));
      ++n;
    }
  }
  return n;
}

template <class R>
HPV_HD VdiAccum<R> splat_accum(const RayParams& p) {
  VdiAccum<R> a;
  a.ert_on = p.ert < 1.0;
  a.ert = R(p.ert);
  return a;
}

}  // namespace hpv
