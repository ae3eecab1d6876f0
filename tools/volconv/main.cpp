// volconv: converts a volume between the formats hpvkit reads and writes (README "Inputs").
//   volconv INPUT -o OUTPUT.{h5,vdb,raw} [reader options] [-q]
// Reads with load_volume (any input, including synthetic:NAME?k=v) and writes with save_volume
// as an "hpvkit.volume/1" artifact: .h5 (dataset /volume), .vdb (float grid "density" of the
// physical values) or .raw (stored samples + "<path>.json" sidecar).
#include <chrono>
#include <cstdio>
#include <string>

#include "common/cli.h"
#include "common/volume_options.h"
#include "core/error.h"
#include "core/volume.h"
#include "io/artifact.h"
#include "io/atomic_file.h"
#include "io/volume_io.h"

namespace {

using hpv::InputError;
using Clock = std::chrono::steady_clock;

struct Args {
  std::string input;
  std::string output;
  hpv::ReaderOptions reader;
  bool quiet = false;
};


int run(int argc, char** argv) {
  Args a;
  CLI::App app{"volconv: convert a volume to .h5, .vdb or .raw (an hpvkit.volume/1 artifact)"};
  app.add_option("input", a.input, "volume file, or synthetic:NAME?k=v")->required();
  app.add_option("-o,--output", a.output, "output volume: .h5/.hdf5, .vdb or .raw")->required();
  app.add_flag("-q,--quiet", a.quiet, "no progress output");
  hpv::add_reader_options(app, a.reader);
  hpv::add_version_flag(app, "volconv");
  hpv::parse_cli(app, argc, argv);

  // Check the output format before the (possibly long) load.
  const std::string ext = hpv::path_extension(a.output);
  if (ext != ".h5" && ext != ".hdf5" && ext != ".vdb" && ext != ".raw")
    throw InputError(a.output + ": unsupported volume format '" + ext + "' (use .h5, .vdb or .raw)");

  auto t0 = Clock::now();
  hpv::AnyVolume vol = hpv::load_volume(a.input, a.reader);
  const double t_load = std::chrono::duration<double>(Clock::now() - t0).count();

  hpv::ArtifactInfo info;
  info.format = hpv::kVolumeFormat;
  info.tool = "volconv";
  info.parameters = {{"output", a.output}, {"reader", hpv::reader_options_json(a.reader)}};
  info.inputs = {a.input};

  auto t1 = Clock::now();
  hpv::save_volume(vol, a.output, info);
  const double t_save = std::chrono::duration<double>(Clock::now() - t1).count();

  if (!a.quiet) {
    const hpv::Grid& g = hpv::grid_of(vol);
    std::fprintf(stderr, "volconv: %s -> %s (%dx%dx%d %s, %.3f s load, %.3f s write)\n", a.input.c_str(),
                 a.output.c_str(), g.dims[0], g.dims[1], g.dims[2], hpv::dtype_name(hpv::dtype_of(vol)), t_load,
                 t_save);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return hpv::run_tool("volconv", [&] { return run(argc, argv); });
}
