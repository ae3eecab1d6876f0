#include "simmat/extract.h"

#include <omp.h>

#include <chrono>

#include "core/error.h"
#include "core/progress.h"
#include "simmat/preprocess.h"

namespace hpv::simmat {

nlohmann::json params_json(const ExtractParams& p) {
  return {{"smooth", p.smooth},
          {"persistence", p.persistence},
          {"epsilon", p.lines.epsilon},
          {"min_length", p.lines.min_length},
          {"slope", {p.lines.slope_min, p.lines.slope_max}},
          {"embed", {p.lines.embed_m, p.lines.embed_tau}},
          {"theiler", p.lines.theiler},
          {"transition_nodes", p.lines.transition_nodes}};
}

ExtractParams params_from_json(const nlohmann::json& j, const std::string& where) {
  try {
    ExtractParams p;
    p.smooth = j.at("smooth");
    p.persistence = j.at("persistence");
    p.lines.epsilon = j.at("epsilon");
    p.lines.min_length = j.at("min_length");
    p.lines.slope_min = j.at("slope").at(0);
    p.lines.slope_max = j.at("slope").at(1);
    p.lines.embed_m = j.at("embed").at(0);
    p.lines.embed_tau = j.at("embed").at(1);
    p.lines.theiler = j.at("theiler");
    p.lines.transition_nodes = j.at("transition_nodes");
    return p;
  } catch (const std::exception& e) {
    throw InputError(where + ": malformed extraction parameters: " + e.what());
  }
}

void validate_params(const ExtractParams& p, int T, const std::string& where) {
  require(p.smooth >= 1 && p.smooth % 2 == 1, "--smooth", "must be an odd width >= 1");
  require(p.persistence >= 0 && p.persistence < 1, "--persistence", "must be in [0, 1)");
  require(p.lines.epsilon > 0, "--epsilon", "must be > 0");
  require(p.lines.min_length >= 0, "--min-length", "must be >= 0");
  require(p.lines.slope_min <= p.lines.slope_max, "--slope", "needs A <= B");
  require(p.lines.embed_m >= 1 && p.lines.embed_tau >= 1, "--embed", "needs m >= 1 and tau >= 1");
  require(p.lines.theiler >= 0, "--theiler", "must be >= 0");
  require(T >= p.smooth, where, "has " + std::to_string(T) + " time steps, fewer than the smoothing window " +
                                    std::to_string(p.smooth));
  require(state_count(T, p.lines) >= 2, where, "has " + std::to_string(T) +
                                                   " time steps, too few for the delay embedding (m-1)*tau+2");
}

void shard_range(std::uint64_t signals, int index, int count, std::uint64_t* s0, std::uint64_t* s1) {
  require(count >= 1 && index >= 1 && index <= count, "--shard",
          "expected I/N with 1 <= I <= N (got " + std::to_string(index) + "/" + std::to_string(count) + ")");
  *s0 = signals * std::uint64_t(index - 1) / std::uint64_t(count);
  *s1 = signals * std::uint64_t(index) / std::uint64_t(count);
}

std::uint8_t preprocess_signal(const Field& f, std::uint64_t s, const ExtractParams& p, float* out) {
  if (f.masked[s]) {
    std::fill(out, out + f.T, 0.f);
    return kMasked;
  }
  std::vector<double> sm = triangular_smooth(f.signal(s), f.T, p.smooth);
  return normalize_persistence(sm, p.persistence, out) ? 0 : kFlat;
}

std::int64_t neighbour(const SimData& d, std::uint64_t s, int dir) {
  const std::uint64_t x = s % d.W, y = (s / d.W) % d.H, z = s / (std::uint64_t(d.W) * d.H);
  if (dir == 0) return x + 1 < std::uint64_t(d.W) ? std::int64_t(s + 1) : -1;
  if (dir == 1) return y + 1 < std::uint64_t(d.H) ? std::int64_t(s + d.W) : -1;
  return z + 1 < std::uint64_t(d.D) ? std::int64_t(s + std::uint64_t(d.W) * d.H) : -1;
}

SimData extract(const Field& f, const ExtractParams& p, std::uint64_t s0, std::uint64_t s1, bool progress,
                ExtractStats* stats) {
  using Clock = std::chrono::steady_clock;
  validate_params(p, f.T, f.source);
  SimData d;
  d.T = f.T; d.D = f.D; d.H = f.H; d.W = f.W;
  d.s0 = s0; d.s1 = s1;
  d.ndir = f.D > 1 ? 3 : 2;
  const std::uint64_t n = s1 - s0, T = std::uint64_t(f.T);
  // Task 1 for the range and the neighbours it is compared with (up to one z-slab beyond).
  const std::uint64_t reach = f.D > 1 ? std::uint64_t(f.W) * f.H : f.W;
  const std::uint64_t e1 = std::min<std::uint64_t>(f.signals(), s1 + reach);
  auto t0 = Clock::now();
  std::vector<float> norm((e1 - s0) * T);
  std::vector<std::uint8_t> flags(e1 - s0);
#pragma omp parallel for schedule(dynamic, 16)
  for (std::int64_t k = 0; k < std::int64_t(e1 - s0); ++k)
    flags[k] = preprocess_signal(f, s0 + k, p, norm.data() + k * T);
  auto t1 = Clock::now();

  d.normalized.assign(norm.begin(), norm.begin() + n * T);
  d.flags.assign(flags.begin(), flags.begin() + n);
  d.self_count.assign(n * T, 0);
  d.cross_count.assign(n * d.ndir * T, 0);
  d.self_lines.assign(n, 0);
  d.self_longest.assign(n, 0.f);
  std::vector<PairStats> per_signal(n);
  hpv::Progress bar("simmat extract", n, progress);
  // Tasks 2-4: one task item per signal (its self matrix and its +axis cross matrices).
#pragma omp parallel for schedule(dynamic, 1)
  for (std::int64_t k = 0; k < std::int64_t(n); ++k) {
    const std::uint64_t s = s0 + k;
    PairStats& ps = per_signal[k];
    if (!flags[k]) {
      const float* a = norm.data() + k * T;
      auto self = similarity_lines(a, nullptr, f.T, true, p.lines, true, &ps);
      std::vector<std::uint16_t> cover(T, 0);
      add_coverage(self, cover);
      std::copy(cover.begin(), cover.end(), d.self_count.begin() + k * T);
      d.self_lines[k] = std::uint32_t(self.size());
      for (auto& l : self) d.self_longest[k] = std::max(d.self_longest[k], float(l.duration()));
      for (int dir = 0; dir < d.ndir; ++dir) {
        const std::int64_t nb = neighbour(d, s, dir);
        if (nb < 0 || flags[nb - s0]) continue;
        auto cross = similarity_lines(a, norm.data() + (nb - s0) * T, f.T, false, p.lines, true, &ps);
        std::vector<std::uint16_t> cc(T, 0);
        add_coverage(cross, cc);
        std::copy(cc.begin(), cc.end(), d.cross_count.begin() + (k * d.ndir + dir) * T);
      }
    }
    bar.advance();
  }
  auto t2 = Clock::now();
  if (stats) {
    stats->seconds_task1 = std::chrono::duration<double>(t1 - t0).count();
    stats->seconds_tasks234 = std::chrono::duration<double>(t2 - t1).count();
    stats->threads = omp_get_max_threads();
    for (auto& ps : per_signal) {
      stats->pairs.cells_total += ps.cells_total;
      stats->pairs.cells_computed += ps.cells_computed;
      stats->pairs.lines_traced += ps.lines_traced;
    }
  }
  return d;
}

}  // namespace hpv::simmat
