// The "hpvkit.sites/1" artifact, in H5MD layout so that H5MD readers (MDAnalysis, VMD's plugin)
// open it as a trajectory of "sites" particles:
//   /h5md                                  version [1,1], author/creator groups (H5MD 1.1)
//   /particles/sites/position/value        [T,S,D] float64, with step [T] int64 and time [T] float64
//   /particles/sites/capacity/value        [T,S] uint32, points per site (with step/time)
//   /particles/sites/assignment/value      [T,N] uint32, site of every point (optional)
//   /particles/sites/box                   dimension, boundary ("periodic"/"none"), edges [D], offset [D]
//   /observables/lccvd/<name>/value        [T] per-frame convergence statistics (energy,
//                                          energy_initial, iterations, exchanged, seconds, ...)
//   root attributes                        hpvkit_format/version, tool, parameters, inputs, created_utc
//                                          (io/artifact.h), plus "frame_stats" (JSON array)
// Written through AtomicPath: a killed run leaves no file under the target name.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "io/artifact.h"
#include "lccvd/lccvd.h"

namespace hpv::lccvd {

inline constexpr const char* kSitesFormat = "hpvkit.sites/1";

class SitesWriter {
 public:
  // T frames of S sites in `dim` dimensions for N points.
  SitesWriter(const std::string& path, const ArtifactInfo& info, const Box& box, int dim, std::size_t T,
              std::size_t S, std::size_t N, bool with_assignment);
  ~SitesWriter();
  void write_frame(std::size_t t, const Frame& frame, const StepResult& r);
  void commit();  // closes the file and renames it into place

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct SitesFile {
  int dim = 3;
  Box box;
  std::size_t frames = 0, sites = 0;
  std::vector<std::vector<double>> position;        // per frame S*D
  std::vector<std::vector<std::uint32_t>> capacity;  // per frame S
  std::vector<std::int64_t> step;
  ArtifactInfo info;
};

// Reads an hpvkit.sites/1 artifact (InputError for anything else).
SitesFile read_sites(const std::string& path);

}  // namespace hpv::lccvd
