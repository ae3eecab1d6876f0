// The HDF5 artifacts of simmat (artifact.h conventions, atomic writes):
//   hpvkit.simparts/1    one shard of `simmat extract`: SimData for signals [s0, s1)
//   hpvkit.similarity/1  all signals: `simmat merge` of every shard, or an unsharded run
// Datasets: /normalized [n][T] f32, /flags [n] u8, /self_count [n][T] u16,
// /cross_count [n][ndir][T] u16, /self_lines [n] u32, /self_longest [n] f32.
// `parameters` holds {"extract": {...}, "field": {"T","D","H","W","variable"}, "signals": S} and,
// for parts, "shard": [I, N] and "range": [s0, s1]. Merging N parts writes exactly the datasets
// and parameters of the unsharded run.
#pragma once
#include <string>
#include <vector>

#include "io/artifact.h"
#include "simmat/extract.h"

namespace hpv::simmat {

inline constexpr const char* kPartsFormat = "hpvkit.simparts/1";
inline constexpr const char* kSimilarityFormat = "hpvkit.similarity/1";

struct SimHeader {
  ExtractParams params;
  std::string source, variable;
  int shard = 1, shards = 1;  // parts only
};

// shards == 0 writes a similarity artifact, else a part.
void write_simdata(const std::string& path, const SimData& d, const SimHeader& h, bool part);
// Reads a part or a similarity artifact (format checked); InputError for anything malformed,
// including datasets whose sizes do not match the header.
SimData read_simdata(const std::string& path, const std::string& format, SimHeader* h);

// Checks that the parts are the shards 1..N of one extraction (same field, parameters and N,
// each exactly once, complete) and concatenates them. InputError names the missing shard or the
// offending file.
SimData merge_parts(const std::vector<std::string>& paths, SimHeader* h);

}  // namespace hpv::simmat
