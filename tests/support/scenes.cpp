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

std::vector<Camera> comparison_cameras(const Grid& g, int w, int h, bool with_inside) {
  std::vector<Camera> cams;
  for (auto ae : {std::pair{30.0, 20.0}, {0.0, 0.0}, {90.0, 0.0}, {45.0, 89.9}, {-60.0, 70.0}, {135.0, -25.0}})
    cams.push_back(orbit_camera(g.box_min(), g.box_max(), ae.first, ae.second, 0, w, h));
  Camera c;
  c.projection = Projection::Orthographic;
  c.center = (g.box_min() + g.box_max()) * 0.5;
  c.eye = c.center + Vec3d(4 * g.extent().x, 0, 0);
  c.up = Vec3d(0, 0, 1);
  c.ortho_height = g.extent().z;
  c.width = w;
  c.height = h;
  cams.push_back(c);
  if (with_inside) {  // the rays start inside a region, before any guard
    Camera in;
    in.eye = (g.box_min() + g.box_max()) * 0.5 + Vec3d(0.01, 0.02, 0.03) * g.extent().x;
    in.center = in.eye + Vec3d(0.3, 1, 0.2);
    in.fovy_deg = 60;
    in.width = w;
    in.height = h;
    cams.push_back(in);
  }
  return cams;
}

}  // namespace hpv::test
