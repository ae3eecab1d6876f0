// Trilinear reconstruction of a volume, callable on host and device.
// Inside the box it interpolates with clamp-to-edge (README "Conventions"); callers clip rays
// to the box, so the "outside is empty" rule is applied by the ray-box intersection.
#pragma once
#include <cstddef>

#include "hd.h"
#include "vec.h"

namespace hpv {

// R is the arithmetic type (float for the fast path, double for --reference).
template <class T, class R>
struct VolumeView {
  const T* data = nullptr;
  int nx = 0, ny = 0, nz = 0;
  Vec3<R> origin;
  Vec3<R> inv_spacing;
  // Stored value s maps to transfer-function coordinate s * tf_scale + tf_offset.
  R tf_scale = 1, tf_offset = 0;

  HPV_HD R voxel(int i, int j, int k) const {
    return R(data[(std::size_t(k) * ny + j) * std::size_t(nx) + i]);
  }

  // Interpolated stored value at world position p.
  HPV_HD R sample(Vec3<R> p) const {
    // Continuous index with voxel centres at integers.
    R u = (p.x - origin.x) * inv_spacing.x - R(0.5);
    R v = (p.y - origin.y) * inv_spacing.y - R(0.5);
    R w = (p.z - origin.z) * inv_spacing.z - R(0.5);
    u = hclamp(u, R(0), R(nx - 1));
    v = hclamp(v, R(0), R(ny - 1));
    w = hclamp(w, R(0), R(nz - 1));
    int i0 = int(u), j0 = int(v), k0 = int(w);
    R fu = u - R(i0), fv = v - R(j0), fw = w - R(k0);
    int i1 = hmin(i0 + 1, nx - 1), j1 = hmin(j0 + 1, ny - 1), k1 = hmin(k0 + 1, nz - 1);
    R c00 = voxel(i0, j0, k0) + fu * (voxel(i1, j0, k0) - voxel(i0, j0, k0));
    R c10 = voxel(i0, j1, k0) + fu * (voxel(i1, j1, k0) - voxel(i0, j1, k0));
    R c01 = voxel(i0, j0, k1) + fu * (voxel(i1, j0, k1) - voxel(i0, j0, k1));
    R c11 = voxel(i0, j1, k1) + fu * (voxel(i1, j1, k1) - voxel(i0, j1, k1));
    R c0 = c00 + fv * (c10 - c00);
    R c1 = c01 + fv * (c11 - c01);
    return c0 + fw * (c1 - c0);
  }

  // Transfer-function coordinate (normalized over the TF domain) at p.
  HPV_HD R sample_tf(Vec3<R> p) const { return sample(p) * tf_scale + tf_offset; }

  // Central-difference gradient of the TF coordinate, in world units, with one voxel spacing
  // as the difference step along each axis.
  HPV_HD Vec3<R> gradient_tf(Vec3<R> p) const {
    R hx = R(1) / inv_spacing.x, hy = R(1) / inv_spacing.y, hz = R(1) / inv_spacing.z;
    R gx = sample(Vec3<R>(p.x + hx, p.y, p.z)) - sample(Vec3<R>(p.x - hx, p.y, p.z));
    R gy = sample(Vec3<R>(p.x, p.y + hy, p.z)) - sample(Vec3<R>(p.x, p.y - hy, p.z));
    R gz = sample(Vec3<R>(p.x, p.y, p.z + hz)) - sample(Vec3<R>(p.x, p.y, p.z - hz));
    R s = tf_scale * R(0.5);
    return Vec3<R>(gx * s * inv_spacing.x, gy * s * inv_spacing.y, gz * s * inv_spacing.z);
  }
};

}  // namespace hpv
