// Small analytic scenes built directly in tests (independent of the file readers).
#pragma once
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

}  // namespace hpv::test
