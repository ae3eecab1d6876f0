// Volume rendering entry point: validates, picks the device, runs the CPU or CUDA driver.
#pragma once
#include <string>

#include "core/camera.h"
#include "core/transfer_function.h"
#include "core/volume.h"
#include "render/image.h"
#include "render/render_setup.h"

namespace hpv {

struct RenderStats {
  std::uint64_t rays = 0, samples = 0, shaded = 0;
  double seconds_setup = 0;    // TF table, views, device upload
  double seconds_render = 0;   // the ray loop / kernel
  std::string device;          // "cpu (N threads)" or the GPU's name
  int threads = 0;
  std::uint64_t leaps = 0;          // --skip leap: leaps taken and their total length (world)
  double leap_length = 0;
  double transparent_bricks = 0;    // --skip macrocell: fraction of bricks skipped
  std::string skip = "none";
  double samples_per_second() const { return seconds_render > 0 ? samples / seconds_render : 0; }
};

// Renders with the device that o.device selects (auto: CUDA when a GPU is present).
Image render_volume(const AnyVolume& vol, const TransferFunction& tf, const Camera& cam,
                    const RenderOptions& o, RenderStats* stats = nullptr);

// The OpenMP driver.
Image render_cpu(const AnyVolume& vol, const TransferFunction& tf, const Camera& cam,
                 const RenderOptions& o, RenderStats* stats = nullptr);

// The integrated leap volume (leapgen's output) with --skip leap.
struct LeapVolume;
// True if any voxel of the leap volume is a leap voxel.
bool has_leap_voxels(const LeapVolume& lv);
// The fraction of the voxels that are leap voxels.
double leap_voxel_fraction(const LeapVolume& lv);
// The 15-bit densities of a leap volume as a plain volume (physical values as the leap volume's),
// every leap voxel given its region's value: the value of the guards around it, which the leap
// integrator substitutes for it too.
Volume<std::uint16_t> density_volume(const LeapVolume& lv);
// The least leap-voxel fraction at which render_leap (LeapPolicy::Auto) uses the leap integrator
// on the CPU or the GPU; below it, the decoded volume is rendered on the plain path.
double leap_min_fraction(bool gpu);
Image render_leap(const LeapVolume& vol, const TransferFunction& tf, const Camera& cam, const RenderOptions& o,
                  RenderStats* stats = nullptr);
Image render_leap_cpu(const LeapVolume& vol, const TransferFunction& tf, const Camera& cam,
                      const RenderOptions& o, RenderStats* stats = nullptr);
Image render_leap_gpu(const LeapVolume& vol, const TransferFunction& tf, const Camera& cam,
                      const RenderOptions& o, RenderStats* stats = nullptr);

// The CUDA driver; throws hpv::Error when the build or the machine has no GPU.
Image render_gpu(const AnyVolume& vol, const TransferFunction& tf, const Camera& cam,
                 const RenderOptions& o, RenderStats* stats = nullptr);

// True when this build has CUDA and a device is present; `why` says which GPU or why not.
bool gpu_available(std::string* why = nullptr);

}  // namespace hpv
