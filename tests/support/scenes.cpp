#include "support/scenes.h"

#include "core/error.h"

namespace hpv::test {

Volume<float> constant_volume(int nx, int ny, int nz, Vec3d spacing, float value) {
  Volume<float> v;
  v.grid.dims = {nx, ny, nz};
  v.grid.spacing = spacing;
  v.data.assign(std::size_t(nx) * ny * nz, value);
  finalize_volume(v, "constant_volume");
  return v;
}

Volume<float> ramp_z_volume(int nx, int ny, int nz, Vec3d spacing) {
  Volume<float> v;
  v.grid.dims = {nx, ny, nz};
  v.grid.spacing = spacing;
  v.data.resize(std::size_t(nx) * ny * nz);
  for (int k = 0; k < nz; ++k)
    for (std::size_t p = 0; p < std::size_t(nx) * ny; ++p)
      v.data[std::size_t(k) * nx * ny + p] = float((k + 0.5) / nz);
  finalize_volume(v, "ramp_z_volume");
  return v;
}

TransferFunction constant_tf(double r, double g, double b, double a) {
  TransferFunction tf;
  tf.points = {{0, r, g, b, a}, {1, r, g, b, a}};
  return tf;
}

Camera ortho_z_camera(const Grid& g, int w, int h, bool from_top) {
  Vec3d c = (g.box_min() + g.box_max()) * 0.5;
  Vec3d e = g.extent();
  Camera cam;
  cam.projection = Projection::Orthographic;
  cam.center = c;
  cam.eye = c + Vec3d(0, 0, from_top ? 2 * e.z + 1 : -(2 * e.z + 1));
  cam.up = Vec3d(0, 1, 0);
  cam.ortho_height = 0.5 * e.y;  // only the interior of the box: every ray crosses the full depth
  cam.width = w;
  cam.height = h;
  return cam;
}

}  // namespace hpv::test
