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

// Integrates one ray. The clipped interval [t0, t1] is cut into n = ceil(len/step) segments,
// the last one shorter so that the segments sum to the exact length; each is sampled at its
// midpoint and its opacity corrected for its own length (so a constant medium gives exactly
// 1 - (1 - alpha)^(len/l) whatever the step).
template <class R, class Vol, class TF>
HPV_HD Vec4<R> integrate_ray(const Vol& vol, const TF& tf, Vec3<R> o, Vec3<R> d, const RayParams& p,
                             RayStats* stats) {
  R t0, t1;
  Vec3<R> c(R(0), R(0), R(0));
  R trans = R(1);
  if (intersect_box(o, d, Vec3<R>(p.box_min), Vec3<R>(p.box_max), &t0, &t1)) {
    const R len = t1 - t0;
    const R step = R(p.step);
    const R inv_ref = R(1) / R(p.ref_length);
    const bool ert_on = p.ert < 1.0;
    const R ert = R(p.ert);
    const std::int64_t n = std::int64_t(hceil(len / step));
    std::uint64_t taken = 0, shaded = 0;
    for (std::int64_t i = 0; i < n; ++i) {
      R s0 = t0 + R(i) * step;
      R seg = hmin(step, t1 - s0);
      if (!(seg > R(0))) break;
      Vec3<R> pos = o + d * (s0 + R(0.5) * seg);
      ++taken;
      Vec4<R> rgba = tf.lookup(vol.sample_tf(pos));
      if (!(rgba.w > R(0))) continue;
      R a = correct_opacity(rgba.w, seg * inv_ref);
      Vec3<R> col(rgba.x, rgba.y, rgba.z);
      if (p.shading) {
        ++shaded;
        col = shade(col, vol.gradient_tf(pos), d, p);
      }
      R w = trans * a;
      c = c + col * w;
      trans = trans * (R(1) - a);
      if (ert_on && R(1) - trans >= ert) break;
    }
    if (stats) {
      stats->samples += taken;
      stats->shaded += shaded;
    }
  }
  return Vec4<R>(c.x + trans * R(p.background.x), c.y + trans * R(p.background.y),
                 c.z + trans * R(p.background.z), R(1) - trans);
}

}  // namespace hpv
