// Raycasting the integrated leap volume (Sec. 4.1.2). Each 16-bit voxel is either a 15-bit
// quantized density (MSB 0) or a leap voxel (MSB 1) whose low 15 bits give, in units of
// leap_unit, how far a ray may travel from the voxel centre while every trilinear stencil it
// meets stays inside the voxel's homogeneous region. Guard voxels, holding the region's value,
// surround the leap voxels, so that:
//   - trilinear sampling (the default) never needs a leap voxel's density: a stencil that holds
//     one holds guards of the same region too, whose value is substituted;
//   - the thesis switches a ray to nearest-neighbour mode after two consecutive uniform
//     stencils (passing the guards); here the nearest voxel to the sample is one of the
//     stencil's eight, so it can only be a leap voxel when the stencil holds one: the switch is
//     implied by that test and needs no per-sample state. An MSB nearest voxel triggers a leap of
//     variable length, composited as one constant segment with its opacity corrected by the
//     actual length; any stencil without leap voxels is sampled trilinearly again.
// Leaps are rounded down to whole steps, so samples stay on the lattice of the plain integrator:
// in exactly constant regions (leapgen --range 0) the image equals the plain one.
#pragma once
#include <cstdint>

#include "core/raycast.h"

namespace hpv {

constexpr std::uint16_t kLeapBitHD = 0x8000;

template <class R>
struct LeapView {
  const std::uint16_t* data = nullptr;
  int nx = 0, ny = 0, nz = 0;
  Vec3<R> origin, inv_spacing;
  R tf_scale = 1, tf_offset = 0;  // quantized value q -> TF coordinate
  R leap_unit = 1;                // world length of one leap unit

  HPV_HD std::uint16_t voxel(int i, int j, int k) const {
    return data[(std::size_t(k) * ny + j) * std::size_t(nx) + i];
  }
  HPV_HD Vec3<R> index_of(Vec3<R> p) const {
    return Vec3<R>((p.x - origin.x) * inv_spacing.x - R(0.5), (p.y - origin.y) * inv_spacing.y - R(0.5),
                   (p.z - origin.z) * inv_spacing.z - R(0.5));
  }
  HPV_HD Vec3<R> centre_of(int i, int j, int k) const {
    return Vec3<R>(origin.x + (R(i) + R(0.5)) / inv_spacing.x, origin.y + (R(j) + R(0.5)) / inv_spacing.y,
                   origin.z + (R(k) + R(0.5)) / inv_spacing.z);
  }
  HPV_HD void nearest(Vec3<R> p, int* i, int* j, int* k) const {
    Vec3<R> u = index_of(p);
    *i = hclamp(int(hfloor(u.x + R(0.5))), 0, nx - 1);
    *j = hclamp(int(hfloor(u.y + R(0.5))), 0, ny - 1);
    *k = hclamp(int(hfloor(u.z + R(0.5))), 0, nz - 1);
  }
};

// One trilinear stencil: the eight voxels, the weights and the lower corner's grid index.
template <class R>
struct LeapStencil {
  std::uint16_t v[8];
  R fu, fv, fw;
  int i0, j0, k0, i1, j1, k1;  // the stencil's grid corners (clamped at the box faces)

  HPV_HD_HOT bool has_leap() const {
    std::uint16_t o = 0;
    for (int q = 0; q < 8; ++q) o |= v[q];
    return (o & kLeapBitHD) != 0;
  }
  HPV_HD bool uniform() const {
    for (int q = 1; q < 8; ++q)
      if (v[q] != v[0]) return false;
    return (v[0] & kLeapBitHD) == 0;
  }
  // The voxel nearest to the sample and its grid indices: needed only where the stencil holds
  // leap voxels, so computed on demand, not per sample. Selected with constant indices: indexing
  // v by a computed index would put the stencil into local memory on the GPU (measured: a
  // 56-byte stack frame per thread, written and read back at every sample).
  HPV_HD std::uint16_t nearest(int* ni, int* nj, int* nk) const {
    const bool x = fu >= R(0.5), y = fv >= R(0.5), z = fw >= R(0.5);
    *ni = x ? i1 : i0;
    *nj = y ? j1 : j0;
    *nk = z ? k1 : k0;
    const std::uint16_t a0 = x ? v[1] : v[0], a1 = x ? v[3] : v[2], a2 = x ? v[5] : v[4], a3 = x ? v[7] : v[6];
    const std::uint16_t b0 = y ? a1 : a0, b1 = y ? a3 : a2;
    return z ? b1 : b0;
  }
  // A density voxel of the stencil, if any (guard of the region when leap voxels are present).
  HPV_HD bool some_density(std::uint16_t* q) const {
    for (int k = 0; k < 8; ++k)
      if (!(v[k] & kLeapBitHD)) {
        *q = v[k];
        return true;
      }
    return false;
  }
  // Trilinear value with every leap voxel replaced by `subst` (none_leap: the caller knows the
  // stencil has no leap voxel, the common case, which then costs what a plain sample costs).
  HPV_HD_HOT R value(std::uint16_t subst, bool none_leap = false) const {
    R s[8];
    if (none_leap)
      for (int k = 0; k < 8; ++k) s[k] = R(v[k]);
    else
      for (int k = 0; k < 8; ++k) s[k] = R((v[k] & kLeapBitHD) ? subst : v[k]);
    R c00 = s[0] + fu * (s[1] - s[0]), c10 = s[2] + fu * (s[3] - s[2]);
    R c01 = s[4] + fu * (s[5] - s[4]), c11 = s[6] + fu * (s[7] - s[6]);
    R c0 = c00 + fv * (c10 - c00), c1 = c01 + fv * (c11 - c01);
    return c0 + fw * (c1 - c0);
  }
};

template <class R>
HPV_HD_HOT LeapStencil<R> read_stencil(const LeapView<R>& vol, Vec3<R> p) {
  Vec3<R> u = vol.index_of(p);
  u.x = hclamp(u.x, R(0), R(vol.nx - 1));
  u.y = hclamp(u.y, R(0), R(vol.ny - 1));
  u.z = hclamp(u.z, R(0), R(vol.nz - 1));
  LeapStencil<R> s;
  s.i0 = int(u.x), s.j0 = int(u.y), s.k0 = int(u.z);
  s.i1 = hmin(s.i0 + 1, vol.nx - 1), s.j1 = hmin(s.j0 + 1, vol.ny - 1), s.k1 = hmin(s.k0 + 1, vol.nz - 1);
  s.fu = u.x - R(s.i0);
  s.fv = u.y - R(s.j0);
  s.fw = u.z - R(s.k0);
  s.v[0] = vol.voxel(s.i0, s.j0, s.k0);
  s.v[1] = vol.voxel(s.i1, s.j0, s.k0);
  s.v[2] = vol.voxel(s.i0, s.j1, s.k0);
  s.v[3] = vol.voxel(s.i1, s.j1, s.k0);
  s.v[4] = vol.voxel(s.i0, s.j0, s.k1);
  s.v[5] = vol.voxel(s.i1, s.j0, s.k1);
  s.v[6] = vol.voxel(s.i0, s.j1, s.k1);
  s.v[7] = vol.voxel(s.i1, s.j1, s.k1);
  return s;
}

// The value of the region a run of leap voxels belongs to, for a ray that meets leap voxels
// without having seen the region's guards (it starts inside the region, or steps over the guard
// band at a step larger than the one leapgen designed the guards for): march voxel by voxel
// along the ray to the first density voxel, which is a guard of that region.
template <class R>
HPV_HD bool find_region_value(const LeapView<R>& vol, Vec3<R> p, Vec3<R> d, R max_len, std::uint16_t* q) {
  R h = R(0.5) / hmax(hmax(vol.inv_spacing.x, vol.inv_spacing.y), vol.inv_spacing.z);
  for (R t = R(0); t <= max_len + h; t += h) {
    int i, j, k;
    vol.nearest(p + d * t, &i, &j, &k);
    std::uint16_t v = vol.voxel(i, j, k);
    if (!(v & kLeapBitHD)) {
      *q = v;
      return true;
    }
  }
  return false;
}

template <class R>
struct LeapRayStats {
  std::uint64_t leaps = 0;
  double leap_length = 0;
};

// The region value a stencil without any density voxel (all eight are leap voxels) stands
// for, when no earlier leap stencil of this ray gave one: the previous sample's stencil, if
// it was uniform (the ray just passed the region's guards), else a march to the next guard.
template <class R>
HPV_HD std::uint16_t region_value_without_guards(const LeapView<R>& vol, const RayMarch<R>& m, std::int64_t i,
                                                 Vec3<R> pos, Vec3<R> d) {
  if (i > 0) {
    LeapStencil<R> prev = read_stencil(vol, m.midpoint(i - 1, m.seg_length(i - 1)));
    if (prev.uniform()) return prev.v[0];
  }
  std::uint16_t g;
  if (!find_region_value(vol, pos, d, m.t1 - m.seg_start(i), &g)) g = 0;
  return g;
}

// The ray loop. Its common case, a stencil without leap voxels, costs one OR of the eight
// voxels over a plain trilinear sample: everything the leap logic needs (the region's value,
// the nearest voxel) is computed only where a stencil holds leap voxels. Nearest-neighbour mode
// (Sec. 4.1.2) needs no state of its own: the nearest voxel is one of the stencil's eight, so a
// leap voxel there implies a stencil with leap voxels, and the guards the ray passed are
// looked up again only in the rare case that the stencil holds no guard itself.
template <class R, class TF>
HPV_HD Vec4<R> integrate_ray_leap(const LeapView<R>& vol, const TF& tf, Vec3<R> o, Vec3<R> d, const RayParams& p,
                                  RayStats* stats, LeapRayStats<R>* lstats) {
  RayMarch<R> m;
  if (m.begin(o, d, p)) {
    bool have_region = false;  // region_q is the value of the leap region the ray is in
    std::uint16_t region_q = 0;
    auto tf_of = [&](R q) { return q * vol.tf_scale + vol.tf_offset; };
    std::int64_t i = 0;
    while (i < m.n) {
      R seg = m.seg_length(i);
      if (!(seg > R(0))) break;
      Vec3<R> pos = m.midpoint(i, seg);
      LeapStencil<R> st = read_stencil(vol, pos);
      ++m.taken;
      const bool leap_in_stencil = st.has_leap();
      if (!leap_in_stencil) {
        have_region = false;  // trilinear outside the region
      } else {
        std::uint16_t g;
        if (st.some_density(&g))
          region_q = g;  // the stencil's guards carry the region's value
        else if (!have_region)
          region_q = region_value_without_guards(vol, m, i, pos, d);
        have_region = true;
        // The nearest voxel decides: a leap voxel gives a leap from the segment start, its leap
        // value minus how far the start is from the voxel centre, rounded down to whole steps
        // to stay on the lattice.
        int ni, nj, nk;
        const std::uint16_t near = st.nearest(&ni, &nj, &nk);
        if (near & kLeapBitHD) {
          Vec3<R> start = o + d * m.seg_start(i);
          R safe = R(near & 0x7fff) * vol.leap_unit - length(start - vol.centre_of(ni, nj, nk));
          std::int64_t k = std::int64_t(hfloor(safe / m.step));
          if (k > m.n - i) k = m.n - i;
          if (k >= 1) {
            R len = hmin(R(k) * m.step, m.t1 - m.seg_start(i));
            // A constant value: constant colour and opacity, and a zero gradient (unshaded).
            m.composite(tf.lookup(tf_of(R(region_q))), len, p, [] { return Vec3<R>(R(0), R(0), R(0)); });
            if (lstats) {
              ++lstats->leaps;
              lstats->leap_length += double(len);
            }
            i += k;
            if (m.terminated()) break;
            continue;
          }
        }
      }
      const std::uint16_t subst = region_q;
      const R x = tf_of(st.value(subst, !leap_in_stencil));
      m.composite(tf.lookup(x), seg, p, [&] {
        // Central differences on the substituted trilinear field. A neighbour stencil holding
        // leap voxels holds its region's guards too (the guard layer is at least one voxel
        // thick), except an all-leap one, which only a stencil of the same region can neighbour.
        R hx = R(1) / vol.inv_spacing.x, hy = R(1) / vol.inv_spacing.y, hz = R(1) / vol.inv_spacing.z;
        auto val = [&](Vec3<R> q) {
          LeapStencil<R> n = read_stencil(vol, q);
          if (!n.has_leap()) return n.value(0, true);
          std::uint16_t g;
          return n.value(n.some_density(&g) ? g : subst);
        };
        R gx = val(Vec3<R>(pos.x + hx, pos.y, pos.z)) - val(Vec3<R>(pos.x - hx, pos.y, pos.z));
        R gy = val(Vec3<R>(pos.x, pos.y + hy, pos.z)) - val(Vec3<R>(pos.x, pos.y - hy, pos.z));
        R gz = val(Vec3<R>(pos.x, pos.y, pos.z + hz)) - val(Vec3<R>(pos.x, pos.y, pos.z - hz));
        R s = vol.tf_scale * R(0.5);
        return Vec3<R>(gx * s * vol.inv_spacing.x, gy * s * vol.inv_spacing.y, gz * s * vol.inv_spacing.z);
      });
      ++i;
      if (m.terminated()) break;
    }
  }
  return m.finish(p, stats);
}

}  // namespace hpv
