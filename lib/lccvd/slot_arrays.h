// The slot arrays of the GPU path (thesis Sec. 3.2.2 B, "points are stored in an array with
// c_max elements or slots") and the per-thread code that runs on them. Compiled by the host
// compiler too: exchange_slots.cpp runs the same functions on the host (tests), and
// lib/cuda/lccvd_kernel.cu runs their phases with each running task item on a team of warps,
// the loops over a site's points across the team's lanes.
//
// Site s owns the slots [s * cap, (s + 1) * cap), cap = c_max: count[s] points first, then free
// slots (count[s] is the thesis's free slot index). A point traded for a free slot leaves a gap
// (its slot marked kMovedOut); the gaps are closed by one pass over the site's slots right after
// the exchange (the thesis closes them on the next pass over the array; closing them at once
// keeps every scan a plain loop over [0, count)).
//
// The exchange of one pair follows exchange_pair (exchange.cpp) and decides with the same rules
// (exchange_rule.h); the candidates are taken largest projection first from binary heaps (as in
// Balzer et al. 2009) instead of fully sorted, so only the points that move are ordered.
#pragma once
#include <cstddef>
#include <cstdint>

#include "core/hd.h"
#include "lccvd/exchange_rule.h"
#include "lccvd/geometry.h"
#include "lccvd/slot.h"

namespace hpv::lccvd {

constexpr std::uint32_t kNoSite = 0xffffffffu;     // empty task item; no stability record
constexpr std::uint32_t kMovedOut = 0xffffffffu;   // slot id of a gap left by a moved point
constexpr int kWarpLanes = 32;                     // task items per group and step
constexpr int kLaneBatch = 4;                      // points a lane loads per round of a scan

// Raw pointers to the arrays of S sites (host or device memory).
template <int D>
struct SlotArrays {
  Slot<D>* slots = nullptr;          // S * cap
  std::uint32_t* count = nullptr;    // S: points held (free slot index)
  double* sum = nullptr;             // S * D: coordinate sums
  double* site = nullptr;            // S * D: positions (means)
  double* radius = nullptr;          // S: bound on the distance to the farthest point
  std::uint32_t* version = nullptr;  // S: changes whenever the site's points change
  double* energy = nullptr;          // S: sum |x - s|^2 of the last refresh
  std::uint32_t cap = 0, cmin = 0, cmax = 0;
  Geometry geo;
  HPV_HD Slot<D>* of(std::uint32_t s) const { return slots + std::size_t(s) * cap; }
};

// One site exchange directive: the pair (i, j), i < j, and the versions of its stability record
// (kNoSite: none). i == kNoSite: an empty item.
struct Task {
  std::uint32_t i = kNoSite, j = kNoSite, vi = kNoSite, vj = kNoSite;
};

enum TaskStatus : std::uint32_t { kTaskEmpty = 0, kTaskStable, kTaskPruned, kTaskUnchanged, kTaskChanged };

// What a task item did; kTaskUnchanged carries the versions for a new stability record.
struct TaskResult {
  std::uint32_t status = kTaskEmpty, changed = 0, vi = 0, vj = 0;
};

struct SlotCandidate {
  double p;
  std::uint32_t slot;
};

// Heap order: larger projection first, ties by lower slot (the CPU's sort order).
HPV_HD bool before(const SlotCandidate& a, const SlotCandidate& b) {
  return a.p > b.p || (a.p == b.p && a.slot < b.slot);
}

HPV_HD void sift_down(SlotCandidate* h, std::uint32_t n, std::uint32_t k) {
  for (;;) {
    std::uint32_t best = k;
    const std::uint32_t l = 2 * k + 1, r = l + 1;
    if (l < n && before(h[l], h[best])) best = l;
    if (r < n && before(h[r], h[best])) best = r;
    if (best == k) return;
    const SlotCandidate t = h[k];
    h[k] = h[best];
    h[best] = t;
    k = best;
  }
}

HPV_HD void make_heap(SlotCandidate* h, std::uint32_t n) {
  for (std::uint32_t k = n / 2; k-- > 0;) sift_down(h, n, k);
}

// Moves the first candidate of the heap h[0, n) to h[n - 1]; the heap is then h[0, n - 1).
HPV_HD void pop_heap(SlotCandidate* h, std::uint32_t n) {
  const SlotCandidate t = h[0];
  h[0] = h[n - 1];
  h[n - 1] = t;
  sift_down(h, n - 1, 0);
}

// The reductions over a site's points are written for a warp: lane l takes the points
// k = l, l + 32, ... and the 32 partial results are combined by the butterfly of
// lane_tree_sum. The GPU runs one lane per thread (lccvd_kernel.cu, __shfl_xor_sync); the host
// twin runs the lanes one after another and the same butterfly, so that both sum in the same
// order and give the same bits (the kernel is built without multiply-add contraction).
// Maxima do not depend on the order; sums do.

// The butterfly of a warp's xor-shuffle sum: after the step with mask m lane l holds
// p[l] + p[l ^ m]; every lane ends with the same total, lane 0's is returned.
inline double lane_tree_sum(double* p) {
  for (int m = kWarpLanes / 2; m >= 1; m /= 2) {
    double q[kWarpLanes];
    for (int l = 0; l < kWarpLanes; ++l) q[l] = p[l] + p[l ^ m];
    for (int l = 0; l < kWarpLanes; ++l) p[l] = q[l];
  }
  return p[0];
}

// Lane `lane`'s coordinate sums of points x[0, n).
template <int D>
HPV_HD void lane_coordinate_sums(const Slot<D>* x, std::uint32_t n, int lane, double* acc) {
  for (int a = 0; a < D; ++a) acc[a] = 0;
  for (std::uint32_t k = std::uint32_t(lane); k < n; k += kWarpLanes)
    for (int a = 0; a < D; ++a) acc[a] += x[k].x[a];
}

// Moves lane `lane`'s points by `shift` along axis a; returns their new coordinate sum on a.
template <int D>
HPV_HD double lane_shift_axis(Slot<D>* x, std::uint32_t n, int lane, int a, double shift) {
  double acc = 0;
  for (std::uint32_t k = std::uint32_t(lane); k < n; k += kWarpLanes) {
    x[k].x[a] = float(double(x[k].x[a]) + shift);
    acc += x[k].x[a];
  }
  return acc;
}

// Lane `lane`'s energy sum |x - site|^2 and largest squared distance.
template <int D>
HPV_HD void lane_energy(const Slot<D>* x, std::uint32_t n, int lane, const double* site, double* e, double* r2) {
  double E = 0, R = 0;
  for (std::uint32_t k = std::uint32_t(lane); k < n; k += kWarpLanes) {
    double d2 = 0;
    for (int a = 0; a < D; ++a) {
      const double d = double(x[k].x[a]) - site[a];
      d2 += d * d;
    }
    E += d2;
    R = hmax(R, d2);
  }
  *e = E;
  *r2 = R;
}

// Where a site's mean lies outside a periodic box, the shift by whole box lengths that brings it
// back (0: none); the site moves back with its points (as refresh_sites in exchange.cpp).
HPV_HD double wrap_shift(const Geometry& geo, int a, double sum, std::uint32_t n) {
  const double c = sum / double(n);
  const double w = geo.wrap(a, c);
  return w != c ? w - c : 0.0;
}

// Exact sum, position, radius and energy of site s (the host twin of the kernel's
// refresh_warp): lane partials combined by lane_tree_sum.
template <int D>
void refresh_slot_site(const SlotArrays<D>& v, std::uint32_t s) {
  Slot<D>* x = v.of(s);
  const std::uint32_t n = v.count[s];
  double* site = v.site + std::size_t(s) * D;
  double* sum = v.sum + std::size_t(s) * D;
  if (n == 0) {
    v.radius[s] = 0;
    v.energy[s] = 0;
    return;
  }
  double part[D][kWarpLanes];
  for (int l = 0; l < kWarpLanes; ++l) {
    double acc[D];
    lane_coordinate_sums(x, n, l, acc);
    for (int a = 0; a < D; ++a) part[a][l] = acc[a];
  }
  for (int a = 0; a < D; ++a) {
    double total = lane_tree_sum(part[a]);
    const double shift = wrap_shift(v.geo, a, total, n);
    if (shift != 0) {
      double moved[kWarpLanes];
      for (int l = 0; l < kWarpLanes; ++l) moved[l] = lane_shift_axis(x, n, l, a, shift);
      total = lane_tree_sum(moved);
    }
    sum[a] = total;
    site[a] = total / double(n);
  }
  double e[kWarpLanes], r2 = 0;
  for (int l = 0; l < kWarpLanes; ++l) {
    double rl = 0;
    lane_energy(x, n, l, site, &e[l], &rl);
    r2 = hmax(r2, rl);
  }
  v.energy[s] = lane_tree_sum(e);
  v.radius[s] = hsqrt(r2);
}

template <int D>
HPV_HD double slot_site_distance(const SlotArrays<D>& v, std::uint32_t i, std::uint32_t j) {
  double d2 = 0;
  for (int a = 0; a < D; ++a) {
    const double d = v.geo.delta(a, v.site[std::size_t(i) * D + a], v.site[std::size_t(j) * D + a]);
    d2 += d * d;
  }
  return hsqrt(d2);
}

template <int D>
HPV_HD PairFrame<D> pair_frame(const SlotArrays<D>& v, std::uint32_t i, std::uint32_t j) {
  return pair_frame_between<D>(v.geo, v.site + std::size_t(i) * D, v.site + std::size_t(j) * D);
}

// Projection of x onto u relative to c, and (r2) the squared distance of x from c.
template <int D>
HPV_HD double slot_projection(const Slot<D>& x, const double* c, const double* u, double* r2) {
  double p = 0, q = 0;
  for (int a = 0; a < D; ++a) {
    const double d = double(x.x[a]) - c[a];
    p += d * u[a];
    q += d * d;
  }
  *r2 = q;
  return p;
}

// Largest projection (times sign) onto u of the points of site s that lane `lane` of `lanes`
// takes (k = lane, lane + lanes, ...), and their largest squared radius (-1e300 and 0 for none).
// Maxima do not depend on the order, so any number of lanes gives the same result: the host
// twin runs 32 lanes, the kernel a team of warps.
template <int D>
HPV_HD void lane_scan_site(const SlotArrays<D>& v, std::uint32_t s, const double* u, double sign, int lane,
                           double* pmax, double* r2max, int lanes = kWarpLanes) {
  const Slot<D>* x = v.of(s);
  const double* c = v.site + std::size_t(s) * D;
  const std::uint32_t n = v.count[s], stride = std::uint32_t(lanes);
  double P = -1e300, R = 0;
  // kLaneBatch points per lane and round: their loads are independent, so a warp has that many
  // in flight (one at a time left the kernel waiting on memory latency).
  for (std::uint32_t base = std::uint32_t(lane); base < n; base += kLaneBatch * stride) {
    Slot<D> xs[kLaneBatch];
    for (int b = 0; b < kLaneBatch; ++b) {  // all loads first
      const std::uint32_t k = base + std::uint32_t(b) * stride;
      if (k < n) xs[b] = x[k];
    }
    for (int b = 0; b < kLaneBatch; ++b) {
      if (base + std::uint32_t(b) * stride >= n) break;
      double r2;
      const double p = slot_projection(xs[b], c, u, &r2);
      P = hmax(P, sign * p);
      R = hmax(R, r2);
    }
  }
  *pmax = P;
  *r2max = R;
}

// Whether point k of site s projects (times sign) above `threshold`; its projection in *p.
template <int D>
HPV_HD bool is_candidate(const SlotArrays<D>& v, std::uint32_t s, std::uint32_t k, const double* u, double sign,
                         double threshold, double* p) {
  double r2;
  *p = sign * slot_projection(v.of(s)[k], v.site + std::size_t(s) * D, u, &r2);
  return *p > threshold;
}

// The points of s projecting (times sign) above `threshold`, in slot order, into out[0, return).
// (The kernel collects them in another order; pair_swaps_and_moves takes them in the strict
// order of `before`, so the order they arrive in does not change what it does.)
template <int D>
std::uint32_t collect_slot_candidates(const SlotArrays<D>& v, std::uint32_t s, const double* u, double sign,
                                      double threshold, SlotCandidate* out) {
  std::uint32_t n = 0;
  for (std::uint32_t k = 0; k < v.count[s]; ++k) {
    double p;
    if (is_candidate(v, s, k, u, sign, threshold, &p)) out[n++] = SlotCandidate{p, k};
  }
  return n;
}

template <int D>
HPV_HD Slot<D> shifted_slot(Slot<D> x, const double* shift, double sign) {
  for (int a = 0; a < D; ++a)
    if (shift[a] != 0) x.x[a] = float(double(x.x[a]) + sign * shift[a]);
  return x;
}

template <int D>
HPV_HD double slot_distance(const Slot<D>& x, const double* s) {
  double d2 = 0;
  for (int a = 0; a < D; ++a) {
    const double d = double(x.x[a]) - s[a];
    d2 += d * d;
  }
  return hsqrt(d2);
}

// Moves the m points in the slots named by c[0, m) from site `from` to the free slots of `to`,
// re-imaged by sign * shift; the slots left behind are marked kMovedOut (close_gaps removes
// them). Updates the sums and the farthest incoming point's distance from `to`'s old position.
template <int D>
HPV_HD void move_out_slots(const SlotArrays<D>& v, std::uint32_t from, std::uint32_t to, const SlotCandidate* c,
                           std::uint32_t m, const double* shift, double sign, const double* old_to, double* in_to) {
  Slot<D>* src = v.of(from);
  Slot<D>* dst = v.of(to);
  double* sf = v.sum + std::size_t(from) * D;
  double* st = v.sum + std::size_t(to) * D;
  for (std::uint32_t t = 0; t < m; ++t) {
    Slot<D>& x = src[c[t].slot];
    const Slot<D> x2 = shifted_slot(x, shift, sign);
    for (int a = 0; a < D; ++a) {
      sf[a] -= x.x[a];
      st[a] += x2.x[a];
    }
    *in_to = hmax(*in_to, slot_distance(x2, old_to));
    dst[v.count[to]++] = x2;
    x.id = kMovedOut;
  }
}

// Closes the gaps of site s's n slots, keeping the order (host twin of the kernel's warp
// compaction, which keeps it too).
template <int D>
void close_gaps(const SlotArrays<D>& v, std::uint32_t s, std::uint32_t n) {
  Slot<D>* x = v.of(s);
  std::uint32_t w = 0;
  for (std::uint32_t k = 0; k < n; ++k)
    if (x[k].id != kMovedOut) x[w++] = x[k];
  v.count[s] = w;
}

// What the serial part of a pair exchange decided and did (pair_swaps_and_moves).
template <int D>
struct PairMoves {
  std::uint32_t changed = 0, mi = 0, mj = 0;
  double old_i[D], old_j[D], in_i = 0, in_j = 0;  // old positions; farthest incoming points
};

HPV_HD std::uint32_t next_pow2(std::uint32_t x) {
  std::uint32_t p = 1;
  while (p < x) p *= 2;
  return p;
}

// One stage of a bitonic network that sorts c[0, h) ascending (the reverse of `before`), as
// thread r0 of `stride` threads (the kernel's team; the host test runs it with one). P: the next
// power of two >= h; stage (k, j): k the size of the runs being merged, j the comparator
// distance. j = k/2 is the "flip" that compares mirrored positions, so every comparator puts
// the smaller one at the lower index; the positions past h then hold a virtual +infinity, and a
// comparator reaching one is a no-op: nothing beyond h is read or written.
HPV_HD void bitonic_stage(SlotCandidate* c, std::uint32_t h, std::uint32_t P, std::uint32_t k, std::uint32_t j,
                          std::uint32_t r0, std::uint32_t stride) {
  if (k > P) return;  // this array is sorted already
  for (std::uint32_t r = r0; r < P / 2; r += stride) {
    std::uint32_t lo, hi;
    if (j == k / 2) {
      const std::uint32_t base = (r / j) * k, off = r % j;
      lo = base + off;
      hi = base + k - 1 - off;
    } else {
      lo = (r / j) * 2 * j + r % j;
      hi = lo + j;
    }
    if (hi >= h) continue;
    const SlotCandidate a = c[lo], b = c[hi];
    if (before(a, b)) {  // a is the larger: they swap
      c[lo] = b;
      c[hi] = a;
    }
  }
}

// The whole network on one thread (host tests).
inline void bitonic_sort_ascending(SlotCandidate* c, std::uint32_t h) {
  const std::uint32_t P = next_pow2(h);
  for (std::uint32_t k = 2; k <= P; k *= 2)
    for (std::uint32_t j = k / 2; j >= 1; j /= 2) bitonic_stage(c, h, P, k, j, 0, 1);
}

// The candidates of one side, taken largest first (the order of `before`): from a binary heap
// over c[0, h) (any order in), or from c[0, h) sorted ascending, whose end is the next. Either
// way the taken ones end up in c[h, t) ascending, the first taken last: a heap pop moves the
// top to the heap's end, as heap sort does, and a sorted array has it there already. So both
// leave the same array behind and pair_swaps_and_moves does the same with either.
struct CandidateQueue {
  SlotCandidate* c;
  std::uint32_t h;
  bool sorted;
  HPV_HD CandidateQueue(SlotCandidate* c_, std::uint32_t h_, bool sorted_) : c(c_), h(h_), sorted(sorted_) {
    if (!sorted) make_heap(c, h);
  }
  HPV_HD double top() const { return sorted ? c[h - 1].p : c[0].p; }
  HPV_HD void pop() {
    if (!sorted) pop_heap(c, h);
    --h;
  }
};

// What the serial part of a pair exchange decides: k swaps, then m_i free-slot moves from i or
// m_j from j; h_i, h_j candidates stay untaken (the taken ones are at c[h, t), the first taken
// last: CandidateQueue).
struct PairPlan {
  std::uint32_t k = 0, mi = 0, mj = 0, hi = 0, hj = 0;
};

// The free-slot moves after the swaps, candidates largest first: from i while they gain, else
// from j, both within [c_min, c_max] (exchange_pair's rules). ni, nj: the counts before.
HPV_HD void plan_moves(CandidateQueue& qi, CandidateQueue& qj, double dist, std::uint32_t ni, std::uint32_t nj,
                       std::uint32_t cmin, std::uint32_t cmax, PairPlan* pl) {
  while (qi.h > 0 && move_gains(qi.top(), dist, ni, nj, pl->mi, cmin, cmax)) {
    qi.pop();
    ++pl->mi;
  }
  if (pl->mi == 0)
    while (qj.h > 0 && move_gains(qj.top(), dist, nj, ni, pl->mj, cmin, cmax)) {
      qj.pop();
      ++pl->mj;
    }
  pl->hi = qi.h;
  pl->hj = qj.h;
}

// The decisions one candidate after another: ci[0, hi) and cj[0, hj) in any order (heaps) or,
// with `sorted`, ascending by projection (ties: higher slot first; the reverse of `before`).
// Swaps while they gain, then the moves.
HPV_HD PairPlan plan_pair(SlotCandidate* ci, std::uint32_t hi, SlotCandidate* cj, std::uint32_t hj, double dist,
                          std::uint32_t ni, std::uint32_t nj, std::uint32_t cmin, std::uint32_t cmax, bool sorted) {
  PairPlan pl;
  CandidateQueue qi(ci, hi, sorted), qj(cj, hj, sorted);
  while (qi.h > 0 && qj.h > 0 && swap_gains(qi.top(), qj.top(), dist)) {
    qi.pop();
    qj.pop();
    ++pl.k;
  }
  plan_moves(qi, qj, dist, ni, nj, cmin, cmax, &pl);
  return pl;
}

// Lane `lane`'s share of the k swaps, t = lane, lane + 32, ...: the t-th taken candidates of the
// two sides (ci[ti - 1 - t], cj[tj - 1 - t]) trade sites. The swaps touch distinct slots, so the
// lanes run side by side in the kernel; the coordinate-sum changes of the lane go to di, dj
// (the lanes' parts are added by the butterfly, in the same order on the host and the GPU), its
// farthest incoming points from the old positions to *in_i, *in_j.
template <int D>
HPV_HD void lane_swaps(const SlotArrays<D>& v, std::uint32_t i, std::uint32_t j, const PairFrame<D>& f,
                       const SlotCandidate* ci, std::uint32_t ti, const SlotCandidate* cj, std::uint32_t tj,
                       std::uint32_t k, const double* old_i, const double* old_j, int lane, double* di, double* dj,
                       double* in_i, double* in_j) {
  Slot<D>* pi = v.of(i);
  Slot<D>* pj = v.of(j);
  for (int a = 0; a < D; ++a) di[a] = dj[a] = 0;
  *in_i = *in_j = 0;
  for (std::uint32_t t = std::uint32_t(lane); t < k; t += kWarpLanes) {
    Slot<D>& x = pi[ci[ti - 1 - t].slot];
    Slot<D>& y = pj[cj[tj - 1 - t].slot];
    const Slot<D> x2 = shifted_slot(x, f.shift, 1.0), y2 = shifted_slot(y, f.shift, -1.0);
    for (int a = 0; a < D; ++a) {
      di[a] += double(y2.x[a]) - double(x.x[a]);
      dj[a] += double(x2.x[a]) - double(y.x[a]);
    }
    x = y2;
    y = x2;
    *in_i = hmax(*in_i, slot_distance(y2, old_i));
    *in_j = hmax(*in_j, slot_distance(x2, old_j));
  }
}

// The serial part's bookkeeping before any point moves: the pair's old positions and counts.
template <int D>
HPV_HD PairMoves<D> start_moves(const SlotArrays<D>& v, std::uint32_t i, std::uint32_t j, const PairPlan& pl) {
  PairMoves<D> m;
  m.mi = pl.mi;
  m.mj = pl.mj;
  m.changed = 2 * pl.k + pl.mi + pl.mj;
  for (int a = 0; a < D; ++a) {
    m.old_i[a] = v.site[std::size_t(i) * D + a];
    m.old_j[a] = v.site[std::size_t(j) * D + a];
  }
  return m;
}

// The moves of a plan, after its swaps: the moved candidates are c[h, t - k) (taken after the
// swaps). Only one side moves.
template <int D>
HPV_HD void apply_moves(const SlotArrays<D>& v, std::uint32_t i, std::uint32_t j, const PairFrame<D>& f,
                        const SlotCandidate* ci, const SlotCandidate* cj, const PairPlan& pl, PairMoves<D>* m) {
  move_out_slots(v, i, j, ci + pl.hi, pl.mi, f.shift, 1.0, m->old_j, &m->in_j);
  move_out_slots(v, j, i, cj + pl.hj, pl.mj, f.shift, -1.0, m->old_i, &m->in_i);
}

// The serial part of a pair exchange on the host, once the candidates are collected (see
// plan_pair for their order): decides, applies the swaps lane by lane as the kernel's warp
// does, and moves the points (gaps left for close_gaps). ni, nj: the counts before.
template <int D>
PairMoves<D> pair_swaps_and_moves(const SlotArrays<D>& v, std::uint32_t i, std::uint32_t j, const PairFrame<D>& f,
                                  std::uint32_t ni, std::uint32_t nj, SlotCandidate* ci, std::uint32_t hi,
                                  SlotCandidate* cj, std::uint32_t hj, bool sorted = false) {
  const PairPlan pl = plan_pair(ci, hi, cj, hj, f.dist, ni, nj, v.cmin, v.cmax, sorted);
  PairMoves<D> m = start_moves(v, i, j, pl);
  if (m.changed == 0) return m;
  if (pl.k > 0) {
    double di[D][kWarpLanes], dj[D][kWarpLanes];
    for (int l = 0; l < kWarpLanes; ++l) {
      double part_i[D], part_j[D], in_i, in_j;
      lane_swaps(v, i, j, f, ci, hi, cj, hj, pl.k, m.old_i, m.old_j, l, part_i, part_j, &in_i, &in_j);
      for (int a = 0; a < D; ++a) {
        di[a][l] = part_i[a];
        dj[a][l] = part_j[a];
      }
      m.in_i = hmax(m.in_i, in_i);
      m.in_j = hmax(m.in_j, in_j);
    }
    for (int a = 0; a < D; ++a) {
      v.sum[std::size_t(i) * D + a] += lane_tree_sum(di[a]);
      v.sum[std::size_t(j) * D + a] += lane_tree_sum(dj[a]);
    }
  }
  apply_moves(v, i, j, f, ci, cj, pl, &m);
  return m;
}

// After the gaps are closed: the new means, radius bounds and versions of the pair.
template <int D>
HPV_HD void finish_pair(const SlotArrays<D>& v, std::uint32_t i, std::uint32_t j, const PairMoves<D>& m) {
  double* si = v.site + std::size_t(i) * D;
  double* sj = v.site + std::size_t(j) * D;
  const double* sum_i = v.sum + std::size_t(i) * D;
  const double* sum_j = v.sum + std::size_t(j) * D;
  double mvi = 0, mvj = 0;
  for (int a = 0; a < D; ++a) {
    if (v.count[i] > 0) si[a] = sum_i[a] / double(v.count[i]);
    if (v.count[j] > 0) sj[a] = sum_j[a] / double(v.count[j]);
    mvi += (si[a] - m.old_i[a]) * (si[a] - m.old_i[a]);
    mvj += (sj[a] - m.old_j[a]) * (sj[a] - m.old_j[a]);
  }
  v.radius[i] = hmax(v.radius[i], m.in_i) + hsqrt(mvi);
  v.radius[j] = hmax(v.radius[j], m.in_j) + hsqrt(mvj);
  ++v.version[i];
  ++v.version[j];
}

// Whether task t is skipped before its points are read: stable (its record's versions are the
// sites' current ones) or pruned (bounding-sphere criterion at the current state).
template <int D>
HPV_HD TaskStatus task_precheck(const SlotArrays<D>& v, const Task& t) {
  if (t.i == kNoSite) return kTaskEmpty;
  if (t.vi != kNoSite && t.vi == v.version[t.i] && t.vj == v.version[t.j]) return kTaskStable;
  if (!bounds_allow_exchange(slot_site_distance(v, t.i, t.j), v.radius[t.i], v.radius[t.j], v.count[t.i],
                             v.count[t.j], v.cmin, v.cmax))
    return kTaskPruned;
  return kTaskChanged;  // to be run
}

// One pair with the sites fixed, on the host (the kernel's exchange_kernel runs the same
// phases with the point loops across a team of warps). ci, cj: scratch for c_max candidates each.
// Returns the number of points that changed site.
template <int D>
std::uint32_t exchange_slot_pair(const SlotArrays<D>& v, std::uint32_t i, std::uint32_t j, SlotCandidate* ci,
                                 SlotCandidate* cj) {
  const PairFrame<D> f = pair_frame(v, i, j);
  if (!(f.dist > 0)) return 0;  // coincident sites: no exchange can gain with sites fixed
  double P = -1e300, Q = -1e300, ri2 = 0, rj2 = 0;
  for (int l = 0; l < kWarpLanes; ++l) {
    double p, r2;
    lane_scan_site(v, i, f.u, 1.0, l, &p, &r2);
    P = hmax(P, p);
    ri2 = hmax(ri2, r2);
    lane_scan_site(v, j, f.u, -1.0, l, &p, &r2);
    Q = hmax(Q, p);
    rj2 = hmax(rj2, r2);
  }
  v.radius[i] = hsqrt(ri2);
  v.radius[j] = hsqrt(rj2);
  const std::uint32_t ni = v.count[i], nj = v.count[j];
  const ExchangeScope scope = exchange_scope(P, Q, f.dist, ni, nj, v.cmin, v.cmax);
  if (!scope.any) return 0;
  const std::uint32_t hi = collect_slot_candidates(v, i, f.u, 1.0, scope.thr_i, ci);
  const std::uint32_t hj = collect_slot_candidates(v, j, f.u, -1.0, scope.thr_j, cj);
  const PairMoves<D> m = pair_swaps_and_moves(v, i, j, f, ni, nj, ci, hi, cj, hj);
  if (m.changed == 0) return 0;
  if (m.mi) close_gaps(v, i, ni);
  if (m.mj) close_gaps(v, j, nj);
  finish_pair(v, i, j, m);
  return m.changed;
}

// One task item on the host: the stability and bounding-sphere criteria, then the exchange.
template <int D>
TaskResult run_task(const SlotArrays<D>& v, const Task& t, SlotCandidate* ci, SlotCandidate* cj) {
  TaskResult r;
  r.status = task_precheck(v, t);
  if (r.status != kTaskChanged) return r;
  r.changed = exchange_slot_pair(v, t.i, t.j, ci, cj);
  r.status = r.changed ? kTaskChanged : kTaskUnchanged;
  r.vi = v.version[t.i];
  r.vj = v.version[t.j];
  return r;
}

}  // namespace hpv::lccvd
