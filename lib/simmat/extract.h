// Tasks 1-4 over a field (or one shard of it): per signal the normalized signal, the number of
// filtered self-similarity lines covering each time step, and the same for the cross-similarity
// with each +axis spatial neighbour. This is what merge concatenates and cluster reads.
#pragma once
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "simmat/field.h"
#include "simmat/lines.h"

namespace hpv::simmat {

struct ExtractParams {
  int smooth = 5;            // --smooth: triangular window width (odd)
  double persistence = 0.1;  // --persistence: fraction of the range an extremum must exceed
  LineParams lines;
};
nlohmann::json params_json(const ExtractParams& p);
ExtractParams params_from_json(const nlohmann::json& j, const std::string& where);
// InputError naming the option for out-of-range values; `T` checks the window against the data.
void validate_params(const ExtractParams& p, int T, const std::string& where);

enum SignalFlag : std::uint8_t { kMasked = 1, kFlat = 2 };

// The similarity data of signals [s0, s1) of a field with dims (W, H, D) and T steps.
struct SimData {
  int T = 0, D = 1, H = 1, W = 1;
  std::uint64_t s0 = 0, s1 = 0;
  int ndir = 2;                          // +x, +y (and +z for 3-D fields)
  std::vector<float> normalized;         // [s1-s0][T]
  std::vector<std::uint8_t> flags;       // [s1-s0]
  std::vector<std::uint16_t> self_count; // [s1-s0][T]
  std::vector<std::uint16_t> cross_count;  // [s1-s0][ndir][T]; 0 where the neighbour is missing
  std::vector<std::uint32_t> self_lines;   // [s1-s0]: filtered self-similarity lines
  std::vector<float> self_longest;         // [s1-s0]: duration of the longest of them
  std::uint64_t signals() const { return std::uint64_t(D) * H * W; }
};

// Timing and counters of an extraction (for --stats and the benchmark).
struct ExtractStats {
  double seconds_task1 = 0, seconds_tasks234 = 0;
  PairStats pairs;
  int threads = 1;
};

// The signal range of shard `index` (1-based) of `count`: contiguous and balanced.
void shard_range(std::uint64_t signals, int index, int count, std::uint64_t* s0, std::uint64_t* s1);

// Runs Tasks 1-4 for signals [s0, s1) in parallel; results do not depend on the thread count.
SimData extract(const Field& f, const ExtractParams& p, std::uint64_t s0, std::uint64_t s1,
                bool progress, ExtractStats* stats = nullptr);

// Task 1 for one signal: returns the flags, fills out[T].
std::uint8_t preprocess_signal(const Field& f, std::uint64_t s, const ExtractParams& p, float* out);

// Offsets of the +axis neighbours; -1 where signal s has none in that direction.
std::int64_t neighbour(const SimData& d, std::uint64_t s, int dir);

}  // namespace hpv::simmat
