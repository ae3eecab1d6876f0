// Small analytic scenes built directly in tests (independent of the file readers).
#pragma once
#include <vector>

#include "core/camera.h"
#include "core/transfer_function.h"
#include "core/volume.h"

namespace hpv::test {

// Every voxel holds `value`.
Volume<float> constant_volume(int nx, int ny, int nz, Vec3d spacing, float value);
// Voxel value = z of the voxel centre / box depth (a linear ramp along z), f32.
Volume<float> ramp_z_volume(int nx, int ny, int nz, Vec3d spacing);
// Same colour and alpha everywhere.
TransferFunction constant_tf(double r, double g, double b, double a);
// Orthographic camera looking along -z (from above) or +z, covering the whole box.
Camera ortho_z_camera(const Grid& g, int w, int h, bool from_top);

// Cameras for comparing skipping against plain raycasting: orbits at several azimuths and
// elevations (near the pole too), an orthographic view exactly along x that grazes axis-aligned
// faces of the box, bricks and regions, and (with_inside) one inside the volume.
std::vector<Camera> comparison_cameras(const Grid& g, int w, int h, bool with_inside);

}  // namespace hpv::test
