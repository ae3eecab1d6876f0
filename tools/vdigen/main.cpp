// vdigen: generates a volumetric depth image (thesis Sec. 5.1; README "vdigen").
//   vdigen VOLUME -o view.vdi.h5 (--camera CAM.json | --orbit AZ,EL[,DIST]) [--size WxH]
//          [--tf TF.json | --tf-preset NAME] [--gamma G] [--max-supersegments K] [--half]
//          [--step S] [--ert T] [--shading on|off] [--device auto|cpu|cuda] [--skip none|macrocell]
//          [--brick B] [--threads N] [--stats FILE.json] [-q] [reader options]
// Raycasts the volume from the camera, partitions every ray into supersegments and writes an
// "hpvkit.vdi/1" HDF5 artifact (lib/vdi/vdi_io.h) that `render --vdi` renders from new views.
#include <sys/stat.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "common/camera_options.h"
#include "common/cli.h"
#include "common/memory.h"
#include "common/volume_options.h"
#include "core/camera.h"
#include "core/error.h"
#include "core/transfer_function.h"
#include "core/version.h"
#include "io/atomic_file.h"
#include "io/volume_io.h"
#include "vdi/vdi.h"
#include "vdi/vdi_io.h"
#include "core/timing.h"

namespace {

using hpv::InputError;
using Clock = std::chrono::steady_clock;

struct Args {
  std::string input, output, stats_path;
  std::string tf_path, tf_preset;
  hpv::CameraOptions camera;
  std::string shading = "off", device = "auto", skip = "none";
  int max_supersegments = 0;
  hpv::VdiOptions vdi;
  hpv::RenderOptions opts;
  hpv::ReaderOptions reader;
  bool quiet = false;
};

using hpv::seconds_since;

hpv::TransferFunction pick_tf(const Args& a) {
  if (!a.tf_path.empty() && !a.tf_preset.empty()) throw InputError("--tf and --tf-preset exclude each other");
  if (!a.tf_path.empty()) return hpv::load_transfer_function(a.tf_path);
  return hpv::transfer_function_preset(a.tf_preset.empty() ? "default" : a.tf_preset);
}


std::uint64_t file_size(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 ? std::uint64_t(st.st_size) : 0;
}

int run(int argc, char** argv) {
  Args a;
  CLI::App app{"vdigen: generate a volumetric depth image (supersegment lists, hpvkit.vdi/1)"};
  app.add_option("volume", a.input, "volume file, or synthetic:NAME?k=v")->required();
  app.add_option("-o,--output", a.output, "output VDI (.vdi.h5, .h5 or .hdf5)")->required();
  app.add_option("--camera", a.camera.camera_path, "generating camera JSON");
  app.add_option("--orbit", a.camera.orbit, "AZ,EL[,DIST]: generating orbit camera (degrees, radii)");
  app.add_option("--size", a.camera.size, "image size WxH (default 512x512 or the camera's)");
  app.add_option("--tf", a.tf_path, "transfer function JSON (hpvkit or ParaView preset)");
  app.add_option("--tf-preset", a.tf_preset, "named transfer function (default: default)")
      ->check(CLI::IsMember(hpv::transfer_function_preset_names()));
  app.add_option("--gamma", a.vdi.gamma, "split sensitivity gamma >= 0 (default 0.5; smaller: more supersegments)");
  app.add_option("--max-supersegments", a.max_supersegments,
                 "at most K >= 1 supersegments per pixel; the tail merges into the last (default: no cap)");
  app.add_option("--gpu-budget", a.vdi.gpu_budget,
                 "CUDA: supersegment slots per pixel of the one-pass generation (default 0: automatic, 64 within "
                 "2 GiB); longer lists are marched twice, the VDI is the same");
  app.add_flag("--half", a.vdi.half, "store RGBA as IEEE binary16 (depths stay float32)");
  app.add_option("--step", a.opts.step, "step length in reference lengths l = min spacing (default 0.5)");
  app.add_option("--ert", a.opts.ert, "early ray termination opacity, 1 = off (default 0.99)");
  app.add_option("--shading", a.shading, "Blinn-Phong shading")->check(CLI::IsMember({"on", "off"}));
  app.add_option("--device", a.device, "auto, cpu or cuda")->check(CLI::IsMember({"auto", "cpu", "cuda"}));
  app.add_option("--skip", a.skip, "empty-space skipping: none or macrocell")->check(CLI::IsMember({"none", "macrocell"}));
  app.add_option("--brick", a.opts.brick, "macrocell edge in voxels (default 8)")->check(CLI::Range(1, 256));
  app.add_option("--threads", a.opts.threads, "CPU threads (default: all)")->check(CLI::Range(1, 4096));
  app.add_option("--stats", a.stats_path, "write counts, sizes, timings and peak memory as JSON");
  app.add_flag("-q,--quiet", a.quiet, "no progress output");
  hpv::add_reader_options(app, a.reader);
  hpv::add_version_flag(app, "vdigen");
  hpv::parse_cli(app, argc, argv);

  const auto t_start = Clock::now();
  const std::uint64_t baseline_rss = hpv::current_rss_bytes();
  // Everything that can be checked before the (possibly long) load.
  if (app.count("--max-supersegments")) a.vdi.max_supersegments = a.max_supersegments;
  hpv::validate_vdi_options(a.vdi);
  a.opts.shading = a.shading == "on";
  a.opts.device = hpv::parse_device(a.device);
  a.opts.skip = hpv::parse_skip(a.skip);
  a.opts.progress = !a.quiet;
  hpv::validate_render_options(a.opts);
  if (a.camera.camera_path.empty() && a.camera.orbit.empty()) throw InputError("a generating camera is needed: --camera or --orbit");
  const std::string ext = hpv::path_extension(a.output);
  if (ext != ".vdi.h5" && ext != ".h5" && ext != ".hdf5")
    throw InputError(a.output + ": unsupported VDI format '" + ext + "' (use .vdi.h5, .h5 or .hdf5)");
  const hpv::TransferFunction tf = pick_tf(a);

  auto t0 = Clock::now();
  const hpv::AnyVolume vol = hpv::load_volume(a.input, a.reader);
  const double t_load = seconds_since(t0);
  const hpv::Grid& g = hpv::grid_of(vol);
  const hpv::Camera cam = hpv::pick_camera(a.camera, g, "");

  hpv::VdiStats st;
  const hpv::Vdi vdi = hpv::generate_vdi(vol, tf, cam, a.opts, a.vdi, &st);

  hpv::ArtifactInfo info;
  info.tool = "vdigen";
  info.parameters = vdi.parameters;
  info.parameters["device"] = a.device;
  info.parameters["tf"] = a.tf_path.empty() ? "preset:" + (a.tf_preset.empty() ? std::string("default") : a.tf_preset)
                                            : a.tf_path;
  info.parameters["reader"] = hpv::reader_options_json(a.reader);
  info.inputs = {a.input};
  auto t1 = Clock::now();
  hpv::write_vdi(vdi, a.output, info);
  const double t_write = seconds_since(t1);

  const std::size_t S = vdi.segments.size(), lists = vdi.nonempty_lists();
  const std::size_t volume_bytes = hpv::stored_bytes(vol), vdi_bytes = vdi.payload_bytes();
  if (!a.stats_path.empty()) {
    nlohmann::json j = {
        {"tool", "vdigen"},
        {"hpvkit_version", hpv::version()},
        {"input", a.input},
        {"output", a.output},
        {"parameters", info.parameters},
        {"camera", nlohmann::json::parse(hpv::camera_to_json(cam))},
        {"volume", {{"dims", g.dims}, {"dtype", hpv::dtype_name(hpv::dtype_of(vol))}, {"bytes", volume_bytes}}},
        {"image", {cam.width, cam.height}},
        {"device", st.device},
        {"threads", st.threads},
        {"rays", st.rays},
        {"samples", st.samples},
        {"shaded_samples", st.shaded},
        {"transparent_bricks", st.transparent_bricks},
        {"gpu_budget", st.budget},
        {"gpu_march_seconds", st.seconds_march},
        {"gpu_overflow_rays", st.overflow_rays},
        {"supersegments", S},
        {"lists", lists},
        {"supersegments_per_list", lists ? double(S) / double(lists) : 0.0},
        {"longest_list", vdi.longest_list()},
        {"vdi_bytes", vdi_bytes},
        {"file_bytes", file_size(a.output)},
        {"volume_bytes", volume_bytes},
        {"vdi_to_volume", volume_bytes ? double(vdi_bytes) / double(volume_bytes) : 0.0},
        {"seconds", {{"load", t_load}, {"setup", st.seconds_setup}, {"generate", st.seconds_generate},
                     {"write", t_write}, {"total", seconds_since(t_start)}}},
        {"samples_per_second", st.seconds_generate > 0 ? double(st.samples) / st.seconds_generate : 0.0},
        {"peak_rss_bytes", hpv::peak_rss_bytes()},
        {"baseline_rss_bytes", baseline_rss}};
    hpv::write_json_file(a.stats_path, j);
  }
  if (!a.quiet)
    std::fprintf(stderr, "vdigen: %s -> %s (%dx%d, %s, %zu supersegments in %zu lists, %.1f%% of the volume's bytes, %.3f s)\n",
                 a.input.c_str(), a.output.c_str(), cam.width, cam.height, st.device.c_str(), S, lists,
                 volume_bytes ? 100.0 * double(vdi_bytes) / double(volume_bytes) : 0.0, st.seconds_generate);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // The lists are built per tile and then copied into one array: both are touched for the first
  // time inside the timed generation (24 bytes per supersegment each, tens to hundreds of MB),
  // and on these VMs a 4 KiB page's first touch costs microseconds. Huge pages: Marschner-Lobb
  // 128^3 at 512^2, gamma 0.15, 2 threads: 0.43 -> 0.35-0.40 s; a 512^3 volume loads in 1.2 s
  // instead of 2.1 s. Freed memory is not kept (keep_freed_memory): the tile lists freed while
  // they are copied would stay resident, +24 MB of peak RSS there, for a further 0.05 s.
  hpv::use_huge_page_malloc(argv);
  return hpv::run_tool("vdigen", [&] { return run(argc, argv); });
}
