// The slot arrays of the GPU path (thesis Sec. 3.2.2 B, "points are stored in an array with
// c_max elements or slots") and the per-thread code that runs on them. Compiled by the host
// compiler too: exchange_slots.cpp runs the same functions on the host (tests), and
// lib/cuda/lccvd_kernel.cu runs them one task item per thread of a warp.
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

// Exact sum, position, radius and energy of site s; a site that left a periodic box is moved
// back by whole box lengths with its points (as refresh_sites in exchange.cpp).
template <int D>
HPV_HD void refresh_slot_site(const SlotArrays<D>& v, std::uint32_t s) {
  Slot<D>* x = v.of(s);
  const std::uint32_t n = v.count[s];
  double* site = v.site + std::size_t(s) * D;
  double* sum = v.sum + std::size_t(s) * D;
  if (n == 0) {
    v.radius[s] = 0;
    v.energy[s] = 0;
    return;
  }
  double acc[D];
  for (int a = 0; a < D; ++a) acc[a] = 0;
  for (std::uint32_t k = 0; k < n; ++k)
    for (int a = 0; a < D; ++a) acc[a] += x[k].x[a];
  for (int a = 0; a < D; ++a) {
    const double c = acc[a] / double(n);
    const double w = v.geo.wrap(a, c);
    if (w != c) {
      const double shift = w - c;
      acc[a] = 0;
      for (std::uint32_t k = 0; k < n; ++k) {
        x[k].x[a] = float(double(x[k].x[a]) + shift);
        acc[a] += x[k].x[a];
      }
    }
    sum[a] = acc[a];
    site[a] = acc[a] / double(n);
  }
  double e = 0, r2 = 0;
  for (std::uint32_t k = 0; k < n; ++k) {
    double d2 = 0;
    for (int a = 0; a < D; ++a) {
      const double d = double(x[k].x[a]) - site[a];
      d2 += d * d;
    }
    e += d2;
    r2 = hmax(r2, d2);
  }
  v.energy[s] = e;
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

// Largest projection (times sign) of site s's points onto u, and the largest squared radius.
template <int D>
HPV_HD void scan_slot_site(const SlotArrays<D>& v, std::uint32_t s, const double* u, double sign, double* pmax,
                           double* r2max) {
  const Slot<D>* x = v.of(s);
  const double* c = v.site + std::size_t(s) * D;
  double P = -1e300, R = 0;
  for (std::uint32_t k = 0; k < v.count[s]; ++k) {
    double p = 0, r2 = 0;
    for (int a = 0; a < D; ++a) {
      const double d = double(x[k].x[a]) - c[a];
      p += d * u[a];
      r2 += d * d;
    }
    P = hmax(P, sign * p);
    R = hmax(R, r2);
  }
  *pmax = P;
  *r2max = R;
}

// The points of s projecting (times sign) above `threshold`, as a heap in out[0, return).
template <int D>
HPV_HD std::uint32_t collect_slot_candidates(const SlotArrays<D>& v, std::uint32_t s, const double* u, double sign,
                                             double threshold, SlotCandidate* out) {
  const Slot<D>* x = v.of(s);
  const double* c = v.site + std::size_t(s) * D;
  std::uint32_t n = 0;
  for (std::uint32_t k = 0; k < v.count[s]; ++k) {
    double p = 0;
    for (int a = 0; a < D; ++a) p += (double(x[k].x[a]) - c[a]) * u[a];
    p *= sign;
    if (p > threshold) out[n++] = SlotCandidate{p, k};
  }
  make_heap(out, n);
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
// re-imaged by sign * shift, then closes the gaps. Updates the sums and the farthest incoming
// point's distance from `to`'s old position.
template <int D>
HPV_HD void move_slots(const SlotArrays<D>& v, std::uint32_t from, std::uint32_t to, const SlotCandidate* c,
                       std::uint32_t m, const double* shift, double sign, const double* old_to, double* in_to) {
  if (m == 0) return;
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
  std::uint32_t w = 0;
  for (std::uint32_t k = 0; k < v.count[from]; ++k)
    if (src[k].id != kMovedOut) src[w++] = src[k];
  v.count[from] = w;
}

// One pair with the sites fixed: swaps while they gain, then free-slot moves, both within
// [c_min, c_max] (see exchange_pair); then the new means, radius bounds and versions.
// ci, cj: scratch for c_max candidates each. Returns the number of points that changed site.
template <int D>
HPV_HD std::uint32_t exchange_slot_pair(const SlotArrays<D>& v, std::uint32_t i, std::uint32_t j, SlotCandidate* ci,
                                        SlotCandidate* cj) {
  double* si = v.site + std::size_t(i) * D;
  double* sj = v.site + std::size_t(j) * D;
  double u[D], shift[D], d2 = 0;
  for (int a = 0; a < D; ++a) {
    const double delta = v.geo.delta(a, si[a], sj[a]);
    shift[a] = (sj[a] - si[a]) - delta;  // frame of i -> frame of j
    u[a] = delta;
    d2 += delta * delta;
  }
  const double dist = hsqrt(d2);
  if (!(dist > 0)) return 0;  // coincident sites: no exchange can gain with sites fixed
  for (int a = 0; a < D; ++a) u[a] /= dist;
  double P, Q, ri2, rj2;
  scan_slot_site(v, i, u, 1.0, &P, &ri2);
  scan_slot_site(v, j, u, -1.0, &Q, &rj2);
  v.radius[i] = hsqrt(ri2);
  v.radius[j] = hsqrt(rj2);
  const std::uint32_t ni = v.count[i], nj = v.count[j];
  const ExchangeScope scope = exchange_scope(P, Q, dist, ni, nj, v.cmin, v.cmax);
  if (!scope.any) return 0;
  std::uint32_t hi = collect_slot_candidates(v, i, u, 1.0, scope.thr_i, ci);
  std::uint32_t hj = collect_slot_candidates(v, j, u, -1.0, scope.thr_j, cj);
  const std::uint32_t ti = hi, tj = hj;  // taken candidates end up in c[h, t), best last
  std::uint32_t k = 0;
  while (hi > 0 && hj > 0 && swap_gains(ci[0].p, cj[0].p, dist)) {
    pop_heap(ci, hi--);
    pop_heap(cj, hj--);
    ++k;
  }
  std::uint32_t mi = 0, mj = 0;
  while (hi > 0 && move_gains(ci[0].p, dist, ni, nj, mi, v.cmin, v.cmax)) {
    pop_heap(ci, hi--);
    ++mi;
  }
  if (mi == 0)
    while (hj > 0 && move_gains(cj[0].p, dist, nj, ni, mj, v.cmin, v.cmax)) {
      pop_heap(cj, hj--);
      ++mj;
    }
  const std::uint32_t changed = 2 * k + mi + mj;
  if (changed == 0) return 0;
  double old_i[D], old_j[D];
  for (int a = 0; a < D; ++a) {
    old_i[a] = si[a];
    old_j[a] = sj[a];
  }
  double in_i = 0, in_j = 0;  // farthest incoming point from the old positions
  Slot<D>* pi = v.of(i);
  Slot<D>* pj = v.of(j);
  double* sum_i = v.sum + std::size_t(i) * D;
  double* sum_j = v.sum + std::size_t(j) * D;
  // The t-th taken candidate sits at c[t_total - 1 - t]; the first k of each side swap.
  for (std::uint32_t t = 0; t < k; ++t) {
    Slot<D>& x = pi[ci[ti - 1 - t].slot];
    Slot<D>& y = pj[cj[tj - 1 - t].slot];
    const Slot<D> x2 = shifted_slot(x, shift, 1.0), y2 = shifted_slot(y, shift, -1.0);
    for (int a = 0; a < D; ++a) {
      sum_i[a] += double(y2.x[a]) - double(x.x[a]);
      sum_j[a] += double(x2.x[a]) - double(y.x[a]);
    }
    x = y2;
    y = x2;
    in_i = hmax(in_i, slot_distance(y2, old_i));
    in_j = hmax(in_j, slot_distance(x2, old_j));
  }
  // The moved candidates: c[h, t - k) (those taken after the swaps).
  move_slots(v, i, j, ci + hi, mi, shift, 1.0, old_j, &in_j);
  move_slots(v, j, i, cj + hj, mj, shift, -1.0, old_i, &in_i);
  double mvi = 0, mvj = 0;
  for (int a = 0; a < D; ++a) {
    if (v.count[i] > 0) si[a] = sum_i[a] / double(v.count[i]);
    if (v.count[j] > 0) sj[a] = sum_j[a] / double(v.count[j]);
    mvi += (si[a] - old_i[a]) * (si[a] - old_i[a]);
    mvj += (sj[a] - old_j[a]) * (sj[a] - old_j[a]);
  }
  v.radius[i] = hmax(v.radius[i], in_i) + hsqrt(mvi);
  v.radius[j] = hmax(v.radius[j], in_j) + hsqrt(mvj);
  ++v.version[i];
  ++v.version[j];
  return changed;
}

// One task item: the stability and bounding-sphere criteria at the current state, then the
// exchange.
template <int D>
HPV_HD TaskResult run_task(const SlotArrays<D>& v, const Task& t, SlotCandidate* ci, SlotCandidate* cj) {
  TaskResult r;
  if (t.i == kNoSite) return r;
  if (t.vi != kNoSite && t.vi == v.version[t.i] && t.vj == v.version[t.j]) {
    r.status = kTaskStable;
    return r;
  }
  if (!bounds_allow_exchange(slot_site_distance(v, t.i, t.j), v.radius[t.i], v.radius[t.j], v.count[t.i],
                             v.count[t.j], v.cmin, v.cmax)) {
    r.status = kTaskPruned;
    return r;
  }
  r.changed = exchange_slot_pair(v, t.i, t.j, ci, cj);
  r.status = r.changed ? kTaskChanged : kTaskUnchanged;
  r.vi = v.version[t.i];
  r.vj = v.version[t.j];
  return r;
}

}  // namespace hpv::lccvd
