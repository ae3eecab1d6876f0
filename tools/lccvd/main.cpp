// lccvd: loose capacity-constrained Voronoi reduction of particle data (thesis Sec. 3.2; README "lccvd").
//   lccvd PARTICLES -o sites.h5 --points-per-site M [--looseness L] [--mode lccvd|kmeans] [--init thesis|balzer] [--relax]
//         [--steps A:B] [--seed S] [--device auto|cpu|cuda|host-slots] [--assignment] [--threads N]
//         [--stats FILE.json] [-q]
//   lccvd metrics sites.h5 --points PARTICLES [--steps A:B] [--random-seed S] [--json FILE]
// Writes an "hpvkit.sites/1" artifact in H5MD layout (lib/lccvd/sites_io.h).
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>

#include "common/cli.h"
#include "common/memory.h"
#include "core/error.h"
#include "core/version.h"
#include "io/atomic_file.h"
#include "lccvd/lccvd.h"
#include "lccvd/metrics.h"
#include "lccvd/particles.h"
#include "lccvd/sites_io.h"
#include "core/timing.h"

namespace {

using hpv::InputError;
using namespace hpv::lccvd;
using Clock = std::chrono::steady_clock;

using hpv::seconds_since;

void add_input_options(CLI::App& app, std::string* steps, std::string* group) {
  app.add_option("--steps", *steps, "frames A:B of the input (half-open, 0-based; A: or :B or a single A)");
  app.add_option("--group", *group, "H5MD particle group (default: the only one)");
}

ReadOptions read_options(const std::string& steps, const std::string& group) {
  ReadOptions o;
  o.group = group;
  if (!steps.empty()) parse_steps(steps, &o);
  return o;
}

int run_reduce(int argc, char** argv) {
  std::string input, output, stats_path, steps, group, mode = "lccvd", init = "thesis", device = "auto";
  Params p;
  bool quiet = false, assignment = false;
  CLI::App app{"lccvd: loose capacity-constrained Voronoi reduction of particle data (hpvkit.sites/1)\n"
               "       lccvd metrics SITES.h5 --points PARTICLES: quality metrics (alpha, delta_c, q)\n"
               "synthetic inputs:\n" + synthetic_particles_help()};
  app.add_option("input", input, "particles: .h5md/.h5[:/dataset], .xyz[.gz|.bz2], .lammpstrj/.dump[.gz|.bz2], .npy, synthetic:NAME?k=v")
      ->required();
  app.add_option("-o,--output", output, "output sites file (.h5 or .hdf5 or .h5md)")->required();
  app.add_option("-m,--points-per-site", p.points_per_site, "M: average number of points per site")->required();
  app.add_option("-l,--looseness", p.looseness, "L: capacities in [max(M(1-L),1), M(1+L)] (default 0: strict CCVD)");
  app.add_option("--mode", mode, "lccvd (default) or kmeans (no capacity constraints)");
  app.add_option("--init", init, "initialization (A): thesis (default: each site takes its nearest points) or "
                                 "balzer (points in random order to the nearest site with room)");
  app.add_flag("--relax", p.relax, "temporary c_min relaxation of bad sites (z = 0.85, at most 5 rounds per frame)");
  app.add_option("--relax-z", p.relax_z, "bad-site ratio z of --relax (default 0.85)");
  app.add_option("--seed", p.seed, "seed of the initial sites (default 1)");
  app.add_option("--group-size", p.group_size, "sites per exchange group (default 128)");
  app.add_option("--max-iterations", p.max_iterations, "exchange iterations per frame at most (default 100000)");
  app.add_option("--time-limit", p.time_limit, "exchange seconds per frame at most (default: none)");
  app.add_option("--tolerance", p.tolerance, "stop when a displacement cycle lowers the energy by less (relative; default 0)");
  app.add_option("--device", device,
                 "auto (default), cpu, cuda, or host-slots (the CUDA path's algorithm on the host, one item after "
                 "another: to check or profile the GPU path without a GPU; slow)");
  app.add_flag("--assignment", assignment, "also store the site of every point ([T,N])");
  app.add_option("--threads", p.threads, "CPU threads (default: all)");
  app.add_option("--stats", stats_path, "write timings, convergence and peak memory as JSON");
  app.add_flag("-q,--quiet", quiet, "no progress output");
  add_input_options(app, &steps, &group);
  hpv::add_version_flag(app, "lccvd");
  hpv::parse_cli(app, argc, argv);

  const auto t_start = Clock::now();
  const std::uint64_t baseline_rss = hpv::current_rss_bytes();
  if (init == "balzer") p.init = Init::kBalzer;
  else if (init != "thesis") throw InputError("--init: expected thesis or balzer (got '" + init + "')");
  if (mode == "kmeans") p.mode = Mode::kKmeans;
  else if (mode != "lccvd") throw InputError("--mode: expected lccvd or kmeans (got '" + mode + "')");
  if (app.count("--threads") && p.threads < 1) throw InputError("--threads: must be in [1, 4096]");
  if (device != "auto" && device != "cpu" && device != "cuda" && device != "host-slots")
    throw InputError("--device: expected auto, cpu, cuda or host-slots (got '" + device + "')");
  validate_params(p);
  const std::string ext = hpv::path_extension(output);
  if (ext != ".h5" && ext != ".hdf5" && ext != ".h5md")
    throw InputError(output + ": unsupported sites format '" + ext + "' (use .h5, .hdf5 or .h5md)");
  p.progress = !quiet;

  auto t0 = Clock::now();
  const Particles parts = read_particles(input, read_options(steps, group));
  const double t_load = seconds_since(t0);
  const std::size_t N = parts.count(0), T = parts.frames.size();
  const Capacity cap = capacity_for(N, p);
  std::string gpu_info;
  const bool host_slots = device == "host-slots";
  const bool gpu_ok = device != "cpu" && !host_slots && cuda_usable(parts.dim, cap, p.group_size, &gpu_info);
  if (device == "cuda" && !gpu_ok) throw InputError("--device cuda: " + gpu_info);
  p.device = host_slots ? Device::kHostSlots : gpu_ok ? Device::kCuda : Device::kCpu;  // auto: the GPU when usable
  Solver solver(parts, p);
  if (!quiet && N < p.points_per_site)
    std::fprintf(stderr, "lccvd: warning: %zu points < M = %u: one site holds every point\n", N, p.points_per_site);

  hpv::ArtifactInfo info;
  info.format = kSitesFormat;
  info.tool = "lccvd";
  info.parameters = params_json(p);
  info.parameters["steps"] = steps;
  info.parameters["group"] = group;
  info.parameters["assignment"] = assignment;
  info.parameters["sites"] = cap.sites;
  info.parameters["cmin"] = cap.cmin;
  info.parameters["cmax"] = cap.cmax;
  info.inputs = {input};
  SitesWriter writer(output, info, parts.box, parts.dim, T, cap.sites, N, assignment);
  nlohmann::json frames = nlohmann::json::array();
  double t_solve = 0, t_write = 0;
  for (std::size_t t = 0; t < T; ++t) {
    auto ts = Clock::now();
    StepResult r = solver.step(t);
    t_solve += seconds_since(ts);
    ts = Clock::now();
    writer.write_frame(t, parts.frames[t], r);
    t_write += seconds_since(ts);
    nlohmann::json j = r.stats.to_json();
    j["energy_history"] = r.stats.energy_history;
    j["capacity_histogram"] = capacity_histogram(r.capacity);
    frames.push_back(j);
    if (!quiet)
      std::fprintf(stderr, "lccvd: frame %zu/%zu: %u iterations, %llu exchanged, energy %.6g -> %.6g (%s, %.2f s)\n", t + 1, T,
                   r.stats.iterations, (unsigned long long)r.stats.exchanged, r.stats.energy_initial, r.stats.energy,
                   r.stats.stop_reason.c_str(), r.stats.seconds_init + r.stats.seconds_exchange + r.stats.seconds_relax);
  }
  auto tw = Clock::now();
  writer.commit();
  t_write += seconds_since(tw);

  if (!stats_path.empty()) {
    nlohmann::json j;
    j["tool"] = "lccvd";
    j["hpvkit_version"] = hpv::version();
    j["input"] = input;
    j["output"] = output;
    j["parameters"] = info.parameters;
    j["points"] = N;
    j["frames"] = T;
    j["dim"] = parts.dim;
    j["sites"] = cap.sites;
    j["cmin"] = cap.cmin;
    j["cmax"] = cap.cmax;
    j["threads"] = p.threads > 0 ? p.threads : omp_get_max_threads();
    j["device"] = host_slots ? "host-slots" : gpu_ok ? "cuda" : "cpu";
    if (gpu_ok) j["gpu"] = gpu_info;
    std::uint64_t device_bytes = 0;
    for (const auto& f : frames) device_bytes = std::max<std::uint64_t>(device_bytes, f["device_bytes"].get<std::uint64_t>());
    j["peak_device_bytes"] = device_bytes;
    j["frame_stats"] = frames;
    j["seconds"] = {{"load", t_load}, {"solve", t_solve}, {"write", t_write}, {"total", seconds_since(t_start)}};
    j["peak_rss_bytes"] = hpv::peak_rss_bytes();
    j["baseline_rss_bytes"] = baseline_rss;
    j["peak_rss_bytes_per_point"] = double(hpv::peak_rss_bytes()) / double(N);
    j["data_rss_bytes_per_point"] = (double(hpv::peak_rss_bytes()) - double(baseline_rss)) / double(N);
    hpv::write_json_file(stats_path, j);
  }
  if (!quiet)
    std::fprintf(stderr, "lccvd: %s -> %s (%zu points, %zu frames, %u sites, capacity [%u, %u], %.2f s)\n", input.c_str(),
                 output.c_str(), N, T, cap.sites, cap.cmin, cap.cmax, seconds_since(t_start));
  return 0;
}

int run_metrics(int argc, char** argv) {
  std::string sites_path, points, steps, group, json_path;
  std::uint64_t random_seed = 1;
  bool random = false;
  CLI::App app{"lccvd metrics: normalized radius alpha, capacity error delta_c, coverage quality q, energy"};
  app.add_option("sites", sites_path, "hpvkit.sites/1 file written by lccvd")->required();
  app.add_option("--points", points, "the particles the sites represent (same frames)")->required();
  app.add_flag("--random", random, "also evaluate random sampling (as many sites, drawn from the points)");
  app.add_option("--random-seed", random_seed, "seed of --random (default 1)");
  app.add_option("--json", json_path, "write the metrics as JSON (else printed)");
  add_input_options(app, &steps, &group);
  hpv::add_version_flag(app, "lccvd metrics");
  hpv::parse_cli(app, argc, argv);
  const SitesFile sf = read_sites(sites_path);
  const Particles parts = read_particles(points, read_options(steps, group));
  hpv::require(parts.dim == sf.dim, points, "has " + std::to_string(parts.dim) + "-D points, the sites are " + std::to_string(sf.dim) + "-D");
  hpv::require(parts.frames.size() == sf.frames, points,
               "has " + std::to_string(parts.frames.size()) + " frames, the sites file " + std::to_string(sf.frames) +
                   " (give the same --steps)");
  nlohmann::json out;
  out["sites_file"] = sites_path;
  out["points"] = points;
  out["parameters"] = sf.info.parameters;
  nlohmann::json frames = nlohmann::json::array();
  for (std::size_t t = 0; t < sf.frames; ++t) {
    const Metrics m = compute_metrics(sf.position[t], sf.dim, parts.box, parts.frames[t].pos);
    nlohmann::json j = m.to_json();
    j["frame"] = t;
    j["step"] = sf.step[t];
    j["sites"] = sf.sites;
    j["capacity_histogram"] = capacity_histogram(sf.capacity[t]);
    if (random) {
      const auto rs = random_sample_sites(parts.frames[t].pos, sf.dim, sf.sites, random_seed);
      j["random"] = compute_metrics(rs, sf.dim, parts.box, parts.frames[t].pos).to_json();
    }
    frames.push_back(j);
  }
  out["frames"] = frames;
  if (json_path.empty()) std::printf("%s\n", out.dump(2).c_str());
  else hpv::write_json_file(json_path, out);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // Tens of millions of points in several arrays each (points, the k-d tree, slots, assignment).
  hpv::use_huge_page_malloc(argv);
  hpv::keep_freed_memory();
  if (argc > 1 && std::strcmp(argv[1], "metrics") == 0)
    return hpv::run_tool("lccvd", [&] { return run_metrics(argc - 1, argv + 1); });
  return hpv::run_tool("lccvd", [&] { return run_reduce(argc, argv); });
}
