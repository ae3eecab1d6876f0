// Trilinear reconstruction of a volume, callable on host and device.
// Inside the box it interpolates with clamp-to-edge (README "Conventions"); callers clip rays
// to the box, so the "outside is empty" rule is applied by the ray-box intersection.
#pragma once
#include <cstddef>

#include "hd.h"
#include "vec.h"

namespace hpv {

// Interpolated stored value at world position p of a grid of nx x ny x nz voxels with
// view.origin and view.inv_spacing, clamp-to-edge; view.voxel(i, j, k) takes grid indices.
// Shared by VolumeView (the whole volume) and BrickView (distributed/brick_view.h, one brick
// with grid indices offset), so that a brick samples exactly what the whole volume samples.
template <class View, class R>
HPV_HD R trilinear_at(const View& view, Vec3<R> p, int nx, int ny, int nz) {
  // Continuous index with voxel centres at integers.
  R u = (p.x - view.origin.x) * view.inv_spacing.x - R(0.5);
  R v = (p.y - view.origin.y) * view.inv_spacing.y - R(0.5);
  R w = (p.z - view.origin.z) * view.inv_spacing.z - R(0.5);
  u = hclamp(u, R(0), R(nx - 1));
  v = hclamp(v, R(0), R(ny - 1));
  w = hclamp(w, R(0), R(nz - 1));
  int i0 = int(u), j0 = int(v), k0 = int(w);
  R fu = u - R(i0), fv = v - R(j0), fw = w - R(k0);
  int i1 = hmin(i0 + 1, nx - 1), j1 = hmin(j0 + 1, ny - 1), k1 = hmin(k0 + 1, nz - 1);
  R c00 = view.voxel(i0, j0, k0) + fu * (view.voxel(i1, j0, k0) - view.voxel(i0, j0, k0));
  R c10 = view.voxel(i0, j1, k0) + fu * (view.voxel(i1, j1, k0) - view.voxel(i0, j1, k0));
  R c01 = view.voxel(i0, j0, k1) + fu * (view.voxel(i1, j0, k1) - view.voxel(i0, j0, k1));
  R c11 = view.voxel(i0, j1, k1) + fu * (view.voxel(i1, j1, k1) - view.voxel(i0, j1, k1));
  R c0 = c00 + fv * (c10 - c00);
  R c1 = c01 + fv * (c11 - c01);
  return c0 + fw * (c1 - c0);
}

// Central-difference gradient of the TF coordinate, in world units, with one voxel spacing
// as the difference step along each axis.
template <class View, class R>
HPV_HD Vec3<R> central_gradient_tf(const View& view, Vec3<R> p) {
  R hx = R(1) / view.inv_spacing.x, hy = R(1) / view.inv_spacing.y, hz = R(1) / view.inv_spacing.z;
  R gx = view.sample(Vec3<R>(p.x + hx, p.y, p.z)) - view.sample(Vec3<R>(p.x - hx, p.y, p.z));
  R gy = view.sample(Vec3<R>(p.x, p.y + hy, p.z)) - view.sample(Vec3<R>(p.x, p.y - hy, p.z));
  R gz = view.sample(Vec3<R>(p.x, p.y, p.z + hz)) - view.sample(Vec3<R>(p.x, p.y, p.z - hz));
  R s = view.tf_scale * R(0.5);
  return Vec3<R>(gx * s * view.inv_spacing.x, gy * s * view.inv_spacing.y, gz * s * view.inv_spacing.z);
}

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

  HPV_HD R sample(Vec3<R> p) const { return trilinear_at(*this, p, nx, ny, nz); }
  HPV_HD R sample_tf(Vec3<R> p) const { return sample(p) * tf_scale + tf_offset; }
  HPV_HD Vec3<R> gradient_tf(Vec3<R> p) const { return central_gradient_tf(*this, p); }
};

}  // namespace hpv
