// Integrated leap volumes (thesis Sec. 4.1, [Frey and Ertl, 2009]): one 16-bit voxel array that
// holds density values and space-leaping distances side by side, so that the raycaster needs
// no second texture. leapgen builds them (lib/leap), the renderer reads them (lib/core).
//
// Each voxel is a u16; the most significant bit tells the two kinds apart:
//   density voxel (MSB 0): a 15-bit quantized value q in 0..32767; the physical value is
//                          q * quant_scale + quant_offset.
//   leap voxel    (MSB 1): kLeapBit | S, S in 0..32767: from the voxel centre c a ray may advance
//                          S * leap_unit (world units) and every point it passes has a trilinear
//                          stencil made only of voxels of c's homogeneous region.
// Guard voxels are density voxels around the leap voxels that hold the region's mean value: every
// 2x2x2 trilinear stencil that contains a leap voxel consists only of leap and guard voxels of
// one region, so the renderer can substitute the guard value for the leap voxels.
//
// Definitions (README "leapgen"; the code of each step says the same):
//  1. Quantization (quantize.h): q = round((v - min) / (max - min) * 32767), quant_scale =
//     (max - min) / 32767, quant_offset = min; a constant volume has scale 1, q = 0.
//  2. Regions (segment.h): 6-connected components of equal key, key = q for range R = 0, else
//     floor(q / (R * 32767)) (bins of width R of the value range: each region's range is < R).
//  3. Features (edt.h): voxels with a 26-neighbour (inside the box) of another region.
//     d_f(c) = exact Euclidean distance in world units from c to the nearest feature voxel centre.
//  4. Leap value S(c) = floor((d_f(c) - |spacing|) / leap_unit), clamped to [0, 32767]
//     (d_f = +inf, i.e. no feature anywhere, gives 32767); leap_unit = reference_length / 8.
//  5. Leap voxels (classify.h): no voxel of another region within Chebyshev distance G (the
//     (2G+1)^3 neighbourhood clipped to the box lies in the region; see guard_box_faces) and S * leap_unit >=
//     reference_length. Guard voxels: non-leap voxels within Chebyshev distance G of a leap
//     voxel (all in that leap voxel's region); they hold the region's rounded mean q.
#pragma once
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/volume.h"
#include "io/artifact.h"

namespace hpv {

inline constexpr const char* kLeapFormat = "hpvkit.leapvolume/1";
constexpr std::uint16_t kLeapBit = 0x8000;        // MSB: 1 = leap voxel, 0 = density voxel
constexpr std::uint16_t kLeapValueMask = 0x7FFF;  // the 15 bits below it
constexpr int kLeapQuantMax = 32767;              // largest quantized density / leap value
constexpr int kLeapStepsPerReference = 8;         // leap_unit = reference_length / 8

enum class LeapMethod {
  Edt,      // exact: separable Euclidean distance transform (Felzenszwalb & Huttenlocher)
  Centers,  // the thesis's approximation: k-d tree queries at random centres, reused nearby
};
const char* leap_method_name(LeapMethod m);
// "edt" or "centers"; InputError naming --leap-method otherwise.
LeapMethod parse_leap_method(const std::string& s);

struct LeapParams {
  // Guard thickness G in voxels (>= 1, <= 64). The default follows from the standard step
  // 0.5 l: G = ceil(2 * 0.5) + 1 = 2, so that two consecutive samples at the standard step see
  // a stencil made only of guard voxels before any stencil touches a leap voxel.
  int guard = 2;
  double range = 0;                 // segmentation range R in [0, 1], a fraction of max - min
  LeapMethod method = LeapMethod::Edt;
  double center_probability = 0.25; // centers: P in (0, 1], chance that a candidate is a centre
  double center_radius = 0.25;      // centers: Q >= 0 (at most 1), group radius = Q * S_centre
  std::uint64_t seed = 1;           // centers: the choice of centres is a hash of (seed, voxel)
  // On (the default): the outside of the box counts as another region for this test, so leap
  // voxels keep a distance > G from the faces and every region is entered through guard
  // voxels, from outside the box too. Off: the (2G+1)^3 neighbourhood of a leap voxel is clipped
  // to the box, so regions touching the box reach its faces with leap voxels, and a ray
  // entering there meets leap voxels before any guard has told it their region's value
  // (SkipLeap.ConstantBorderNeedsBoxFaceGuards: wrong colours where the border region is not
  // the minimum value). (d_f is unchanged: rays end at the box.)
  bool guard_box_faces = true;
  int threads = 0;                  // OpenMP threads; 0 = the OpenMP default
  bool progress = false;            // a progress line on stderr per stage
};

// Throws InputError naming the option (--guard, --range, --center-probability,
// --center-radius, --threads) when a parameter is out of range.
void validate_leap_params(const LeapParams& p);
// The parameters as recorded in the artifact ("guard", "range", "leap_method", ...).
nlohmann::json leap_params_json(const LeapParams& p);

struct LeapStats {
  // seconds per stage
  double seconds_quantize = 0, seconds_segment = 0, seconds_features = 0;
  double seconds_leap_values = 0;  // the exact EDT or the centers approximation
  double seconds_classify = 0, seconds_total = 0;
  int threads = 0;
  std::uint64_t voxels = 0;
  std::uint64_t regions = 0;             // 6-connected components of equal key
  std::uint64_t regions_with_leaps = 0;  // regions holding at least one leap voxel
  std::uint64_t feature_voxels = 0;      // voxels with a 26-neighbour of another region
  std::uint64_t candidate_voxels = 0;    // voxels whose (2G+1)^3 neighbourhood is one region
  std::uint64_t leap_voxels = 0, guard_voxels = 0;
  double mean_leap_steps = 0;            // over leap voxels, in units of leap_unit
  std::uint32_t max_leap_steps = 0;
  // centers only
  std::uint64_t centers = 0;             // candidates chosen as centres (exact k-d tree query)
  std::uint64_t tree_points = 0;         // feature voxels in the k-d tree
  std::uint64_t group_voxels = 0;        // candidates that got a value from a centre's group
  std::uint64_t exact_queries = 0;       // k-d tree queries in all (centres + uncovered)
  std::uint64_t peak_rss_bytes = 0;      // of the process, when the build finished
};

struct LeapVolume {
  Grid grid;                        // same geometry as the source volume
  std::vector<std::uint16_t> data;  // x fastest; see the top of this file
  double quant_scale = 1, quant_offset = 0;  // physical value = q * quant_scale + quant_offset
  double min_value = 0, max_value = 0;       // physical range of the source
  double leap_unit = 1;             // world length of one leap step = reference_length / 8
  int guard = 2;
  double range = 0;
  nlohmann::json parameters = nlohmann::json::object();  // leap_params_json of the build
  nlohmann::json stats = nlohmann::json::object();       // leap_stats_json of the build

  bool is_leap(std::size_t i) const { return (data[i] & kLeapBit) != 0; }
  // Leap length of a leap voxel in world units.
  double leap_length(std::size_t i) const { return double(data[i] & kLeapValueMask) * leap_unit; }
  // Physical value of a density voxel.
  double density(std::size_t i) const { return double(data[i]) * quant_scale + quant_offset; }
};

// Builds the integrated volume. Deterministic: the same input and parameters give the same
// bytes for any thread count. Throws InputError for bad parameters. The rvalue overload frees
// the input's samples right after quantizing (peak memory about 11 bytes per voxel instead of
// 11 + the input's own bytes).
LeapVolume build_leap_volume(const AnyVolume& v, const LeapParams& p, LeapStats* stats = nullptr);
LeapVolume build_leap_volume(AnyVolume&& v, const LeapParams& p, LeapStats* stats = nullptr);

// The statistics as JSON (counts, fractions, mean/max leap in steps, reference lengths and world
// units, seconds per stage, peak RSS).
nlohmann::json leap_stats_json(const LeapStats& s, const LeapVolume& lv);

// Writes an hpvkit.leapvolume/1 HDF5 artifact, atomically: dataset /leap (u16, [D][H][W],
// chunked, shuffle + deflate) with attributes spacing, origin, quant_scale, quant_offset,
// min_value, max_value, leap_unit, guard, range; root attributes of artifact.h (info.format is
// ignored; info.parameters defaults to lv.parameters when empty) and "stats" (lv.stats as JSON,
// with seconds.write filled in). Throws Error when writing fails.
void write_leap_volume(const LeapVolume& lv, const std::string& path, const ArtifactInfo& info);

// Reads one back. InputError("<path>: ...") if the file is not HDF5, is another artifact
// ("is a 'hpvkit.volume/1' artifact, expected 'hpvkit.leapvolume/1'"), or its dataset or
// attributes are missing or inconsistent.
LeapVolume read_leap_volume(const std::string& path);

}  // namespace hpv
