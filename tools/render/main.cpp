// render: the volume raycaster's command-line front end (README "render").
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>

#include "common/camera_options.h"
#include "common/cli.h"
#include "common/volume_options.h"
#include "core/camera.h"
#include "core/error.h"
#include "core/transfer_function.h"
#include "core/version.h"
#include "io/atomic_file.h"
#include "io/image_io.h"
#include "io/volume_io.h"
#include "leap/leap_volume.h"
#include "render/render.h"
#include "vdi/vdi.h"
#include "vdi/vdi_io.h"
#ifdef HPV_HAVE_MPI
#include "distributed/mpi/collective.h"
#include "distributed/mpi/distributed_render.h"
#endif
#include "core/camera_path.h"

namespace {

using hpv::InputError;
using Clock = std::chrono::steady_clock;

constexpr const char* kDefaultScene = "synthetic:marschner-lobb?n=128";

// True when `path` is an hpvkit.leapvolume/1 artifact (leapgen's output).
bool is_leap_file(const std::string& path) {
  const std::string ext = hpv::path_extension(path);
  if (ext != ".h5" && ext != ".hdf5") return false;
  try {
    return hpv::read_artifact_attributes(path).format == hpv::kLeapFormat;
  } catch (const std::exception&) {
    return false;  // not an artifact (or not readable): load_volume reports the problem
  }
}

struct Args {
  std::string input;
  std::string output;
  std::string tf_path, tf_preset;
  hpv::CameraOptions camera;
  std::string shading = "off";
  std::string device = "auto";
  std::string skip = "none";
  std::string leap = "auto";
  std::string stats_path;
  std::string vdi_path;
  std::string vdi_method = "auto";
  std::vector<float> background;
  // --distributed (README "Distributed rendering")
  bool distributed = false;
  int bricks = 0;
  std::string redundancy = "auto";
  bool no_redundancy = false, clustered = false, no_split = false;
  double split_share = 0.5;
  std::string brick_memory;
  std::string camera_path;
  int frames = 16;
  std::vector<double> simulate_speed;
  std::uint64_t seed = 1;
  hpv::RenderOptions opts;
  hpv::ReaderOptions reader;
  bool quiet = false;
};

std::string default_output() {
#ifdef HPV_HAVE_OIIO
  return "render.png";
#else
  return "render.ppm";
#endif
}

hpv::TransferFunction pick_tf(const Args& a) {
  if (!a.tf_path.empty() && !a.tf_preset.empty()) throw InputError("--tf and --tf-preset exclude each other");
  if (!a.tf_path.empty()) return hpv::load_transfer_function(a.tf_path);
  if (!a.tf_preset.empty()) return hpv::transfer_function_preset(a.tf_preset);
  // The default scene gets the band around its isovalue; other inputs the general default.
  return hpv::transfer_function_preset(a.input.empty() ? "band" : "default");
}

nlohmann::json parameters_json(const Args& a, const hpv::RenderOptions& o, const hpv::Camera& cam) {
  return {{"step", o.step},
          {"ert", o.ert},
          {"shading", o.shading},
          {"reference", o.reference},
          {"device", a.device},
          {"skip", hpv::skip_name(o.skip)},
          {"leap", a.leap},
          {"tf", a.tf_path.empty() ? "preset:" + (a.tf_preset.empty() ? std::string(a.input.empty() ? "band" : "default") : a.tf_preset) : a.tf_path},
          {"camera", nlohmann::json::parse(hpv::camera_to_json(cam))}};
}

// --vdi: renders vdigen's volumetric depth image from a new camera (default: the generating one).
int run_vdi(const Args& a, const CLI::App& app, Clock::time_point t_start, std::uint64_t baseline_rss) {
  if (!a.input.empty()) throw InputError("--vdi and a VOLUME exclude each other");
  for (const char* opt : {"--tf", "--tf-preset", "--step", "--shading", "--skip", "--brick", "--reference"})
    if (app.count(opt))
      throw InputError(std::string(opt) + ": does not apply to --vdi (a VDI keeps the parameters vdigen made it with)");
  auto t0 = Clock::now();
  const hpv::Vdi vdi = hpv::read_vdi(a.vdi_path);
  const double t_load = std::chrono::duration<double>(Clock::now() - t0).count();
  hpv::Camera cam = vdi.camera;
  if (!a.camera.camera_path.empty() || !a.camera.orbit.empty() || !a.camera.path.empty() || !a.camera.frame.empty())
    cam = hpv::pick_camera(a.camera, vdi.box_grid(), "30,20");
  else if (!a.camera.size.empty())
    hpv::parse_size(a.camera.size, "--size", &cam.width, &cam.height);
  hpv::VdiRenderStats st;
  const hpv::Image img = hpv::render_vdi(vdi, cam, a.opts, &st, hpv::parse_vdi_method(a.vdi_method));
  auto t1 = Clock::now();
  hpv::write_image(img, a.output);
  const double t_write = std::chrono::duration<double>(Clock::now() - t1).count();
  if (!a.stats_path.empty()) {
    nlohmann::json j = {
        {"tool", "render"},
        {"hpvkit_version", hpv::version()},
        {"input", a.vdi_path},
        {"output", a.output},
        {"parameters", {{"vdi", a.vdi_path}, {"ert", a.opts.ert}, {"device", a.device}, {"vdi_method", a.vdi_method},
                        {"camera", nlohmann::json::parse(hpv::camera_to_json(cam))}, {"vdi_parameters", vdi.parameters}}},
        {"vdi", {{"image", {vdi.camera.width, vdi.camera.height}}, {"supersegments", vdi.segments.size()},
                 {"lists", vdi.nonempty_lists()}, {"bytes", vdi.payload_bytes()}}},
        {"image", {cam.width, cam.height}},
        {"device", st.device},
        {"threads", st.threads},
        {"rays", st.rays},
        {"method", st.method},
        {"estimate", {{"march", st.estimated_march}, {"splat", st.estimated_splat},
                      {"features", {{"rays", st.estimate_features.rays}, {"cells", st.estimate_features.cells},
                                    {"F", st.estimate_features.F}, {"runs", st.estimate_features.runs},
                                    {"run_pixels", st.estimate_features.run_pixels}}}}},
        {"steps", st.steps},
        {"skipping", st.skipping},
        {"cells", st.cells},
        {"composited", st.composited},
        {"bin_entries", st.bin_entries},
        {"clip_tests", st.clip_tests},
        {"fragments", st.fragments},
        {"seconds", {{"load", t_load}, {"setup", st.seconds_setup}, {"choose", st.seconds_choose},
                     {"render", st.seconds_render}, {"write", t_write},
                     {"total", std::chrono::duration<double>(Clock::now() - t_start).count()}}},
        {"peak_rss_bytes", hpv::peak_rss_bytes()},
        {"baseline_rss_bytes", baseline_rss}};
    hpv::write_json_file(a.stats_path, j);
  }
  if (!a.quiet)
    std::fprintf(stderr, "render: %s -> %s (VDI, %s, %dx%d, %s, %.3f s)\n", a.vdi_path.c_str(), a.output.c_str(),
                 st.method.c_str(), cam.width, cam.height, st.device.c_str(), st.seconds_render);
  return 0;
}

// "64M" / "2G" / "1048576" -> bytes; throws InputError naming the option.
std::uint64_t parse_bytes(const std::string& s, const std::string& option) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(s, &used);
  } catch (const std::exception&) {
    throw InputError(option + ": '" + s + "' is not a size (e.g. 512M, 2G)");
  }
  const std::string unit = s.substr(used);
  double mult = 1;
  if (unit == "K" || unit == "k") mult = 1024.0;
  else if (unit == "M") mult = 1024.0 * 1024;
  else if (unit == "G") mult = 1024.0 * 1024 * 1024;
  else if (!unit.empty()) throw InputError(option + ": unknown unit in '" + s + "' (use K, M or G)");
  if (!std::isfinite(v) || v <= 0 || v * mult > 1e18) throw InputError(option + ": must be a positive size (got '" + s + "')");
  return std::uint64_t(v * mult);
}

// The frames of --camera-path: a CameraPath JSON, or zoom-orbit[:D0,D1], a full turn at 20 degrees
// of elevation closing in from D0 to D1 bounding-sphere radii (default 3 to 1.3; below about 1 the
// camera flies through the volume, where a few bricks carry most of the cost), or the one camera
// of --camera/--orbit.
std::vector<hpv::Camera> distributed_cameras(const Args& a, const hpv::Grid& g) {
  if (a.camera_path.empty()) return {hpv::pick_camera(a.camera, g, "30,20")};
  const std::string builtin = "zoom-orbit";
  if (a.camera_path.compare(0, builtin.size(), builtin) == 0) {
    double d0 = 3.0, d1 = 1.3;
    const std::string rest = a.camera_path.substr(builtin.size());
    if (!rest.empty() && (std::sscanf(rest.c_str(), ":%lf,%lf", &d0, &d1) != 2 || !(d0 > 0) || !(d1 > 0) ||
                          !std::isfinite(d0) || !std::isfinite(d1)))
      throw InputError("--camera-path: expected zoom-orbit or zoom-orbit:D0,D1 with distances > 0 in bounding-sphere radii (got '" +
                       a.camera_path + "')");
    int w = 512, h = 512;
    if (!a.camera.size.empty()) hpv::parse_size(a.camera.size, "--size", &w, &h);
    return hpv::orbit_path(g.box_min(), g.box_max(), 0, 360, 20, d0, d1, w, h).sample(a.frames);
  }
  return hpv::CameraPath::load(a.camera_path).sample(a.frames);
}

int run_distributed(Args& a, const CLI::App& app) {
  for (const char* opt : {"--vdi", "--path", "--frame", "--skip", "--leap", "--brick"})
    if (app.count(opt)) throw InputError(std::string(opt) + ": does not apply to --distributed (use --camera-path for frames)");
  if (!a.camera_path.empty() && (app.count("--camera") || app.count("--orbit")))
    throw InputError("--camera-path excludes --camera and --orbit");
  if (a.no_redundancy && app.count("--redundancy")) throw InputError("--no-redundancy excludes --redundancy");
#ifndef HPV_HAVE_MPI
  (void)a;
  throw InputError("--distributed: this build has no MPI (apt-get install libopenmpi-dev openmpi-bin, then rebuild)");
#else
  hpv::DistributedOptions d;
  d.input = a.input.empty() ? kDefaultScene : a.input;
  d.reader = a.reader;
  d.tf = pick_tf(a);
  d.render = a.opts;
  d.bricks = a.bricks;
  if (a.no_redundancy) d.redundancy = 1;
  else if (a.redundancy != "auto") {
    try {
      d.redundancy = std::stoi(a.redundancy);
    } catch (const std::exception&) {
      d.redundancy = -1;
    }
    if (d.redundancy < 1) throw InputError("--redundancy: must be auto or a number of copies >= 1 (got '" + a.redundancy + "')");
  }
  d.split = !a.no_split;
  d.split_share = a.split_share;
  d.clustered = a.clustered;
  if (!a.brick_memory.empty()) d.brick_memory = parse_bytes(a.brick_memory, "--brick-memory");
  d.speed = a.simulate_speed;
  d.seed = a.seed;
  d.output = a.output;
  d.stats_path = a.stats_path;
  d.quiet = a.quiet;
  d.peak_rss = [] { return hpv::peak_rss_bytes(); };
  d.cameras = [&a](const hpv::Grid& g) { return distributed_cameras(a, g); };
  d.parameters = parameters_json(a, hpv::effective_options(a.opts), hpv::Camera());
  d.parameters.erase("camera");
  d.parameters.erase("skip");
  d.parameters.erase("leap");
  d.parameters.update({{"distributed", true}, {"bricks", a.bricks}, {"redundancy", a.no_redundancy ? "1" : a.redundancy},
                       {"split", !a.no_split}, {"split_share", a.split_share}, {"clustered", a.clustered}, {"brick_memory", a.brick_memory},
                       {"camera_path", a.camera_path}, {"frames", a.frames}, {"orbit", a.camera.orbit},
                       {"camera_file", a.camera.camera_path}, {"size", a.camera.size}, {"seed", a.seed},
                       {"simulate_speed", a.simulate_speed}});
  try {
    return hpv::render_distributed(d);
  } catch (const hpv::CollectiveError& e) {
    // Rank 0 speaks for the run; the other ranks exit with the same code silently.
    if (e.report()) std::fprintf(stderr, "render: error: %s\n", e.what());
    return e.input_error() ? 2 : 1;
  }
#endif
}

int run(int argc, char** argv) {
  Args a;
  CLI::App app{"render: emission-absorption volume raycaster (CPU and CUDA)"};
  app.add_option("volume", a.input, "volume file, or synthetic:NAME?k=v (default: " + std::string(kDefaultScene) + ")");
  app.add_option("-o,--output", a.output, "output image: .png .exr .tif .jpg (OpenImageIO) or .pfm .ppm");
  app.add_option("--tf", a.tf_path, "transfer function JSON (hpvkit or ParaView preset)");
  app.add_option("--tf-preset", a.tf_preset, "named transfer function")
      ->check(CLI::IsMember(hpv::transfer_function_preset_names()));
  app.add_option("--camera", a.camera.camera_path, "camera JSON");
  app.add_option("--orbit", a.camera.orbit, "AZ,EL[,DIST]: orbit camera around the volume (degrees, radii)");
  app.add_option("--path", a.camera.path, "camera path JSON (keyframes); with --frame K/N");
  app.add_option("--frame", a.camera.frame, "K/N: render frame K (1..N) of N evenly spaced over the path's time range");
  app.add_option("--size", a.camera.size, "image size WxH (default 512x512 or the camera's)");
  app.add_option("--step", a.opts.step, "step length in reference lengths l = min spacing (default 0.5)");
  app.add_option("--ert", a.opts.ert, "early ray termination opacity, 1 = off (default 0.99)");
  app.add_option("--shading", a.shading, "Blinn-Phong shading")->check(CLI::IsMember({"on", "off"}));
  app.add_option("--device", a.device, "auto, cpu or cuda")->check(CLI::IsMember({"auto", "cpu", "cuda"}));
  app.add_option("--skip", a.skip, "skipping: none, macrocell (transparent bricks) or leap (leapgen volumes)")
      ->check(CLI::IsMember({"none", "macrocell", "leap"}));
  app.add_option("--leap", a.leap,
                 "leap volumes: auto (the leap integrator where enough voxels leap for it to pay on the device, else "
                 "the plain path on the decoded volume) or always")
      ->check(CLI::IsMember({"auto", "always"}));
  app.add_option("--brick", a.opts.brick, "macrocell edge in voxels (default 8)")->check(CLI::Range(1, 256));
  app.add_flag("--reference", a.opts.reference, "slow exact path: double precision, step 1/64 l, no early termination");
  app.add_option("--background", a.background, "background colour r,g,b (default 0,0,0)")->delimiter(',')->expected(3);
  app.add_option("--threads", a.opts.threads, "CPU threads (default: all)")->check(CLI::Range(1, 4096));
  app.add_option("--stats", a.stats_path, "write timing and counters as JSON");
  app.add_option("--vdi", a.vdi_path, "render a volumetric depth image (vdigen's output) instead of a volume");
  app.add_option("--vdi-method", a.vdi_method,
                 "with --vdi: march (per ray through the lists), splat (per supersegment frustum) or auto "
                 "(the cheaper by a sampled estimate; default)")
      ->check(CLI::IsMember({"march", "splat", "auto"}));
  app.add_flag("--distributed", a.distributed,
               "sort-last rendering over MPI (mpirun -np P render ... --distributed): bricks held redundantly, per-frame "
               "load balancing");
  app.add_option("--bricks", a.bricks, "--distributed: number of equally sized bricks (default: the smallest k^3 >= 4 per rank)")
      ->check(CLI::Range(1, 1 << 20));
  app.add_option("--redundancy", a.redundancy, "--distributed: auto (fill --brick-memory) or K copies of each brick");
  app.add_flag("--no-redundancy", a.no_redundancy, "--distributed: each brick on one rank only");
  app.add_flag("--clustered", a.clustered, "--distributed: concentrate each rank's bricks instead of spreading them");
  app.add_flag("--no-split", a.no_split, "--distributed: one job per brick (no job splitting)");
  app.add_option("--split-share", a.split_share,
                 "--distributed: split jobs predicted above this share of a rank's fair share of the frame (default 0.5)");
  app.add_option("--brick-memory", a.brick_memory, "--distributed: bytes of bricks per rank, e.g. 512M (default: half the free memory per rank of the host)");
  app.add_option("--camera-path", a.camera_path, "--distributed: camera path JSON, or zoom-orbit[:D0,D1] (a turn closing in from D0 to D1 bounding-sphere radii, default 3,1.3); renders --frames frames");
  app.add_option("--frames", a.frames, "--distributed with --camera-path: frames over the path (default 16)")->check(CLI::Range(1, 100000));
  app.add_option("--simulate-speed", a.simulate_speed, "--distributed: per-rank relative speed in (0,1] (a slower device waits)")
      ->delimiter(',');
  app.add_option("--seed", a.seed, "--distributed: seed of the brick distribution (default 1)");
  app.add_flag("-q,--quiet", a.quiet, "no progress output");
  hpv::add_reader_options(app, a.reader);
  hpv::add_version_flag(app, "render");
  hpv::parse_cli(app, argc, argv);

  auto t_start = Clock::now();
  const std::uint64_t baseline_rss = hpv::current_rss_bytes();  // code and libraries, before any data
  if (a.output.empty()) a.output = default_output();
  if (a.background.size() == 3) a.opts.background = hpv::Vec3f(a.background[0], a.background[1], a.background[2]);
  a.opts.shading = a.shading == "on";
  a.opts.device = hpv::parse_device(a.device);
  a.opts.skip = hpv::parse_skip(a.skip);
  a.opts.leap = a.leap == "always" ? hpv::LeapPolicy::Always : hpv::LeapPolicy::Auto;
  a.opts.progress = !a.quiet;
  hpv::validate_render_options(a.opts);
  // Check the output format before the (possibly long) load and render.
  const std::string ext = hpv::path_extension(a.output);
  if (ext != ".pfm" && ext != ".ppm" && !hpv::image_format_needs_oiio(ext))
    throw InputError(a.output + ": unsupported image format '" + ext + "' (use .png, .exr, .tif, .jpg, .pfm or .ppm)");
  if (a.distributed) return run_distributed(a, app);
  for (const char* opt : {"--bricks", "--redundancy", "--no-redundancy", "--clustered", "--no-split", "--split-share", "--brick-memory",
                          "--camera-path", "--frames", "--simulate-speed", "--seed"})
    if (app.count(opt)) throw InputError(std::string(opt) + ": applies only with --distributed");
  if (!a.vdi_path.empty()) return run_vdi(a, app, t_start, baseline_rss);
  if (app.count("--vdi-method")) throw InputError("--vdi-method: applies only with --vdi");
  hpv::TransferFunction tf = pick_tf(a);

  const std::string input = a.input.empty() ? kDefaultScene : a.input;
  auto t0 = Clock::now();
  hpv::RenderStats st;
  hpv::Image img;
  double t_load = 0, t_leapgen = 0;
  hpv::Grid g;
  nlohmann::json volume_info;
  if (is_leap_file(input)) {
    // leapgen's integrated volume: only the leap integrator can read it (leap voxels hold no density).
    if (a.skip != "leap" && app.count("--skip"))
      throw InputError(input + ": is a leap volume, which renders only with --skip leap (render the original volume for --skip " + a.skip + ")");
    a.opts.skip = hpv::Skip::Leap;
    hpv::LeapVolume lv = hpv::read_leap_volume(input);
    t_load = std::chrono::duration<double>(Clock::now() - t0).count();
    g = lv.grid;
    volume_info = {{"dims", g.dims}, {"dtype", "leap16"}, {"bytes", lv.data.size() * 2}, {"range", {lv.min_value, lv.max_value}}};
    img = hpv::render_leap(lv, tf, hpv::pick_camera(a.camera, g, "30,20"), a.opts, &st);
  } else {
    hpv::AnyVolume vol = hpv::load_volume(input, a.reader);
    t_load = std::chrono::duration<double>(Clock::now() - t0).count();
    g = hpv::grid_of(vol);
    volume_info = {{"dims", g.dims}, {"dtype", hpv::dtype_name(hpv::dtype_of(vol))},
                   {"bytes", hpv::stored_bytes(vol)}, {"range", {hpv::min_value_of(vol), hpv::max_value_of(vol)}}};
    if (a.opts.skip == hpv::Skip::Leap) {
      // Build the integrated volume in memory with leapgen's defaults (--range 0: exact).
      auto tl = Clock::now();
      hpv::LeapParams lp;
      lp.progress = !a.quiet;
      hpv::LeapVolume lv = hpv::build_leap_volume(std::move(vol), lp);
      t_leapgen = std::chrono::duration<double>(Clock::now() - tl).count();
      img = hpv::render_leap(lv, tf, hpv::pick_camera(a.camera, g, "30,20"), a.opts, &st);
    } else {
      img = hpv::render_volume(vol, tf, hpv::pick_camera(a.camera, g, "30,20"), a.opts, &st);
    }
  }
  const hpv::Camera cam = hpv::pick_camera(a.camera, g, "30,20");
  auto t1 = Clock::now();
  hpv::write_image(img, a.output);
  double t_write = std::chrono::duration<double>(Clock::now() - t1).count();

  if (!a.stats_path.empty()) {
    nlohmann::json j = {
        {"tool", "render"},
        {"hpvkit_version", hpv::version()},
        {"input", input},
        {"output", a.output},
        {"parameters", parameters_json(a, hpv::effective_options(a.opts), cam)},
        {"volume", volume_info},
        {"skip", st.skip},
        {"leaps", st.leaps},
        {"leap_length", st.leap_length},
        {"transparent_bricks", st.transparent_bricks},
        {"image", {cam.width, cam.height}},
        {"device", st.device},
        {"threads", st.threads},
        {"rays", st.rays},
        {"samples", st.samples},
        {"shaded_samples", st.shaded},
        {"seconds", {{"load", t_load}, {"leapgen", t_leapgen}, {"setup", st.seconds_setup}, {"render", st.seconds_render},
                     {"write", t_write}, {"total", std::chrono::duration<double>(Clock::now() - t_start).count()}}},
        {"samples_per_second", st.samples_per_second()},
        {"peak_rss_bytes", hpv::peak_rss_bytes()},
        {"baseline_rss_bytes", baseline_rss}};
    hpv::write_json_file(a.stats_path, j);
  }
  if (!a.quiet)
    std::fprintf(stderr, "render: %s -> %s (%dx%d, %s, %.3f s, %.3g samples/s)\n", input.c_str(), a.output.c_str(),
                 cam.width, cam.height, st.device.c_str(), st.seconds_render, st.samples_per_second());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return hpv::run_tool("render", [&] { return run(argc, argv); });
}
