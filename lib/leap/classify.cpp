#include "leap/classify.h"

#include <algorithm>

#include "leap/leap_volume.h"

namespace hpv::leap {

std::uint64_t mark_candidates(Buffer<std::uint8_t>& m, const Dims& d, int guard, int threads, bool box_faces) {
  dilate_bit(m, d, mask::kFeature, mask::kTmpA, guard - 1, threads);
  std::uint64_t count = 0;
  std::uint8_t* M = m.data();
  const std::ptrdiff_t n = std::ptrdiff_t(m.size());
  const long nx = d[0], ny = d[1], nz = d[2], g = guard;
  // Inside the box by more than G voxels along `a` (index c of n).
  auto deep = [g](long c, long n_) { return c >= g && c <= n_ - 1 - g; };
#pragma omp parallel for schedule(static) reduction(+ : count) num_threads(threads)
  for (std::ptrdiff_t v = 0; v < n; ++v) {
    bool cand = !(M[v] & mask::kTmpA);
    if (box_faces && cand) cand = deep(v % nx, nx) && deep((v / nx) % ny, ny) && deep(v / (nx * ny), nz);
    M[v] = std::uint8_t((M[v] & ~(mask::kTmpA | mask::kCandidate)) | (cand ? mask::kCandidate : 0));
    count += cand;
  }
  return count;
}

namespace {

// The slot of a label in the sorted list of leap regions, or -1; remembers the last answer
// (labels come in long runs).
struct RegionLookup {
  const std::vector<std::uint32_t>& roots;
  std::uint32_t last_label = 0xFFFFFFFFu;
  long last_slot = -1;
  long operator()(std::uint32_t label) {
    if (label != last_label) {
      last_label = label;
      auto it = std::lower_bound(roots.begin(), roots.end(), label);
      last_slot = (it != roots.end() && *it == label) ? long(it - roots.begin()) : -1;
    }
    return last_slot;
  }
};

}  // namespace

ClassifyResult classify_and_assemble(Buffer<std::uint8_t>& m, const Buffer<std::uint32_t>& steps,
                                     const Buffer<std::uint32_t>& labels, const Dims& d, int guard,
                                     std::vector<std::uint16_t>& q, int threads) {
  ClassifyResult r;
  std::uint8_t* M = m.data();
  const std::uint32_t* S = steps.data();
  const std::uint32_t* L = labels.data();
  const std::ptrdiff_t n = std::ptrdiff_t(m.size());
  const int nthreads = thread_count(threads);
  // Leap voxels, their statistics and their regions (each thread lists the roots it sees).
  std::vector<std::vector<std::uint32_t>> seen(nthreads);
  std::uint64_t leaps = 0, max_steps = 0, sum_steps = 0;
#pragma omp parallel num_threads(nthreads) reduction(+ : leaps, sum_steps) reduction(max : max_steps)
  {
    auto& mine = seen[omp_get_thread_num()];
#pragma omp for schedule(static)
    for (std::ptrdiff_t v = 0; v < n; ++v) {
      M[v] &= std::uint8_t(~(mask::kLeap | mask::kGuard));
      if ((M[v] & mask::kCandidate) && S[v] >= std::uint32_t(kLeapStepsPerReference)) {
        M[v] |= mask::kLeap;
        ++leaps;
        sum_steps += S[v];
        max_steps = std::max<std::uint64_t>(max_steps, S[v]);
        if (mine.empty() || mine.back() != L[v]) mine.push_back(L[v]);
      }
    }
  }
  r.leap_voxels = leaps;
  r.sum_steps = sum_steps;
  r.max_steps = std::uint32_t(max_steps);
  std::vector<std::uint32_t> roots;
  for (auto& s : seen) roots.insert(roots.end(), s.begin(), s.end());
  std::sort(roots.begin(), roots.end());
  roots.erase(std::unique(roots.begin(), roots.end()), roots.end());
  r.regions_with_leaps = roots.size();
  if (roots.empty()) return r;  // nothing to change: no leap voxel, so no guard voxel either

  // Guard voxels: within Chebyshev distance G of a leap voxel, not leap themselves.
  dilate_bit(m, d, mask::kLeap, mask::kGuard, guard, threads);
  // Region means over every voxel of the leap regions (integer sums: exact and deterministic).
  const std::size_t nr = roots.size();
  std::vector<std::uint64_t> sum(nr, 0), cnt(nr, 0);
  std::uint64_t guards = 0;
  const std::uint16_t* Q = q.data();
#pragma omp parallel num_threads(nthreads) reduction(+ : guards)
  {
    std::vector<std::uint64_t> my_sum(nr, 0), my_cnt(nr, 0);
    RegionLookup slot_of{roots};
#pragma omp for schedule(static)
    for (std::ptrdiff_t v = 0; v < n; ++v) {
      if ((M[v] & mask::kGuard) && (M[v] & mask::kLeap)) M[v] &= std::uint8_t(~mask::kGuard);
      guards += (M[v] & mask::kGuard) != 0;
      const long s = slot_of(L[v]);
      if (s >= 0) {
        my_sum[s] += Q[v];
        ++my_cnt[s];
      }
    }
#pragma omp critical(leap_region_sums)
    for (std::size_t s = 0; s < nr; ++s) {
      sum[s] += my_sum[s];
      cnt[s] += my_cnt[s];
    }
  }
  r.guard_voxels = guards;
  std::vector<std::uint16_t> mean(nr);
  for (std::size_t s = 0; s < nr; ++s) mean[s] = std::uint16_t((sum[s] + cnt[s] / 2) / cnt[s]);
  // The integrated voxels.
  std::uint16_t* out = q.data();
#pragma omp parallel num_threads(nthreads)
  {
    RegionLookup slot_of{roots};
#pragma omp for schedule(static)
    for (std::ptrdiff_t v = 0; v < n; ++v) {
      if (M[v] & mask::kLeap) out[v] = std::uint16_t(kLeapBit | S[v]);
      else if (M[v] & mask::kGuard) out[v] = mean[slot_of(L[v])];
    }
  }
  return r;
}

}  // namespace hpv::leap
