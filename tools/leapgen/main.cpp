// leapgen: builds the integrated leap volume of thesis Sec. 4.1 (README "leapgen").
//   leapgen INPUT -o OUT.h5 [--guard G] [--range R] [--leap-method edt|centers]
//           [--center-probability P] [--center-radius Q] [--seed N] [--no-guard-box-faces] [--threads N]
//           [--stats FILE.json] [-q] [reader options]
// Reads any volume load_volume reads, quantizes it to 15 bits, segments it into homogeneous
// regions, computes leap values (exact EDT, or the thesis's centre approximation) and writes an
// "hpvkit.leapvolume/1" HDF5 artifact (lib/leap/leap_volume.h).
#include <chrono>
#include <cstdio>
#include <string>

#include "common/cli.h"
#include "common/volume_options.h"
#include "core/error.h"
#include "core/version.h"
#include "io/atomic_file.h"
#include "io/volume_io.h"
#include "leap/leap_volume.h"
#include "core/timing.h"

namespace {

using hpv::InputError;
using Clock = std::chrono::steady_clock;

struct Args {
  std::string input, output, stats_path;
  std::string method = "edt";
  hpv::LeapParams leap;
  hpv::ReaderOptions reader;
  bool quiet = false;
};


using hpv::seconds_since;

int run(int argc, char** argv) {
  Args a;
  CLI::App app{"leapgen: build an integrated leap volume (density + space-leaping distances, hpvkit.leapvolume/1)"};
  app.add_option("input", a.input, "volume file, or synthetic:NAME?k=v")->required();
  app.add_option("-o,--output", a.output, "output leap volume (.h5 or .hdf5)")->required();
  app.add_option("--guard", a.leap.guard, "guard thickness G in voxels, 1..64 (default 2)");
  app.add_option("--range", a.leap.range,
                 "segmentation range R in [0, 1], a fraction of the value range (default 0: exactly constant regions)");
  app.add_option("--leap-method", a.method, "edt (exact, default) or centers (the thesis's approximation)");
  app.add_option("--center-probability", a.leap.center_probability,
                 "centers: probability P in (0, 1] that a candidate is a centre (default 0.25)");
  app.add_option("--center-radius", a.leap.center_radius,
                 "centers: group radius Q in [0, 1] relative to the centre's leap value (default 0.25)");
  app.add_flag("--guard-box-faces,!--no-guard-box-faces", a.leap.guard_box_faces,
               "keep leap voxels more than G voxels from the box faces, so rays entering the box meet guard "
               "voxels first (default; --no-guard-box-faces: leap voxels up to the faces)");
  app.add_option("--seed", a.leap.seed, "centers: seed of the choice of centres (default 1)");
  app.add_option("--threads", a.leap.threads, "CPU threads (default: all)");
  app.add_option("--stats", a.stats_path, "write counts, timings and peak memory as JSON");
  app.add_flag("-q,--quiet", a.quiet, "no progress output");
  hpv::add_reader_options(app, a.reader);
  hpv::add_version_flag(app, "leapgen");
  hpv::parse_cli(app, argc, argv);

  const auto t_start = Clock::now();
  const std::uint64_t baseline_rss = hpv::current_rss_bytes();
  // Check everything that can be checked before the (possibly long) load.
  a.leap.method = hpv::parse_leap_method(a.method);
  if (app.count("--threads") && a.leap.threads < 1)
    throw InputError("--threads: must be in [1, 4096] (got " + std::to_string(a.leap.threads) + ")");
  hpv::validate_leap_params(a.leap);
  const std::string ext = hpv::path_extension(a.output);
  if (ext != ".h5" && ext != ".hdf5")
    throw InputError(a.output + ": unsupported leap volume format '" + ext + "' (use .h5 or .hdf5)");
  a.leap.progress = !a.quiet;

  auto t0 = Clock::now();
  hpv::AnyVolume vol = hpv::load_volume(a.input, a.reader);
  const double t_load = seconds_since(t0);
  const hpv::DType dtype = hpv::dtype_of(vol);
  const std::size_t input_bytes = hpv::stored_bytes(vol);

  hpv::LeapStats st;
  hpv::LeapVolume lv = hpv::build_leap_volume(std::move(vol), a.leap, &st);  // frees the input early

  hpv::ArtifactInfo info;
  info.format = hpv::kLeapFormat;
  info.tool = "leapgen";
  info.parameters = hpv::leap_params_json(a.leap);
  info.parameters["output"] = a.output;
  info.parameters["reader"] = hpv::reader_options_json(a.reader);
  info.inputs = {a.input};
  lv.stats["seconds"]["load"] = t_load;
  auto t1 = Clock::now();
  hpv::write_leap_volume(lv, a.output, info);
  const double t_write = seconds_since(t1);

  if (!a.stats_path.empty()) {
    nlohmann::json j = lv.stats;
    j["tool"] = "leapgen";
    j["hpvkit_version"] = hpv::version();
    j["input"] = a.input;
    j["output"] = a.output;
    j["parameters"] = info.parameters;
    j["input_volume"] = {{"dtype", hpv::dtype_name(dtype)}, {"bytes", input_bytes},
                         {"range", {lv.min_value, lv.max_value}}};
    j["seconds"]["write"] = t_write;
    j["seconds"]["total"] = seconds_since(t_start);
    j["peak_rss_bytes"] = hpv::peak_rss_bytes();
    j["baseline_rss_bytes"] = baseline_rss;
    const double n = double(lv.grid.voxel_count());
    j["peak_rss_bytes_per_voxel"] = hpv::peak_rss_bytes() / n;
    j["data_rss_bytes_per_voxel"] = (double(hpv::peak_rss_bytes()) - double(baseline_rss)) / n;
    hpv::write_json_file(a.stats_path, j);
  }
  if (!a.quiet) {
    const auto& d = lv.grid.dims;
    std::fprintf(stderr,
                 "leapgen: %s -> %s (%dx%dx%d, %llu regions, %.1f%% leap, %.1f%% guard voxels, mean leap %.2f "
                 "voxels, %.2f s)\n",
                 a.input.c_str(), a.output.c_str(), d[0], d[1], d[2], (unsigned long long)st.regions,
                 100.0 * st.leap_voxels / double(st.voxels), 100.0 * st.guard_voxels / double(st.voxels),
                 st.mean_leap_steps / hpv::kLeapStepsPerReference, seconds_since(t_start));
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return hpv::run_tool("leapgen", [&] { return run(argc, argv); });
}
