// VDI options, consistency checks and the generation's device dispatch (rendering's:
// vdi_method.cpp).
#include "vdi/vdi.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <string>

#include "core/error.h"
#include "render/render.h"
#include "vdi/vdi_march.h"

namespace hpv {

void validate_vdi_options(const VdiOptions& o) {
  require(std::isfinite(o.gamma) && o.gamma >= 0, "--gamma",
          "must be a finite number >= 0 (got " + std::to_string(o.gamma) + ")");
  if (o.max_supersegments)
    require(*o.max_supersegments >= 1, "--max-supersegments",
            "must be >= 1 (got " + std::to_string(*o.max_supersegments) + ")");
  require(o.gpu_budget >= 0 && o.gpu_budget <= 4096, "--gpu-budget",
          "must be 0 (automatic) .. 4096 supersegments per pixel (got " + std::to_string(o.gpu_budget) + ")");
}

SupersegmentParams supersegment_params(const VdiOptions& o) {
  SupersegmentParams p;
  p.gamma = o.gamma;
  p.max_count = o.max_supersegments.value_or(0);
  return p;
}

std::size_t Vdi::payload_bytes() const {
  const std::size_t per_seg = 2 * sizeof(float) + 4 * (half ? 2 : sizeof(float));
  return pixels() * (sizeof(std::uint64_t) + sizeof(std::uint32_t)) + segments.size() * per_seg;
}

std::size_t Vdi::nonempty_lists() const {
  std::size_t n = 0;
  for (std::uint32_t c : counts) n += c > 0;
  return n;
}

std::uint32_t Vdi::longest_list() const {
  std::uint32_t m = 0;
  for (std::uint32_t c : counts) m = std::max(m, c);
  return m;
}

namespace {

bool finite3(const Vec3d& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

// Why supersegment x (k-th of its list, after a back depth of prev_back) is invalid; nullptr if
// it is fine. (Messages are built only on failure: VDIs hold millions of supersegments.)
const char* supersegment_problem(const Supersegment& x, float prev_back) {
  if (!(std::isfinite(x.t_front) && std::isfinite(x.t_back) && x.t_front <= x.t_back))
    return "depths must be finite with front <= back";
  if (!(x.t_front >= prev_back)) return "overlaps or precedes the previous one (lists must be sorted)";
  if (!(std::isfinite(x.r) && std::isfinite(x.g) && std::isfinite(x.b) && x.r >= 0 && x.g >= 0 && x.b >= 0))
    return "colour must be finite and >= 0";
  if (!(x.a > 0 && x.a <= 1)) return "opacity must lie in (0, 1]";
  return nullptr;
}

// One list: finite, increasing, disjoint depths; finite colour >= 0; opacity in (0, 1].
void check_list(const Supersegment* s, std::uint32_t n, std::size_t pixel, const std::string& where) {
  float prev_back = -HUGE_VALF;
  for (std::uint32_t k = 0; k < n; ++k) {
    if (const char* why = supersegment_problem(s[k], prev_back))
      throw InputError(where + ": pixel " + std::to_string(pixel) + ", supersegment " + std::to_string(k) + ": " + why);
    prev_back = s[k].t_back;
  }
}

}  // namespace

void validate_vdi(const Vdi& v, const std::string& where) {
  v.camera.validate(where + ": camera");
  require(finite3(v.box_min) && finite3(v.box_max) && v.box_min.x < v.box_max.x && v.box_min.y < v.box_max.y &&
              v.box_min.z < v.box_max.z,
          where, "the volume box must be finite with min < max");
  const std::size_t n = v.pixels();
  require(v.offsets.size() == n && v.counts.size() == n, where,
          "offsets and counts must hold one entry per pixel (" + std::to_string(n) + ")");
  std::uint64_t next = 0;
  for (std::size_t p = 0; p < n; ++p) {
    if (v.offsets[p] != next)
      throw InputError(where + ": pixel " + std::to_string(p) + ": offset " + std::to_string(v.offsets[p]) +
                       " does not follow the previous list (expected " + std::to_string(next) + ")");
    next += v.counts[p];
    if (next > v.segments.size())
      throw InputError(where + ": pixel " + std::to_string(p) + ": list runs past the " +
                       std::to_string(v.segments.size()) + " supersegments");
  }
  require(next == v.segments.size(), where,
          "the lists hold " + std::to_string(next) + " supersegments, the file " + std::to_string(v.segments.size()));
  for (std::size_t p = 0; p < n; ++p) check_list(v.segments.data() + v.offsets[p], v.counts[p], p, where);
}

RenderOptions begin_vdi_generation(const TransferFunction& tf, const Camera& cam, const RenderOptions& o,
                                   const VdiOptions& vo) {
  validate_render_options(o);
  validate_vdi_options(vo);
  cam.validate("camera");
  tf.validate("transfer function");
  require(!o.reference, "--reference", "does not apply to VDI generation");
  require(o.skip != Skip::Leap, "--skip", "VDI generation supports none or macrocell");
  return effective_options(o);
}

std::vector<float> vdi_extinction(const Vdi& v) {
  std::vector<float> sigma(v.segments.size());
  const std::int64_t n = std::int64_t(sigma.size());
#pragma omp parallel for schedule(static)
  for (std::int64_t i = 0; i < n; ++i) sigma[std::size_t(i)] = supersegment_extinction(v.segments[std::size_t(i)]);
  return sigma;
}

namespace {

constexpr VdiDepthRange kEmptyRange{HUGE_VALF, -HUGE_VALF, 0};

VdiDepthRange merge(VdiDepthRange a, VdiDepthRange b) {
  return {std::min(a.front, b.front), std::max(a.back, b.back), a.bins | b.bins};
}

// The bins' origin and scale: 64 bins from the VDI's smallest front to its largest back depth.
void set_bins(const Vdi& v, VdiSkip* sk) {
  float lo = HUGE_VALF, hi = -HUGE_VALF;
  for (const Supersegment& s : v.segments) {
    lo = std::min(lo, s.t_front);
    hi = std::max(hi, s.t_back);
  }
  sk->bin_origin = lo <= hi ? double(lo) : 0.0;
  sk->bin_scale = lo < hi ? 64.0 / (double(hi) - double(lo)) : 0.0;
}

// Level 0: each list's smallest front and largest back depth, and its supersegments' bins.
std::vector<VdiDepthRange> pixel_ranges(const Vdi& v, const VdiSkip& sk) {
  std::vector<VdiDepthRange> r(v.pixels(), kEmptyRange);
  const std::int64_t n = std::int64_t(r.size());
#pragma omp parallel for schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    const Supersegment* list = v.segments.data() + v.offsets[std::size_t(i)];
    for (std::uint32_t k = 0; k < v.counts[std::size_t(i)]; ++k)
      r[std::size_t(i)] = merge(r[std::size_t(i)], VdiDepthRange{list[k].t_front, list[k].t_back,
                                                                 sk.bins_between(list[k].t_front, list[k].t_back)});
  }
  return r;
}

// The ranges of the 8x8 blocks of a w x h grid of ranges.
std::vector<VdiDepthRange> coarser(const std::vector<VdiDepthRange>& fine, int w, int h, int cw, int ch) {
  const int b = 1 << kVdiBlockShift;
  std::vector<VdiDepthRange> r(std::size_t(cw) * std::size_t(ch), kEmptyRange);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      VdiDepthRange& c = r[std::size_t(y / b) * std::size_t(cw) + std::size_t(x / b)];
      c = merge(c, fine[std::size_t(y) * std::size_t(w) + std::size_t(x)]);
    }
  return r;
}

}  // namespace

std::vector<VdiCellHead> vdi_cell_heads(const Vdi& v) {
  require(v.segments.size() < (std::size_t(1) << 32), "VDI",
          std::to_string(v.segments.size()) + " supersegments; the march addresses fewer than 2^32 (--vdi-method splat)");
  std::vector<VdiCellHead> h(v.pixels());
  const std::int64_t n = std::int64_t(h.size());
#pragma omp parallel for schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    VdiCellHead& c = h[std::size_t(i)];
    c.first = std::uint32_t(v.offsets[std::size_t(i)]);
    c.count = v.counts[std::size_t(i)];
    const Supersegment* list = v.segments.data() + v.offsets[std::size_t(i)];
    for (std::uint32_t k = 0; k < c.count; ++k) {
      c.front = std::min(c.front, list[k].t_front);
      c.back = std::max(c.back, list[k].t_back);
    }
  }
  return h;
}

VdiSkipPyramid vdi_skip_pyramid(const Vdi& v) {
  VdiSkipPyramid p;
  VdiSkip bins;
  set_bins(v, &bins);
  p.bin_origin = bins.bin_origin;
  p.bin_scale = bins.bin_scale;
  p.blocks_x[0] = v.camera.width;
  p.blocks_y[0] = v.camera.height;
  p.level[0] = pixel_ranges(v, bins);
  const int b = 1 << kVdiBlockShift;
  for (int l = 1; l < kVdiSkipLevels; ++l) {
    p.blocks_x[l] = (p.blocks_x[l - 1] + b - 1) / b;
    p.blocks_y[l] = (p.blocks_y[l - 1] + b - 1) / b;
    p.level[l] = coarser(p.level[l - 1], p.blocks_x[l - 1], p.blocks_y[l - 1], p.blocks_x[l], p.blocks_y[l]);
  }
  return p;
}

VdiSkip skip_view(const VdiSkipPyramid& p) {
  VdiSkip s;
  s.bin_origin = p.bin_origin;
  s.bin_scale = p.bin_scale;
  for (int l = 0; l < kVdiSkipLevels; ++l) {
    s.range[l] = p.level[l].data();
    s.blocks_x[l] = p.blocks_x[l];
  }
  return s;
}

bool vdi_march_skips(bool gpu) {
  const char* e = std::getenv("HPV_VDI_MARCH_SKIP");
  if (e && std::string(e) == "off") return false;
  if (e && std::string(e) == "on") return true;
  return !gpu;
}

std::vector<std::uint64_t> offsets_from_counts(const std::vector<std::uint32_t>& counts) {
  std::vector<std::uint64_t> off(counts.size());
  std::uint64_t sum = 0;
  for (std::size_t i = 0; i < counts.size(); ++i) {
    off[i] = sum;
    sum += counts[i];
  }
  return off;
}

nlohmann::json vdi_parameters_json(const TransferFunction& tf, const RenderOptions& o, const VdiOptions& vo) {
  nlohmann::json j = {{"gamma", vo.gamma},
                      {"max_supersegments", vo.max_supersegments ? nlohmann::json(*vo.max_supersegments) : nlohmann::json()},
                      {"half", vo.half},
                      {"step", o.step},
                      {"ert", o.ert},
                      {"shading", o.shading},
                      {"skip", skip_name(o.skip)},
                      {"brick", o.brick},
                      {"background", {o.background.x, o.background.y, o.background.z}},
                      {"transfer_function", nlohmann::json::parse(transfer_function_to_json(tf))}};
  return j;
}

Vdi generate_vdi(const AnyVolume& vol, const TransferFunction& tf, const Camera& cam, const RenderOptions& o,
                 const VdiOptions& vo, VdiStats* stats) {
  if (o.device == Device::Cuda || (o.device == Device::Auto && gpu_available()))
    return generate_vdi_gpu(vol, tf, cam, o, vo, stats);
  return generate_vdi_cpu(vol, tf, cam, o, vo, stats);
}

}  // namespace hpv
