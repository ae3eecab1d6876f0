// Supersegment generation while raycasting (thesis Sec. 5.1.1, Alg. 5), written once for the
// OpenMP driver and the CUDA kernels (the pattern of raycast.h).
//
// A ray is marched exactly like integrate_ray (the same RayMarch<R> lattice, samples, opacity
// correction, shading and early termination), and in addition its samples are partitioned into
// supersegments: colour and opacity are composited within a supersegment only. A supersegment is
// closed
//   - when the criterion Gamma (Eq. 5.1, below) says the next sample differs too much,
//   - when the ray enters empty space (a transparent sample, or a sample skipped because its
//     macrocell is transparent): empty space is skipped, not stored,
//   - at the end of the ray (its exit from the box, or early termination).
// Each closed supersegment is emitted with its front and back depth (ray parameter t along the
// normalized ray direction from the pixel's ray origin: the start of its first segment and the
// end of its last one), its non-premultiplied colour C = c / alpha and its opacity alpha = 1 - T.
//
// Compositing the emitted supersegments of a ray front to back with the over operator gives
// exactly the ray's raycast colour (compositing is associative), whatever Gamma decided.
#pragma once
#include <cstdint>

#include "core/macrocell.h"
#include "core/raycast.h"

namespace hpv {

// One supersegment, as stored in a VDI (24 bytes; the device kernels write it directly).
struct Supersegment {
  float t_front = 0, t_back = 0;  // depth range along the generating pixel's ray
  float r = 0, g = 0, b = 0;      // non-premultiplied colour
  float a = 0;                    // opacity over [t_front, t_back]
};

struct SupersegmentParams {
  double gamma = 0.5;  // sensitivity of Gamma (>= 0); 0 splits wherever anything changes
  int max_count = 0;   // at most this many per ray (the last one absorbs the tail); 0: unlimited
};

// e^x for x <= 0 (and -inf), for deciding Gamma cheaply (SupersegmentBuilder::splits): 2^y with
// y = x log2(e) split into n + f, 2^f by a degree-4 minimax polynomial on [0, 1) (relative error
// 3.6e-6, 1e-5 with the float rounding of y at |y| < 126) and 2^n put into the exponent bits.
// Absolute error below kFastExpError (a 10x margin) since e^x <= 1.
constexpr float kFastExpError = 1e-4f;
HPV_HD float exp_nonpositive_fast(float x) {
  float y = x * 1.44269504f;
  if (!(y > -126.f)) return 0.f;  // e^x < 1.2e-38 (and -inf)
  int n = int(y);         // truncation, ceil(y) for -126 < y <= 0 ...
  n -= float(n) > y;      // ... so floor(y): cheaper than floorf's SSE2 expansion, and exact
  float f = y - float(n);
  float p = 1.0000036f + f * (0.69296956f + f * (0.24162132f + f * (0.05171774f + f * 0.01368398f)));
  return p * hexp2_int(n);
}

// The open supersegment of one ray and the rules that close it.
template <class R>
struct SupersegmentBuilder {
  R gamma = 0;
  R inv_ref = 1;
  int max_count = 0;
  int emitted = 0;
  bool open = false;
  bool merging = false;    // the last allowed supersegment: it takes every later sample
  std::int64_t last = -2;  // index of the last segment composited into the open supersegment
  R t_front = 0, t_back = 0;
  R mu = 0;                // its length: the sum of its segments' lengths (Eq. 5.2)
  Vec3<R> c{R(0), R(0), R(0)};  // premultiplied colour composited within it
  R trans = R(1);               // its transmittance

  HPV_HD SupersegmentBuilder(const SupersegmentParams& sp, R inv_reference)
      : gamma(R(sp.gamma)), inv_ref(inv_reference), max_count(sp.max_count) {}

  // Gamma (Eq. 5.1), rebuilt from the prose of Sec. 5.1.1 because the extracted formula is
  // garbled ("gamma > |...|" reads as the merge condition): a new segment i with colour c(i) and
  // TF opacity alpha(i) is merged into the open supersegment if its length-corrected premultiplied
  // colour and opacity differ from the supersegment's by at most gamma; otherwise Gamma fires and a
  // new supersegment starts. The length correction gives the sample the supersegment's length
  // mu(sf, i-1) (Eq. 5.2): alpha^ = 1 - (1 - alpha(i))^(mu / l), the opacity a homogeneous stretch
  // of the sample's material would have over the same length, so that a homogeneous medium
  // compares equal however long the supersegment grows. The difference |.| is the L1 norm of the
  // 4-vector (c - alpha^ c(i), (1 - T) - alpha^) of premultiplied RGB and opacity (range [0, 4]):
  // with the Euclidean norm (range [0, 2]) Gamma almost never fired for gamma >= 1 on our scenes,
  // which left the thesis's range 0.15 .. 1.5 without effect at its upper end.
  // log_keep = log(1 - alpha(i)) of the TF opacity (one reference length).
  //
  // Cost: the exact alpha^ needs an expm1 per sample, which on the CPU is as much as the rest of
  // the sample's compositing. So Gamma is decided first with alpha^ from exp_nonpositive_fast
  // (absolute error below kFastExpError): |.| is Lipschitz in alpha^ with constant
  // sum(col) + 1, so a difference farther than that bound from gamma decides exactly as the exact
  // alpha^ would; only the rare samples within the bound evaluate expm1. The partition is
  // therefore the exact criterion's, bit for bit (tested against it).
  HPV_HD R difference(Vec3<R> col, R ahat) const {
    return habs(c.x - ahat * col.x) + habs(c.y - ahat * col.y) + habs(c.z - ahat * col.z) + habs((R(1) - trans) - ahat);
  }
  HPV_HD bool splits_exact(Vec3<R> col, R log_keep) const {
    return difference(col, -hexpm1(mu * inv_ref * log_keep)) > gamma;
  }
  HPV_HD bool splits(Vec3<R> col, R log_keep) const {
    const R x = mu * inv_ref * log_keep;
    if (!(x <= R(0))) return splits_exact(col, log_keep);  // NaN: as the exact rule decides
    const R ahat = R(1) - R(exp_nonpositive_fast(float(x)));
    const R diff = difference(col, ahat);
    const R margin = R(kFastExpError) * (habs(col.x) + habs(col.y) + habs(col.z) + R(1)) + R(1e-6);
    if (diff > gamma + margin) return true;
    if (diff <= gamma - margin) return false;
    return splits_exact(col, log_keep);
  }

  template <class Sink>
  HPV_HD void close(Sink& sink) {
    if (!open) return;
    open = false;
    R alpha = R(1) - trans;
    if (!(alpha > R(0))) return;  // nothing visible (opacities that underflowed): not stored
    ++emitted;
    R inv = R(1) / alpha;  // factor the opacity out of the premultiplied colour (Alg. 5, l. 10)
    Supersegment s;
    s.t_front = float(t_front);
    s.t_back = float(t_back);
    s.r = float(c.x * inv);
    s.g = float(c.y * inv);
    s.b = float(c.z * inv);
    s.a = float(alpha);
    sink.emit(s);
  }

  // Adds segment i ([t_start, t_start + seg], shaded colour col, corrected opacity a) to the ray's
  // partition. A gap since the last added segment means empty space in between.
  template <class Sink>
  HPV_HD void add(std::int64_t i, R t_start, R seg, Vec3<R> col, R a, R log_keep, Sink& sink) {
    if (open && !merging && (i != last + 1 || splits(col, log_keep))) close(sink);
    if (!open) {
      open = true;
      merging = max_count > 0 && emitted >= max_count - 1;
      // Not before the previous one's back (t_start + seg of the previous segment may round an
      // ulp past this segment's start), so that a list stays sorted and disjoint.
      t_front = hmax(t_start, t_back);
      mu = R(0);
      c = Vec3<R>(R(0), R(0), R(0));
      trans = R(1);
    }
    c = c + col * (trans * a);
    trans = trans * (R(1) - a);
    mu = mu + seg;
    t_back = t_start + seg;
    last = i;
  }
};

// True if the brick holding pos may contribute. Looking the brick up per sample (instead of the
// DDA of integrate_ray_macrocell) skips exactly the same samples: every sample in a transparent
// brick, its faces included, is transparent because a brick's value range covers its apron. What
// it does not save is the loop over the skipped segment indices, which costs a few flops each
// against the trilinear gather and TF lookup it avoids.
template <class R>
HPV_HD bool macrocell_may_contribute(const MacrocellView& mc, Vec3<R> pos) {
  int i = hclamp(int(hfloor((pos.x - R(mc.origin.x)) / R(mc.brick_size.x))), 0, mc.bx - 1);
  int j = hclamp(int(hfloor((pos.y - R(mc.origin.y)) / R(mc.brick_size.y))), 0, mc.by - 1);
  int k = hclamp(int(hfloor((pos.z - R(mc.origin.z)) / R(mc.brick_size.z))), 0, mc.bz - 1);
  return mc.brick_opaque(i, j, k);
}

// Marches one ray, emitting its supersegments front to back into sink.emit(const Supersegment&),
// and returns the ray's raycast colour (what integrate_ray returns; with kRayColour false only
// its opacity, for callers that want just the VDI: the colour sum is per-sample work the
// supersegments do not need). mc: skip transparent macrocells (nullptr: none). Sinks are the
// CPU's per-tile list, and the CUDA count and fill passes.
template <class R, bool kRayColour = true, class Vol, class TF, class Sink>
HPV_HD Vec4<R> generate_supersegments(const Vol& vol, const TF& tf, const MacrocellView* mc, Vec3<R> o, Vec3<R> d,
                                      const RayParams& p, const SupersegmentParams& sp, Sink& sink,
                                      RayStats* stats) {
  RayMarch<R> m;
  if (m.begin(o, d, p)) {
    SupersegmentBuilder<R> b(sp, m.inv_ref);
    for (std::int64_t i = 0; i < m.n; ++i) {
      R seg = m.seg_length(i);
      if (!(seg > R(0))) break;
      Vec3<R> pos = m.midpoint(i, seg);
      if (mc && !macrocell_may_contribute(*mc, pos)) continue;
      ++m.taken;
      Vec4<R> rgba = tf.lookup(vol.sample_tf(pos));
      if (!(rgba.w > R(0))) continue;  // empty space: the next sample sees the gap and closes
      // RayMarch::composite, with log(1 - alpha) kept for Gamma: a = correct_opacity(alpha,
      // seg / l) computed by the same operations, so the ray's colour is the plain integrator's.
      R log_keep = rgba.w >= R(1) ? -R(HUGE_VAL) : hlog1p(-rgba.w);
      R a = -hexpm1(seg * m.inv_ref * log_keep);
      Vec3<R> col(rgba.x, rgba.y, rgba.z);
      if (p.shading) {
        ++m.shaded;
        col = shade(col, vol.gradient_tf(pos), m.d, p);
      }
      if (kRayColour) m.c = m.c + col * (m.trans * a);
      m.trans = m.trans * (R(1) - a);
      b.add(i, m.seg_start(i), seg, col, a, log_keep, sink);
      if (m.terminated()) break;
    }
    b.close(sink);
  }
  return m.finish(p, stats);
}

}  // namespace hpv
