// The per-ray emission-absorption integral (Alg. 3 with the opacity correction of Eq. 2.18),
// written once for the OpenMP driver and the CUDA kernel.
#pragma once
#include <cstdint>

#include "camera.h"
#include "hd.h"
#include "vec.h"

namespace hpv {

struct RayParams {
  double step = 0.5;       // step length in world units (= --step * reference length)
  double ref_length = 1;   // l: TF alpha is the opacity of a slab this thick
  double ert = 0.99;       // stop once the accumulated opacity reaches this; >= 1 disables
  bool shading = false;    // Blinn-Phong with a headlight
  float ambient = 0.3f, diffuse = 0.7f, specular = 0.3f, shininess = 32.f;
  Vec3f background{0, 0, 0};
  Vec3d box_min, box_max;
};

struct RayStats {
  std::uint64_t samples = 0;  // samples taken (transparent ones included)
  std::uint64_t shaded = 0;   // samples whose gradient was evaluated
};

// alpha' = 1 - (1 - alpha)^(delta/l), via expm1/log1p to stay accurate for small alpha.
template <class R>
HPV_HD R correct_opacity(R alpha, R rel_length) {
  if (alpha <= R(0) || rel_length <= R(0)) return R(0);
  if (alpha >= R(1)) return R(1);
  return -hexpm1(rel_length * hlog1p(-alpha));
}

// Blinn-Phong with the light at the eye (l = v = -d), two-sided. A vanishing gradient (a
// homogeneous region) has no normal: the sample is then left unshaded instead of producing NaN.
template <class R>
HPV_HD Vec3<R> shade(Vec3<R> color, Vec3<R> grad, Vec3<R> d, const RayParams& p) {
  R g = length(grad);
  if (!(g > R(1e-12))) return color;
  Vec3<R> n = grad * (R(1) / g);
  R ndl = habs(dot(n, d));  // |n . l| with l = -d
  R spec = hpow(ndl, R(p.shininess));  // half vector = l for a headlight
  R k = R(p.ambient) + R(p.diffuse) * ndl;
  R s = R(p.specular) * spec;
  return Vec3<R>(color.x * k + s, color.y * k + s, color.z * k + s);
}

// The state of one ray front to back: the clipped interval, the sample lattice and the
// accumulated colour and transmittance. The plain, macrocell and leap integrators all march with
// it, so they put samples at the same positions and composite them identically.
//
// The clipped interval [t0, t1] is cut into n = ceil(len/step) segments, the last one shorter so
// that the segments sum to the exact length; segment i is sampled at its midpoint and its opacity
// corrected for its own length (so a constant medium gives exactly 1 - (1 - alpha)^(len/l)
// whatever the step).
template <class R>
struct RayMarch {
  Vec3<R> o, d;
  R t0 = 0, t1 = 0, step = 1, inv_ref = 1, ert = 1;
  bool ert_on = false;
  std::int64_t n = 0;
  Vec3<R> c{R(0), R(0), R(0)};
  R trans = R(1);
  std::uint64_t taken = 0, shaded = 0;

  // False if the ray misses the volume box.
  HPV_HD bool begin(Vec3<R> origin, Vec3<R> dir, const RayParams& p) {
    o = origin;
    d = dir;
    if (!intersect_box(o, d, Vec3<R>(p.box_min), Vec3<R>(p.box_max), &t0, &t1)) return false;
    step = R(p.step);
    inv_ref = R(1) / R(p.ref_length);
    ert_on = p.ert < 1.0;
    ert = R(p.ert);
    n = std::int64_t(hceil((t1 - t0) / step));
    return true;
  }
  HPV_HD R seg_start(std::int64_t i) const { return t0 + R(i) * step; }
  // Length of segment i (0 past the end).
  HPV_HD R seg_length(std::int64_t i) const { return hmax(R(0), hmin(step, t1 - seg_start(i))); }
  HPV_HD Vec3<R> midpoint(std::int64_t i, R seg) const { return o + d * (seg_start(i) + R(0.5) * seg); }
  HPV_HD bool terminated() const { return ert_on && R(1) - trans >= ert; }

  // Composites a sample of TF colour/alpha over a segment of length seg. grad() is called only
  // for non-transparent samples when shading is on.
  template <class GradFn>
  HPV_HD void composite(Vec4<R> rgba, R seg, const RayParams& p, const GradFn& grad) {
    if (!(rgba.w > R(0))) return;
    R a = correct_opacity(rgba.w, seg * inv_ref);
    Vec3<R> col(rgba.x, rgba.y, rgba.z);
    if (p.shading) {
      ++shaded;
      col = shade(col, grad(), d, p);
    }
    c = c + col * (trans * a);
    trans = trans * (R(1) - a);
  }

  // Samples segment i of the volume (trilinear) and composites it.
  template <class Vol, class TF>
  HPV_HD void sample_segment(const Vol& vol, const TF& tf, std::int64_t i, R seg, const RayParams& p) {
    Vec3<R> pos = midpoint(i, seg);
    ++taken;
    composite(tf.lookup(vol.sample_tf(pos)), seg, p, [&] { return vol.gradient_tf(pos); });
  }

  HPV_HD Vec4<R> finish(const RayParams& p, RayStats* stats) const {
    if (stats) {
      stats->samples += taken;
      stats->shaded += shaded;
    }
    return Vec4<R>(c.x + trans * R(p.background.x), c.y + trans * R(p.background.y),
                   c.z + trans * R(p.background.z), R(1) - trans);
  }
};

// Integrates one ray through every segment (no skipping but early termination).
template <class R, class Vol, class TF>
HPV_HD Vec4<R> integrate_ray(const Vol& vol, const TF& tf, Vec3<R> o, Vec3<R> d, const RayParams& p,
                             RayStats* stats) {
  RayMarch<R> m;
  if (m.begin(o, d, p)) {
    for (std::int64_t i = 0; i < m.n; ++i) {
      R seg = m.seg_length(i);
      if (!(seg > R(0))) break;
      m.sample_segment(vol, tf, i, seg, p);
      if (m.terminated()) break;
    }
  }
  return m.finish(p, stats);
}

}  // namespace hpv
