// Volumetric depth images (thesis Sec. 5.1): per pixel of a generating camera, a depth-sorted list
// of supersegments (lib/core/supersegments.h), generated while raycasting and rendered from new
// cameras (lib/vdi/vdi_march.h). CPU (OpenMP) and CUDA drivers for both; files in vdi_io.h.
#pragma once
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/supersegments.h"
#include "core/transfer_function.h"
#include "core/volume.h"
#include "render/image.h"
#include "vdi/vdi_march.h"
#include "render/render_setup.h"

namespace hpv {

struct VdiOptions {
  double gamma = 0.5;                     // sensitivity of the split criterion Gamma (>= 0)
  std::optional<int> max_supersegments;   // K >= 1: cap per list, the tail merged into the last
  bool half = false;                      // store RGBA as binary16 (depths stay float32)
  // CUDA: supersegment slots per pixel of the one-pass generation (0: automatic). Longer lists
  // are marched a second time; the VDI is the same whatever the budget (a speed/memory knob).
  int gpu_budget = 0;
};

// Throws InputError for gamma < 0 or not finite, K < 1.
void validate_vdi_options(const VdiOptions& o);
SupersegmentParams supersegment_params(const VdiOptions& o);

struct Vdi {
  Camera camera;                       // the generating camera; its width x height is the list grid
  Vec3d box_min, box_max;              // the volume's box (every supersegment lies inside)
  std::vector<std::uint64_t> offsets;  // per pixel, row-major from the top row: first supersegment
  std::vector<std::uint32_t> counts;   // per pixel: list length
  std::vector<Supersegment> segments;  // all lists, each sorted front to back
  bool half = false;                   // RGBA is stored as binary16 in the file
  nlohmann::json parameters = nlohmann::json::object();  // how it was made (recorded in the file)

  std::size_t pixels() const { return std::size_t(camera.width) * std::size_t(camera.height); }
  // A one-voxel grid spanning the box (what orbit cameras around the volume need).
  Grid box_grid() const {
    Grid g;
    g.dims = {1, 1, 1};
    g.origin = box_min;
    g.spacing = box_max - box_min;
    return g;
  }
  // Bytes of the four arrays as the file stores them (offsets u64, counts u32, depths 2 x f32,
  // RGBA 4 x f32 or 4 x binary16).
  std::size_t payload_bytes() const;
  std::size_t nonempty_lists() const;
  std::uint32_t longest_list() const;
};

// Throws InputError naming `where` unless the arrays are consistent: sizes match the camera,
// every list lies inside `segments` and the lists tile it in pixel order, depths are finite,
// increasing and disjoint within a list, colours finite and >= 0, opacities in (0, 1], box valid.
void validate_vdi(const Vdi& v, const std::string& where);

struct VdiStats {
  std::uint64_t rays = 0, samples = 0, shaded = 0;
  double seconds_setup = 0;     // TF table, views, macrocells, device upload
  double seconds_generate = 0;  // the ray loop (CUDA: the budget pass, scan, packing and re-march)
  double transparent_bricks = 0;
  double seconds_march = 0;         // CUDA: of seconds_generate, the budget pass (the raycast)
  std::uint32_t budget = 0;         // CUDA: supersegment slots per pixel of the one-pass generation
  std::uint64_t overflow_rays = 0;  // CUDA: rays whose lists outgrew the budget (marched twice)
  std::string device;
  int threads = 0;
};

// How a VDI is rendered from a new camera: marching its grid of lists per new ray
// (vdi_march.h), splatting its supersegments' frustums (vdi_splat.h), or whichever
// choose_vdi_method estimates cheaper. Both are exact and agree up to rounding.
enum class VdiMethod { March, Splat, Auto };
const char* vdi_method_name(VdiMethod m);
VdiMethod parse_vdi_method(const std::string& s);  // march | splat | auto; InputError otherwise

// What the estimate samples (vdi_method.cpp), scaled to the whole image; render --stats records
// them, so that the weights can be refitted to measured times (bench/vdi_auto_fit.py).
struct VdiCostFeatures {
  double rays = 0, cells = 0, F = 0, runs = 0, run_pixels = 0;
};
struct VdiRenderStats {
  std::string method;            // march or splat (what ran; auto resolved)
  std::uint64_t rays = 0;
  std::uint64_t steps = 0;       // march: DDA steps (cells stepped into, blocks leapt over), summed over rays
  std::uint64_t cells = 0;       // march: generating cells whose lists were searched, summed over rays
  std::uint64_t composited = 0;  // supersegment overlaps composited
  bool skipping = false;         // march: the empty-space pyramid was used (vdi_march_skips)
  std::uint64_t bin_entries = 0; // splat: (supersegment, tile) pairs binned
  std::uint64_t clip_tests = 0;  // splat: (supersegment, pixel) pairs clipped
  std::uint64_t fragments = 0;   // splat: non-empty clips
  double seconds_setup = 0;      // device upload
  double seconds_render = 0;     // splat: binning included
  double seconds_choose = 0;     // auto: the cost estimate
  double estimated_march = 0, estimated_splat = 0;  // auto: the estimates compared (seconds on the 2-core CPU)
  VdiCostFeatures estimate_features;                 // auto: what they were computed from
  std::string device;
  int threads = 0;
};

// Generates the VDI of `vol` seen from `cam` with the raycasting options `o` (step, ert, shading,
// skip none|macrocell, brick, device, threads, tile, progress; --reference is refused). The lists
// are in row-major pixel order whatever the device or thread count.
Vdi generate_vdi(const AnyVolume& vol, const TransferFunction& tf, const Camera& cam, const RenderOptions& o,
                 const VdiOptions& vo, VdiStats* stats = nullptr);
// `direct` (optional): the plain raycast image, computed by the same rays for free.
Vdi generate_vdi_cpu(const AnyVolume& vol, const TransferFunction& tf, const Camera& cam, const RenderOptions& o,
                     const VdiOptions& vo, VdiStats* stats = nullptr, Image* direct = nullptr);
// One raycast into per-pixel budgets, scan, pack, re-march of overflowing rays
// (vdi_gen_kernel.cu). Throws when there is no GPU.
Vdi generate_vdi_gpu(const AnyVolume& vol, const TransferFunction& tf, const Camera& cam, const RenderOptions& o,
                     const VdiOptions& vo, VdiStats* stats = nullptr);

// Renders the VDI from `cam` (o: device, threads, tile, progress, ert, background) by `method`.
Image render_vdi(const Vdi& v, const Camera& cam, const RenderOptions& o, VdiRenderStats* stats = nullptr,
                 VdiMethod method = VdiMethod::March);
// The march (vdi_march.h).
Image render_vdi_cpu(const Vdi& v, const Camera& cam, const RenderOptions& o, VdiRenderStats* stats = nullptr);
Image render_vdi_gpu(const Vdi& v, const Camera& cam, const RenderOptions& o, VdiRenderStats* stats = nullptr);
// Frustum splatting (vdi_splat.h): supersegments binned to o.tile x o.tile tiles of the new
// view, fragments generated, sorted and composited per tile.
Image render_vdi_splat_cpu(const Vdi& v, const Camera& cam, const RenderOptions& o, VdiRenderStats* stats = nullptr);
// The CPU splat keeps footprint columns in 16 bits: wider images are refused (and auto marches).
constexpr int kMaxCpuSplatWidth = 32767;
Image render_vdi_splat_gpu(const Vdi& v, const Camera& cam, const RenderOptions& o, VdiRenderStats* stats = nullptr);

// The auto method's cost estimate from samples (vdi_method.cpp): generating cells crossed by a
// grid of new rays and pixels covered by a sample of footprints, scaled to the whole image and
// weighted by the CPU's costs per unit, fitted to measurements. render_vdi's auto uses it on the
// CPU; on the GPU it takes the march, which was faster everywhere measured.
struct VdiCostEstimate {
  VdiCostFeatures features;
  double march = 0, splat = 0;  // estimated seconds (the benchmark machine's)
  VdiMethod pick() const { return splat < march ? VdiMethod::Splat : VdiMethod::March; }
};
VdiCostEstimate estimate_vdi_cost(const Vdi& v, const Camera& cam);

// Checks shared by the drivers; returns the options with defaults applied.
RenderOptions begin_vdi_generation(const TransferFunction& tf, const Camera& cam, const RenderOptions& o,
                                   const VdiOptions& vo);
// Checks shared by the rendering drivers, and the RayParams they pass to march_vdi_ray (the
// VDI's box, o.ert, o.background).
void begin_vdi_render(const Vdi& v, const Camera& cam, const RenderOptions& o);
RayParams vdi_ray_params(const Vdi& v, const RenderOptions& o);
// Per supersegment its extinction (supersegment_extinction in vdi_march.h), what the renderers
// composite with.
std::vector<float> vdi_extinction(const Vdi& v);
// The march's per-pixel heads (VdiCellHead in vdi_march.h): each list's first index and count,
// its smallest front and largest back depth. Refuses a VDI of 2^32 supersegments or more, which
// the heads' 32-bit first index cannot address.
std::vector<VdiCellHead> vdi_cell_heads(const Vdi& v);
// The march's skipping pyramid (VdiSkip in vdi_march.h): level 0 per generating pixel, each
// further level the ranges of 8x8 blocks of the one below (partial blocks at the right and
// bottom edges); 64 depth bins from the VDI's first front to its last back depth. skip_view
// points into it (host memory).
struct VdiSkipPyramid {
  std::vector<VdiDepthRange> level[kVdiSkipLevels];
  int blocks_x[kVdiSkipLevels] = {};
  int blocks_y[kVdiSkipLevels] = {};
  double bin_origin = 0, bin_scale = 0;  // VdiSkip's depth bins
};
VdiSkipPyramid vdi_skip_pyramid(const Vdi& v);
VdiSkip skip_view(const VdiSkipPyramid& p);
// Whether the march uses the pyramid (the image is the same either way; tests VdiSkip.*). On
// the CPU by default; on the GPU not: there, with the list heads, it makes the march 1.02-1.23x
// slower at 10-90 degrees on three of the four benchmark volumes and pays only on Shepp-Logan
// 1024^3 (1.1x at 45-90; bench/gpu_vdi_splat.sh, H100, same run): its block tests diverge
// across a warp, where the CPU's scalar loop pays only for the loads. HPV_VDI_MARCH_SKIP=on|off
// overrides both, for the benchmarks' same-run baselines and the tests.
bool vdi_march_skips(bool gpu);
// Exclusive prefix sum of the counts.
std::vector<std::uint64_t> offsets_from_counts(const std::vector<std::uint32_t>& counts);
// The VDI's parameters as recorded in the file.
nlohmann::json vdi_parameters_json(const TransferFunction& tf, const RenderOptions& o, const VdiOptions& vo);

}  // namespace hpv
