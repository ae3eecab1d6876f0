// simmat: temporal similarity of time-dependent fields (Sec. 3.1, README "simmat").
//   simmat extract FIELD -o part.h5 [--shard I/N] ...   Tasks 1-4 for one shard of the signals
//   simmat merge PARTS... -o sim.h5                      concatenate complete shards
//   simmat cluster sim.h5 -o clusters.h5 ...             Tasks 5-8
//   simmat run FIELD -o clusters.h5 ...                  all of it in one process
//   simmat matrix FIELD --at X,Y [--with X2,Y2] -o m.png one similarity matrix as an image
#include <chrono>
#include <iostream>

#include "common/cli.h"
#include "common/volume_options.h"
#include "core/error.h"
#include "io/atomic_file.h"
#include "io/image_io.h"
#include "io/volume_io.h"
#include "simmat/cluster.h"
#include "simmat/extract.h"
#include "simmat/plot.h"
#include "simmat/simfile.h"

namespace {

using namespace hpv::simmat;
using hpv::InputError;
using Clock = std::chrono::steady_clock;

struct Args {
  std::string input, output, shard, slope, embed, at, with, grid, stats, labels_volume, field_volume, labels_tf;
  std::vector<std::string> parts;
  ExtractParams ep;
  ClusterParams cp;
  FieldOptions fo;
  bool quiet = false, plain_ms = false;
};

std::vector<double> numbers(const std::string& s, std::size_t n, const std::string& option) {
  std::vector<double> v;
  std::size_t pos = 0;
  while (true) {
    std::size_t c = s.find(',', pos);
    std::string part = s.substr(pos, c == std::string::npos ? std::string::npos : c - pos);
    char* end = nullptr;
    double x = std::strtod(part.c_str(), &end);
    if (part.empty() || *end != '\0' || !std::isfinite(x)) throw InputError(option + ": expected " + std::to_string(n) + " comma-separated numbers (got '" + s + "')");
    v.push_back(x);
    if (c == std::string::npos) break;
    pos = c + 1;
  }
  if (v.size() != n) throw InputError(option + ": expected " + std::to_string(n) + " comma-separated numbers (got '" + s + "')");
  return v;
}

void add_extract_options(CLI::App* app, Args& a) {
  app->add_option("--var", a.fo.var, "netCDF variable or HDF5 dataset");
  app->add_option("--grid", a.grid, "WxH layout of a 2-D .npy [signals][T]");
  app->add_option("--smooth", a.ep.smooth, "triangular smoothing width, odd (default 5)");
  app->add_option("--persistence", a.ep.persistence, "fraction of the range an extremum must exceed (default 0.1)");
  app->add_option("--epsilon", a.ep.lines.epsilon, "similarity threshold on the state distance (default 0.1)");
  app->add_option("--min-length", a.ep.lines.min_length, "minimum line duration in time steps (default 20)");
  app->add_option("--slope", a.slope, "A,B: accepted line slope range di/dj (default 0.8,1.25)");
  app->add_option("--embed", a.embed, "m,tau: delay embedding (default 1,1)");
  app->add_option("--theiler", a.ep.lines.theiler, "self matrices leave out |i-j| <= this (default 3)");
  app->add_flag("--plain-ms", a.plain_ms, "plain Marching Squares, no transition nodes (for comparison)");
}

void finish_extract_options(Args& a) {
  if (!a.slope.empty()) {
    auto v = numbers(a.slope, 2, "--slope");
    a.ep.lines.slope_min = v[0];
    a.ep.lines.slope_max = v[1];
  }
  if (!a.embed.empty()) {
    auto v = numbers(a.embed, 2, "--embed");
    a.ep.lines.embed_m = int(v[0]);
    a.ep.lines.embed_tau = int(v[1]);
  }
  if (!a.grid.empty()) {
    auto d = a.grid.find('x');
    if (d == std::string::npos) throw InputError("--grid: expected WxH");
    a.fo.grid = {std::atoi(a.grid.substr(0, d).c_str()), std::atoi(a.grid.substr(d + 1).c_str())};
    if (a.fo.grid[0] < 1 || a.fo.grid[1] < 1) throw InputError("--grid: expected WxH with W, H >= 1");
  }
  a.ep.lines.transition_nodes = !a.plain_ms;
}

void check_h5_output(const std::string& path) {
  if (path.empty()) throw InputError("-o is required");
  const std::string ext = hpv::path_extension(path);
  if (ext != ".h5" && ext != ".hdf5") throw InputError(path + ": output must be an .h5 file");
}

SimHeader header_for(const Field& f, const Args& a) {
  SimHeader h;
  h.params = a.ep;
  h.source = f.source;
  h.variable = f.variable;
  return h;
}

nlohmann::json extract_stats_json(const ExtractStats& st, double load_s, const SimData& d) {
  const double cells = double(st.pairs.cells_computed);
  return {{"seconds", {{"load", load_s}, {"task1", st.seconds_task1}, {"tasks234", st.seconds_tasks234}}},
          {"threads", st.threads},
          {"signals", d.s1 - d.s0},
          {"T", d.T},
          {"cells_total", st.pairs.cells_total},
          {"cells_computed", st.pairs.cells_computed},
          {"cells_per_second_per_core", st.seconds_tasks234 > 0 ? cells / st.seconds_tasks234 / st.threads : 0.0},
          {"lines_traced", st.pairs.lines_traced},
          {"peak_rss_bytes", hpv::peak_rss_bytes()}};
}

int cmd_extract(Args& a) {
  finish_extract_options(a);
  check_h5_output(a.output);
  int index = 1, count = 1;
  if (!a.shard.empty()) {
    auto v = numbers([&] { std::string s = a.shard; auto p = s.find('/'); if (p != std::string::npos) s[p] = ','; return s; }(), 2, "--shard");
    index = int(v[0]);
    count = int(v[1]);
  }
  auto t0 = Clock::now();
  Field f = load_field(a.input, a.fo);
  const double load_s = std::chrono::duration<double>(Clock::now() - t0).count();
  std::uint64_t s0, s1;
  shard_range(f.signals(), index, count, &s0, &s1);
  ExtractStats st;
  SimData d = extract(f, a.ep, s0, s1, !a.quiet, &st);
  SimHeader h = header_for(f, a);
  h.shard = index;
  h.shards = count;
  write_simdata(a.output, d, h, true);
  if (!a.stats.empty()) hpv::write_json_file(a.stats, extract_stats_json(st, load_s, d));
  return 0;
}

int cmd_merge(Args& a) {
  check_h5_output(a.output);
  SimHeader h;
  SimData d = merge_parts(a.parts, &h);
  write_simdata(a.output, d, h, false);
  return 0;
}

template <class T>
void write_ds(hid_t file, const char* name, const std::vector<T>& v, std::vector<hsize_t> dims, hid_t type,
              const std::string& path) {
  hpv::h5::Id space(H5Screate_simple(int(dims.size()), dims.data(), nullptr));
  hpv::h5::Id ds(H5Dcreate2(file, name, type, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  if (!ds.valid() || (!v.empty() && H5Dwrite(ds.get(), type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0))
    throw hpv::Error(path + ": cannot write " + name);
}

// clusters.h5 (hpvkit.clusters/1): /labels [T][D][H][W] u32, /cluster_size [C], /masters [C][4]
// (x, y, z, t), /link_pairs [L][2], /link_weight [L].
void write_clusters(const std::string& path, const Clusters& c, const SimHeader& h, const Args& a) {
  hpv::h5::quiet();
  hpv::AtomicPath out(path);
  {
    hpv::h5::Id file(H5Fcreate(out.temp().c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT));
    if (!file.valid()) throw hpv::Error(path + ": cannot create");
    hpv::ArtifactInfo info;
    info.format = "hpvkit.clusters/1";
    info.tool = "simmat";
    info.inputs = {h.source};
    info.parameters = {{"extract", params_json(h.params)}, {"min_lines", a.cp.min_lines}, {"min_size", a.cp.min_size},
                       {"link_clusters", a.cp.link_clusters}};
    hpv::write_artifact_attributes(file.get(), info);
    const hsize_t C = c.size.size(), L = c.link_weight.size();
    write_ds(file.get(), "/labels", c.labels, {hsize_t(c.T), hsize_t(c.D), hsize_t(c.H), hsize_t(c.W)}, H5T_NATIVE_UINT32, path);
    write_ds(file.get(), "/cluster_size", c.size, {C}, H5T_NATIVE_UINT64, path);
    std::vector<std::int32_t> m;
    for (auto& x : c.masters) m.insert(m.end(), x.begin(), x.end());
    write_ds(file.get(), "/masters", m, {C, 4}, H5T_NATIVE_INT32, path);
    std::vector<std::uint32_t> lp;
    for (auto& x : c.link_pairs) lp.insert(lp.end(), x.begin(), x.end());
    write_ds(file.get(), "/link_pairs", lp, {L, 2}, H5T_NATIVE_UINT32, path);
    write_ds(file.get(), "/link_weight", c.link_weight, {L}, H5T_NATIVE_FLOAT, path);
  }
  out.commit();
}

// Task 8: (x, y, t) volumes for render, and a categorical transfer function for the labels.
void write_volumes(const Clusters& c, const SimData& d, const SimHeader& h, const Args& a) {
  if (a.labels_volume.empty() && a.field_volume.empty() && a.labels_tf.empty()) return;
  if (c.D > 1) throw InputError("--labels-volume/--field-volume: only 2-D fields give (x, y, t) volumes");
  hpv::ArtifactInfo info;
  info.tool = "simmat";
  info.inputs = {h.source};
  hpv::Grid g;
  g.dims = {c.W, c.H, c.T};
  if (!a.labels_volume.empty()) {
    hpv::Volume<std::uint16_t> v;
    v.grid = g;
    v.data.resize(c.labels.size());
    for (std::size_t k = 0; k < c.labels.size(); ++k) v.data[k] = std::uint16_t(std::min<std::uint32_t>(c.labels[k], 65535));
    hpv::finalize_volume(v, a.labels_volume);
    info.parameters = {{"content", "cluster labels"}};
    hpv::save_volume(hpv::AnyVolume(std::move(v)), a.labels_volume, info);
  }
  if (!a.field_volume.empty()) {
    hpv::Volume<float> v;
    v.grid = g;
    const std::uint64_t S = d.signals();
    v.data.resize(S * d.T);
    for (std::uint64_t s = 0; s < S; ++s)
      for (int t = 0; t < d.T; ++t) v.data[t * S + s] = d.normalized[s * d.T + t];
    hpv::finalize_volume(v, a.field_volume);
    info.parameters = {{"content", "normalized field"}};
    hpv::save_volume(hpv::AnyVolume(std::move(v)), a.field_volume, info);
  }
  if (!a.labels_tf.empty()) {
    // Label k sits at k/C of the domain [0, C]; background 0 is transparent.
    const int C = std::max<int>(1, int(c.size.size()));
    nlohmann::json pts = nlohmann::json::array();
    pts.push_back({0.0, 0, 0, 0, 0});
    for (int k = 1; k <= C; ++k) {
      const double hue = std::fmod(k * 0.61803398875, 1.0) * 6.0;
      const double r = std::clamp(std::abs(hue - 3) - 1, 0.0, 1.0), gg = std::clamp(2 - std::abs(hue - 2), 0.0, 1.0),
                   b = std::clamp(2 - std::abs(hue - 4), 0.0, 1.0);
      const double x = double(k) / C, w = 0.45 / C;
      pts.push_back({x - w, r, gg, b, 0.0});
      pts.push_back({x - w * 0.5, r, gg, b, 0.6});
      pts.push_back({std::min(1.0, x + w * 0.5), r, gg, b, 0.6});
      if (k < C) pts.push_back({x + w, r, gg, b, 0.0});
    }
    hpv::write_json_file(a.labels_tf, {{"domain", {0, C}}, {"points", pts}});
  }
}

int cmd_cluster_from(const SimData& d, const SimHeader& h, Args& a) {
  check_h5_output(a.output);
  Clusters c = cluster(d, h.params, a.cp);
  write_clusters(a.output, c, h, a);
  write_volumes(c, d, h, a);
  if (!a.quiet) std::cerr << "simmat: " << c.size.size() << " clusters, " << c.link_weight.size() << " links\n";
  return 0;
}

int cmd_cluster(Args& a) {
  SimHeader h;
  SimData d = read_simdata(a.input, kSimilarityFormat, &h);
  return cmd_cluster_from(d, h, a);
}

int cmd_run(Args& a) {
  finish_extract_options(a);
  check_h5_output(a.output);
  auto t0 = Clock::now();
  Field f = load_field(a.input, a.fo);
  const double load_s = std::chrono::duration<double>(Clock::now() - t0).count();
  ExtractStats st;
  SimData d = extract(f, a.ep, 0, f.signals(), !a.quiet, &st);
  SimHeader h = header_for(f, a);
  auto t1 = Clock::now();
  int rc = cmd_cluster_from(d, h, a);
  if (!a.stats.empty()) {
    auto j = extract_stats_json(st, load_s, d);
    j["seconds"]["tasks5678"] = std::chrono::duration<double>(Clock::now() - t1).count();
    hpv::write_json_file(a.stats, j);
  }
  return rc;
}

int cmd_matrix(Args& a) {
  finish_extract_options(a);
  if (a.output.empty()) throw InputError("-o is required");
  Field f = load_field(a.input, a.fo);
  validate_params(a.ep, f.T, a.input);
  auto at = [&](const std::string& s, const std::string& opt) {
    auto v = numbers(s, 2, opt);
    const int x = int(v[0]), y = int(v[1]);
    if (x < 0 || y < 0 || x >= f.W || y >= f.H) throw InputError(opt + ": (" + s + ") lies outside the " + std::to_string(f.W) + "x" + std::to_string(f.H) + " field");
    return std::uint64_t(y) * f.W + x;
  };
  const std::uint64_t sa = at(a.at, "--at");
  const std::uint64_t sb = a.with.empty() ? sa : at(a.with, "--with");
  std::vector<float> na(f.T), nb(f.T);
  if (preprocess_signal(f, sa, a.ep, na.data())) throw InputError("--at: the signal at " + a.at + " is masked or flat");
  if (preprocess_signal(f, sb, a.ep, nb.data())) throw InputError("--with: the signal at " + a.with + " is masked or flat");
  hpv::write_image(plot_matrix(na.data(), nb.data(), f.T, a.with.empty(), a.ep.lines), a.output);
  return 0;
}

int run(int argc, char** argv) {
  Args a;
  CLI::App app{"simmat: temporal similarity of time-dependent fields (similarity matrices and lines, Sec. 3.1)"};
  app.require_subcommand(1);
  app.add_flag("-q,--quiet", a.quiet, "no progress output");
  hpv::add_version_flag(app, "simmat");
  auto* ex = app.add_subcommand("extract", "Tasks 1-4 for one shard of the signals");
  auto* me = app.add_subcommand("merge", "merge complete shards into one similarity file");
  auto* cl = app.add_subcommand("cluster", "Tasks 5-8: clusters, masters, links, volumes");
  auto* ru = app.add_subcommand("run", "extract + cluster in one process");
  auto* ma = app.add_subcommand("matrix", "draw one similarity matrix with its lines and signals");
  for (auto* c : {ex, ru, ma}) {
    c->add_option("field", a.input, "field: .h5[:/dataset] .nc .npy .raw[.gz] or synthetic:NAME?k=v")->required();
    add_extract_options(c, a);
    hpv::ReaderOptions& ro = a.fo.raw;
    c->add_option_function<std::string>("--dims", [&ro](const std::string& v) {
      auto d = hpv::parse_dims(v);
      if (!d) throw InputError("--dims: expected WxHxT with positive integers (got '" + v + "')");
      ro.dims = *d;
    }, "raw field dims WxHxT");
    c->add_option("--dtype", ro.dtype, "raw sample type u8|i16|u16|f32");
    c->add_option("--endian", ro.endian, "raw byte order little|big");
  }
  for (auto* c : {ex, me, cl, ru, ma}) {
    c->add_option("-o,--output", a.output, "output file")->required();
    c->add_flag("-q,--quiet", a.quiet, "no progress output");
  }
  for (auto* c : {ex, ru}) c->add_option("--stats", a.stats, "timings and counters as JSON");
  ex->add_option("--shard", a.shard, "I/N: the I-th of N contiguous ranges of signals (1-based)");
  me->add_option("parts", a.parts, "the parts of every shard")->required();
  cl->add_option("similarity", a.input, "sim.h5 from merge")->required();
  for (auto* c : {cl, ru}) {
    c->add_option("--min-lines", a.cp.min_lines, "lines a voxel needs to be clustered (default 1)");
    c->add_option("--min-size", a.cp.min_size, "smallest cluster in voxels (default 20)");
    c->add_option("--link-clusters", a.cp.link_clusters,
                  "Task 7 links among this many largest clusters, 0 = all pairs (default 100)")
        ->check(CLI::NonNegativeNumber);
    c->add_option("--labels-volume", a.labels_volume, "write the labels as an (x, y, t) volume (.h5/.vdb/.raw)");
    c->add_option("--field-volume", a.field_volume, "write the normalized field as an (x, y, t) volume");
    c->add_option("--labels-tf", a.labels_tf, "write a transfer function JSON for the labels volume");
  }
  ma->add_option("--at", a.at, "X,Y of the signal")->required();
  ma->add_option("--with", a.with, "X2,Y2 of the second signal (default: self-similarity)");
  hpv::parse_cli(app, argc, argv);
  if (ex->parsed()) return cmd_extract(a);
  if (me->parsed()) return cmd_merge(a);
  if (cl->parsed()) return cmd_cluster(a);
  if (ru->parsed()) return cmd_run(a);
  return cmd_matrix(a);
}

}  // namespace

int main(int argc, char** argv) { return hpv::run_tool("simmat", [&] { return run(argc, argv); }); }
