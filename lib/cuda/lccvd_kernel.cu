// Kernels and device storage of the lccvd slot arrays (lccvd_kernel.h).
#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <math_constants.h>

#include "cuda/cuda_check.cuh"
#include "cuda/lccvd_kernel.h"
#include "cuda/raycast_kernel.h"

namespace hpv::gpu {

namespace {

using lccvd::GroupSteps;
using lccvd::kWarpLanes;
using lccvd::SiteSummary;
using lccvd::Slot;
using lccvd::SlotArrays;
using lccvd::SlotCandidate;
using lccvd::Task;
using lccvd::TaskResult;

constexpr unsigned kFull = 0xffffffffu;
constexpr int kRefreshBlock = 256;           // refresh: one warp per site, 8 sites per block
constexpr int kGroupThreads = 32 * kWarpLanes;  // exchange: one block per group, one warp per item

__device__ double warp_sum(double x) {
  // The butterfly of lane_tree_sum (slot_arrays.h): lane l adds lane l ^ m's value.
  for (int m = kWarpLanes / 2; m >= 1; m /= 2) x += __shfl_xor_sync(kFull, x, m);
  return x;
}

__device__ double warp_max(double x) {
  for (int m = kWarpLanes / 2; m >= 1; m /= 2) x = hmax(x, __shfl_xor_sync(kFull, x, m));
  return x;
}

// refresh_slot_site with the point loops across the warp (same lane partials, same butterfly).
template <int D>
__device__ void refresh_warp(const SlotArrays<D>& v, std::uint32_t s, int lane) {
  Slot<D>* x = v.of(s);
  const std::uint32_t n = v.count[s];
  double* site = v.site + std::size_t(s) * D;
  double* sum = v.sum + std::size_t(s) * D;
  if (n == 0) {
    if (lane == 0) {
      v.radius[s] = 0;
      v.energy[s] = 0;
    }
    return;
  }
  double acc[D], pos[D];
  lccvd::lane_coordinate_sums(x, n, lane, acc);
  for (int a = 0; a < D; ++a) {
    double total = warp_sum(acc[a]);
    const double shift = lccvd::wrap_shift(v.geo, a, total, n);
    if (shift != 0) total = warp_sum(lccvd::lane_shift_axis(x, n, lane, a, shift));
    pos[a] = total / double(n);
    if (lane == 0) {
      sum[a] = total;
      site[a] = pos[a];
    }
  }
  double e, r2;
  lccvd::lane_energy(x, n, lane, pos, &e, &r2);
  e = warp_sum(e);
  r2 = warp_max(r2);
  if (lane == 0) {
    v.energy[s] = e;
    v.radius[s] = hsqrt(r2);
  }
}

// The sites whose version changed since their last refresh (SlotStore::refresh).
template <int D>
__global__ void refresh_kernel(SlotArrays<D> v, std::uint32_t* refreshed, std::uint32_t sites) {
  const std::uint32_t s = (blockIdx.x * blockDim.x + threadIdx.x) / kWarpLanes;
  if (s >= sites || refreshed[s] == v.version[s]) return;  // whole warps: uniform s
  const int lane = int(threadIdx.x % kWarpLanes);
  refresh_warp(v, s, lane);
  if (lane == 0) refreshed[s] = v.version[s];  // every lane read it before the shuffles above
}

// collect_slot_candidates across a team of T warps (this one is number q): the warps take
// chunks of 32 * kLaneBatch slots in turn and append each ballot's candidates at a shared
// counter. The order differs from the host twin's slot order; pair_swaps_and_moves does not
// depend on it (slot_arrays.h).
template <int D>
__device__ void team_collect(const SlotArrays<D>& v, std::uint32_t s, std::uint32_t n, const double* u, double sign,
                             double threshold, SlotCandidate* out, unsigned* counter, int q, int T, int lane) {
  const unsigned below = (1u << lane) - 1u;
  constexpr int B = lccvd::kLaneBatch;  // chunks tested before their ballots: loads in flight
  const std::uint32_t chunk = B * kWarpLanes;
  for (std::uint32_t base = std::uint32_t(q) * chunk; base < n; base += std::uint32_t(T) * chunk) {
    double p[B];
    bool take[B];
#pragma unroll
    for (int b = 0; b < B; ++b) {
      const std::uint32_t k = base + std::uint32_t(b * kWarpLanes + lane);
      p[b] = 0;
      take[b] = k < n && lccvd::is_candidate(v, s, k, u, sign, threshold, &p[b]);
    }
#pragma unroll
    for (int b = 0; b < B; ++b) {
      const unsigned mask = __ballot_sync(kFull, take[b]);
      if (mask == 0) continue;  // warp-uniform
      unsigned at = 0;
      if (lane == 0) at = atomicAdd(counter, unsigned(__popc(mask)));
      at = __shfl_sync(kFull, at, 0);
      if (take[b]) out[at + __popc(mask & below)] = SlotCandidate{p[b], base + std::uint32_t(b * kWarpLanes + lane)};
    }
  }
}

// close_gaps across the warp: each chunk of 32 slots is read before any of it is written, and
// a kept slot only moves down, so the compaction keeps the order and reads nothing overwritten.
template <int D>
__device__ void warp_close_gaps(const SlotArrays<D>& v, std::uint32_t s, std::uint32_t n, int lane) {
  Slot<D>* x = v.of(s);
  const unsigned below = (1u << lane) - 1u;
  std::uint32_t w = 0;
  for (std::uint32_t base = 0; base < n; base += kWarpLanes) {
    const std::uint32_t k = base + std::uint32_t(lane);
    Slot<D> y;
    bool keep = false;
    if (k < n) {
      y = x[k];
      keep = y.id != lccvd::kMovedOut;
    }
    const unsigned mask = __ballot_sync(kFull, keep);  // also orders the reads before the writes
    if (keep) x[w + __popc(mask & below)] = y;
    w += __popc(mask);
    __syncwarp();
  }
  if (lane == 0) v.count[s] = w;
}

// Sorts c[0, n), n <= 32, ascending by projection (ties: higher slot first, the reverse of
// `before`) across the warp: a bitonic network on one candidate per lane, the lanes past n
// padded below every candidate (projections of candidates are finite). Then the serial part
// takes the candidates from the arrays' ends instead of running heaps on them (slot_arrays.h:
// the same result), which is most of its work when only a few points are near the boundary.
__device__ void warp_sort_ascending(SlotCandidate* c, std::uint32_t n, int lane) {
  SlotCandidate x = std::uint32_t(lane) < n ? c[lane] : SlotCandidate{-CUDART_INF, 0xffffffffu};
  for (int size = 2; size <= kWarpLanes; size <<= 1)
    for (int stride = size / 2; stride > 0; stride >>= 1) {
      const SlotCandidate y{__shfl_xor_sync(kFull, x.p, stride), __shfl_xor_sync(kFull, x.slot, stride)};
      const bool keep_min = ((lane & stride) == 0) == ((lane & size) == 0);
      const bool y_below = lccvd::before(x, y);  // y sorts before x in ascending order
      if (keep_min == y_below) x = y;
    }
  const int pad = kWarpLanes - int(n);
  if (lane >= pad) c[lane - pad] = x;
}

// Switches of the exchange kernel, for the benchmark's same-run baseline only (every variant
// gives the same result): HPV_LCCVD_KERNEL=warp (one warp per running item, as the thesis's
// one lane per item but with the lanes sharing its loops), =heaps (no warp sort of up to 32
// candidates a side), =noteamsort (no team sort of larger candidate sets), =serialswaps (lane 0
// applies all swaps).
struct KernelVariant {
  bool teams = true, sort = true, team_sort = true, warp_swaps = true;
};

KernelVariant kernel_variant() {
  KernelVariant kv;
  if (const char* e = std::getenv("HPV_LCCVD_KERNEL")) {
    const std::string s(e);
    kv.teams = s.find("warp") == std::string::npos;
    kv.sort = s.find("heaps") == std::string::npos;
    kv.team_sort = s.find("noteamsort") == std::string::npos;
    kv.warp_swaps = s.find("serialswaps") == std::string::npos;
  }
  return kv;
}

// The n-th (0-based) set bit of m.
__device__ int nth_set_bit(unsigned m, int n) {
  for (int r = 0; r < n; ++r) m &= m - 1;
  return __ffs(int(m)) - 1;
}

// plan_pair across the warp. Sorted candidates: the swaps are counted by ballots (the first t
// whose two t-th largest candidates no longer gain; the same count as taking them one by one),
// then lane 0 plans the moves from where the swaps stopped. Heaps: lane 0 pops them. Every lane
// gets the plan, and the candidate arrays are final when it returns.
__device__ lccvd::PairPlan warp_plan_pair(SlotCandidate* ci, std::uint32_t hi, SlotCandidate* cj, std::uint32_t hj,
                                          double dist, std::uint32_t ni, std::uint32_t nj, std::uint32_t cmin,
                                          std::uint32_t cmax, bool sorted, int lane) {
  lccvd::PairPlan pl;
  if (sorted) {
    const std::uint32_t lim = min(hi, hj);
    std::uint32_t k = lim;
    for (std::uint32_t base = 0; base < lim; base += kWarpLanes) {
      const std::uint32_t t = base + std::uint32_t(lane);
      const bool gains = t < lim && lccvd::swap_gains(ci[hi - 1 - t].p, cj[hj - 1 - t].p, dist);
      const unsigned stop = __ballot_sync(kFull, !gains);
      if (stop) {  // warp-uniform
        k = base + std::uint32_t(__ffs(int(stop)) - 1);
        break;
      }
    }
    if (lane == 0) {
      lccvd::CandidateQueue qi(ci, hi - k, true), qj(cj, hj - k, true);
      pl.k = k;
      lccvd::plan_moves(qi, qj, dist, ni, nj, cmin, cmax, &pl);
    }
  } else if (lane == 0) {
    pl = lccvd::plan_pair(ci, hi, cj, hj, dist, ni, nj, cmin, cmax, false);
  }
  pl.k = __shfl_sync(kFull, pl.k, 0);
  pl.mi = __shfl_sync(kFull, pl.mi, 0);
  pl.mj = __shfl_sync(kFull, pl.mj, 0);
  pl.hi = __shfl_sync(kFull, pl.hi, 0);
  pl.hj = __shfl_sync(kFull, pl.hj, 0);
  __syncwarp();  // lane 0's heap pops are visible to the other lanes
  return pl;
}

// The k swaps across the warp (lane_swaps: lane l takes t = l, l + 32, ...): the lanes' sum
// changes added by the butterfly, as the host twin does; lane 0 adds them to the sums. serial
// (the variant's baseline): lane 0 runs all 32 lanes' shares, one after another.
template <int D>
__device__ void warp_swaps(const SlotArrays<D>& v, std::uint32_t i, std::uint32_t j, const lccvd::PairFrame<D>& f,
                           const SlotCandidate* ci, std::uint32_t ti, const SlotCandidate* cj, std::uint32_t tj,
                           std::uint32_t k, int lane, bool serial, lccvd::PairMoves<D>* m) {
  double di[D], dj[D], in_i, in_j;
  if (!serial) {
    lccvd::lane_swaps(v, i, j, f, ci, ti, cj, tj, k, m->old_i, m->old_j, lane, di, dj, &in_i, &in_j);
  } else {
    // Lane 0 computes every lane's share; lane l's part is then handed to lane l.
    for (int l = 0; l < kWarpLanes; ++l) {
      double pi[D] = {}, pj[D] = {}, ii = 0, jj = 0;
      if (lane == 0) lccvd::lane_swaps(v, i, j, f, ci, ti, cj, tj, k, m->old_i, m->old_j, l, pi, pj, &ii, &jj);
      for (int a = 0; a < D; ++a) {
        const double xi = __shfl_sync(kFull, pi[a], 0), xj = __shfl_sync(kFull, pj[a], 0);
        if (lane == l) {
          di[a] = xi;
          dj[a] = xj;
        }
      }
      ii = __shfl_sync(kFull, ii, 0);
      jj = __shfl_sync(kFull, jj, 0);
      if (lane == l) {
        in_i = ii;
        in_j = jj;
      }
    }
  }
  m->in_i = hmax(m->in_i, warp_max(in_i));
  m->in_j = hmax(m->in_j, warp_max(in_j));
  for (int a = 0; a < D; ++a) {
    const double si = warp_sum(di[a]), sj = warp_sum(dj[a]);
    if (lane == 0) {
      v.sum[std::size_t(i) * D + a] += si;
      v.sum[std::size_t(j) * D + a] += sj;
    }
  }
}

// One block per group. A step's items touch disjoint sites, so they run side by side, and
// __syncthreads() orders the steps (the thesis's lockstep). Most items of a step are stable or
// pruned, so the A items that run share the block's 32 warps: each gets a team of 32 / A warps
// whose lanes share the loops over the pair's points (the scans and the candidate collection);
// the team's first warp runs the serial part (lane 0: heaps, swaps, moves) and closes the gaps.
// The phases and their arithmetic are exchange_slot_pair's (slot_arrays.h), so the result is
// the host twin's bit for bit.
template <int D>
__global__ void __launch_bounds__(kGroupThreads) exchange_kernel(SlotArrays<D> v, const Task* tasks,
                                                                 const GroupSteps* groups, TaskResult* results,
                                                                 SlotCandidate* scratch, KernelVariant kv) {
  const int warp = int(threadIdx.x / kWarpLanes), lane = int(threadIdx.x % kWarpLanes);
  const GroupSteps g = groups[blockIdx.x];
  __shared__ unsigned s_run;                               // items of the step that run (bit per item)
  __shared__ unsigned s_sort;                              // network size of the team sorts (0: none)
  __shared__ double s_part[kWarpLanes][4];                 // per warp: P, Q, ri^2, rj^2 partial maxima
  __shared__ unsigned s_hi[kWarpLanes], s_hj[kWarpLanes];  // candidates collected per item
  for (std::uint32_t k = 0; k < g.steps; ++k) {
    if (threadIdx.x == 0) s_run = s_sort = 0;
    __syncthreads();  // the previous step is done
    const std::size_t first = (std::size_t(g.first) + k) * kWarpLanes;
    // Each warp prechecks its own item; the skipped ones are answered at once.
    const lccvd::TaskStatus pre = lccvd::task_precheck(v, tasks[first + warp]);
    if (lane == 0) {
      if (pre == lccvd::kTaskChanged) {
        s_hi[warp] = s_hj[warp] = 0;
        atomicOr(&s_run, 1u << warp);
      } else {
        TaskResult r;
        r.status = pre;
        results[first + warp] = r;
      }
    }
    __syncthreads();  // s_run is complete
    const unsigned run = s_run;
    if (run == 0) continue;  // block-uniform
    const int A = __popc(run), T = kv.teams ? kWarpLanes / A : 1, team = warp / T, q = warp % T;
    const bool member = team < A;  // the warps beyond A * T idle this step
    const int item = member ? nth_set_bit(run, team) : 0;
    const Task t = tasks[first + item];
    lccvd::PairFrame<D> f;
    f.dist = 0;
    double P = -1e300, Q = -1e300, ri2 = 0, rj2 = 0;
    if (member) {
      f = lccvd::pair_frame(v, t.i, t.j);
      if (f.dist > 0) {
        lccvd::lane_scan_site(v, t.i, f.u, 1.0, q * kWarpLanes + lane, &P, &ri2, T * kWarpLanes);
        lccvd::lane_scan_site(v, t.j, f.u, -1.0, q * kWarpLanes + lane, &Q, &rj2, T * kWarpLanes);
      }
      P = warp_max(P);
      Q = warp_max(Q);
      ri2 = warp_max(ri2);
      rj2 = warp_max(rj2);
      if (lane == 0) {
        s_part[warp][0] = P;
        s_part[warp][1] = Q;
        s_part[warp][2] = ri2;
        s_part[warp][3] = rj2;
      }
    }
    __syncthreads();  // the partial maxima are in
    lccvd::ExchangeScope scope;
    std::uint32_t ni = 0, nj = 0;
    SlotCandidate* ci = scratch + (std::size_t(blockIdx.x) * kWarpLanes + item) * 2 * v.cap;
    SlotCandidate* cj = ci + v.cap;
    if (member && f.dist > 0) {
      for (int w = team * T; w < team * T + T; ++w) {
        P = hmax(P, s_part[w][0]);
        Q = hmax(Q, s_part[w][1]);
        ri2 = hmax(ri2, s_part[w][2]);
        rj2 = hmax(rj2, s_part[w][3]);
      }
      ni = v.count[t.i];
      nj = v.count[t.j];
      scope = lccvd::exchange_scope(P, Q, f.dist, ni, nj, v.cmin, v.cmax);
      if (q == 0 && lane == 0) {  // nothing reads these radii again in this step
        v.radius[t.i] = hsqrt(ri2);
        v.radius[t.j] = hsqrt(rj2);
      }
      if (scope.any) {
        team_collect(v, t.i, ni, f.u, 1.0, scope.thr_i, ci, &s_hi[item], q, T, lane);
        team_collect(v, t.j, nj, f.u, -1.0, scope.thr_j, cj, &s_hj[item], q, T, lane);
      }
    }
    __syncthreads();  // the candidates are in memory and counted
    // More than 32 candidates on a side: the team sorts both sides with a bitonic network (one
    // lane 0 running heaps on them set the length of the whole step), the block's stages as
    // many as the largest network needs, __syncthreads() between them.
    const bool exchanging = member && f.dist > 0 && scope.any;
    const std::uint32_t hi = exchanging ? s_hi[item] : 0, hj = exchanging ? s_hj[item] : 0;
    const bool warp_sorted = exchanging && kv.sort && hi <= kWarpLanes && hj <= kWarpLanes;
    const bool team_sorted = exchanging && kv.team_sort && !warp_sorted;
    const std::uint32_t Pi = lccvd::next_pow2(hi), Pj = lccvd::next_pow2(hj);
    if (team_sorted && q == 0 && lane == 0) atomicMax(&s_sort, max(Pi, Pj));
    __syncthreads();  // s_sort is complete
    const std::uint32_t network = s_sort;
    for (std::uint32_t run = 2; run <= network; run *= 2)
      for (std::uint32_t j = run / 2; j >= 1; j /= 2) {
        if (team_sorted) {
          const std::uint32_t r0 = std::uint32_t(q * kWarpLanes + lane), stride = std::uint32_t(T * kWarpLanes);
          lccvd::bitonic_stage(ci, hi, Pi, run, j, r0, stride);
          lccvd::bitonic_stage(cj, hj, Pj, run, j, r0, stride);
        }
        __syncthreads();  // the stage's swaps are visible to the next stage
      }
    if (member && q == 0) {
      std::uint32_t changed = 0;
      if (exchanging) {
        const bool sorted = warp_sorted || team_sorted;
        if (warp_sorted) {
          warp_sort_ascending(ci, hi, lane);
          warp_sort_ascending(cj, hj, lane);
          __syncwarp();  // the sorted candidates are visible to lane 0
        }
        const lccvd::PairPlan pl = warp_plan_pair(ci, hi, cj, hj, f.dist, ni, nj, v.cmin, v.cmax, sorted, lane);
        lccvd::PairMoves<D> m = lccvd::start_moves(v, t.i, t.j, pl);  // every lane: the old positions
        changed = m.changed;
        if (changed) {
          if (pl.k > 0) warp_swaps(v, t.i, t.j, f, ci, hi, cj, hj, pl.k, lane, !kv.warp_swaps, &m);
          if (lane == 0) lccvd::apply_moves(v, t.i, t.j, f, ci, cj, pl, &m);
          __syncwarp();  // the swaps and lane 0's moves are visible to the compaction
          if (pl.mi) warp_close_gaps(v, t.i, ni, lane);
          if (pl.mj) warp_close_gaps(v, t.j, nj, lane);
          __syncwarp();
          if (lane == 0) lccvd::finish_pair(v, t.i, t.j, m);
        }
      }
      if (lane == 0) {
        TaskResult r;
        r.status = changed ? lccvd::kTaskChanged : lccvd::kTaskUnchanged;
        r.changed = changed;
        r.vi = v.version[t.i];
        r.vj = v.version[t.j];
        results[first + item] = r;
      }
    }
  }
}

std::uint32_t refresh_blocks(std::uint32_t sites) {
  return std::uint32_t((std::size_t(sites) * kWarpLanes + kRefreshBlock - 1) / kRefreshBlock);
}

// Page-locked host memory (cudaMallocHost), grown on demand: copies to and from it are
// asynchronous single DMAs, where pageable memory goes through a driver staging buffer with a
// synchronization per copy (a dozen per iteration of the exchange, thousands of iterations).
class PinnedBuffer {
 public:
  PinnedBuffer() = default;
  ~PinnedBuffer() {
    if (ptr_) cudaFreeHost(ptr_);
  }
  PinnedBuffer(const PinnedBuffer&) = delete;
  PinnedBuffer& operator=(const PinnedBuffer&) = delete;
  // At least `bytes` (grown by half again, contents not kept).
  char* reserve(std::size_t bytes) {
    if (bytes > bytes_) {
      if (ptr_) HPV_CUDA_CHECK(cudaFreeHost(ptr_));
      ptr_ = nullptr;
      bytes_ = 0;
      HPV_CUDA_CHECK(cudaMallocHost(&ptr_, bytes + bytes / 2));
      bytes_ = bytes + bytes / 2;
    }
    return static_cast<char*>(ptr_);
  }

 private:
  void* ptr_ = nullptr;
  std::size_t bytes_ = 0;
};

// Asynchronous copies between device buffers and consecutive ranges of a pinned buffer.
void copy_in(const DeviceBuffer& d, const char* host, std::size_t bytes) {
  if (bytes) HPV_CUDA_CHECK(cudaMemcpyAsync(d.get(), host, bytes, cudaMemcpyHostToDevice));
}
void copy_out(char* host, const DeviceBuffer& d, std::size_t bytes) {
  if (bytes) HPV_CUDA_CHECK(cudaMemcpyAsync(host, d.get(), bytes, cudaMemcpyDeviceToHost));
}

template <int D>
class CudaSlotStore final : public lccvd::SlotStore<D> {
 public:
  CudaSlotStore(std::uint32_t S, std::uint32_t cap, std::uint32_t cmin, std::uint32_t cmax, const lccvd::Geometry& geo)
      : S_(S),
        slots_(std::size_t(S) * cap * sizeof(Slot<D>), "the " + std::to_string(std::size_t(S) * cap) + " point slots"),
        count_(S * sizeof(std::uint32_t), "the site counts"),
        version_(S * sizeof(std::uint32_t), "the site versions"),
        sum_(std::size_t(S) * D * sizeof(double), "the site sums"),
        site_(std::size_t(S) * D * sizeof(double), "the site positions"),
        radius_(S * sizeof(double), "the site radii"),
        energy_(S * sizeof(double), "the site energies"),
        refreshed_(S * sizeof(std::uint32_t), "the refresh versions") {
    v_.slots = slots_.as<Slot<D>>();
    v_.count = count_.as<std::uint32_t>();
    v_.version = version_.as<std::uint32_t>();
    v_.sum = sum_.as<double>();
    v_.site = site_.as<double>();
    v_.radius = radius_.as<double>();
    v_.energy = energy_.as<double>();
    v_.cap = cap;
    v_.cmin = cmin;
    v_.cmax = cmax;
    v_.geo = geo;
    note_bytes();
  }

  void upload(const Slot<D>* slots, const SiteSummary& s, const std::vector<double>& sum) override {
    slots_.upload(slots, std::size_t(S_) * v_.cap * sizeof(Slot<D>));
    count_.upload(s.count.data(), S_ * sizeof(std::uint32_t));
    version_.upload(s.version.data(), S_ * sizeof(std::uint32_t));
    site_.upload(s.site.data(), std::size_t(S_) * D * sizeof(double));
    radius_.upload(s.radius.data(), S_ * sizeof(double));
    sum_.upload(sum.data(), std::size_t(S_) * D * sizeof(double));
    HPV_CUDA_CHECK(cudaMemset(refreshed_.get(), 0xff, refreshed_.size()));  // kNeverRefreshed
  }

  void download_slots(Slot<D>* slots, std::vector<std::uint32_t>* count) override {
    count->resize(S_);
    slots_.download(slots, std::size_t(S_) * v_.cap * sizeof(Slot<D>));
    count_.download(count->data(), S_ * sizeof(std::uint32_t));
  }

  void refresh(SiteSummary* out) override {
    std::vector<TaskResult> none;
    step({}, {}, &none, out);
  }

  // Uploads, the exchange kernel, the refresh and the read-back in the default stream, through
  // pinned staging, with one synchronization.
  void step(const std::vector<Task>& tasks, const std::vector<GroupSteps>& groups, std::vector<TaskResult>* results,
            SiteSummary* out) override {
    const bool exchange = !tasks.empty() && !groups.empty();
    // With an exchange every entry is overwritten by the read-back below: no fill first (1.6 MB
    // per iteration early in the 24576 x 1500 row).
    if (exchange) results->resize(tasks.size());
    else results->assign(tasks.size(), TaskResult());
    const std::size_t task_b = tasks.size() * sizeof(Task), group_b = groups.size() * sizeof(GroupSteps);
    if (exchange) {
      reserve(&tasks_, task_b, "the task items");
      reserve(&results_, tasks.size() * sizeof(TaskResult), "the task results");
      reserve(&groups_, group_b, "the group steps");
      reserve(&scratch_, groups.size() * kWarpLanes * 2 * std::size_t(v_.cap) * sizeof(SlotCandidate),
              "the candidate scratch");
      char* in = staged_in_.reserve(task_b + group_b);
      std::memcpy(in, tasks.data(), task_b);
      std::memcpy(in + task_b, groups.data(), group_b);
      copy_in(tasks_, in, task_b);
      copy_in(groups_, in + task_b, group_b);
      HPV_CUDA_CHECK(cudaEventRecord(started_.e));
      exchange_kernel<D><<<std::uint32_t(groups.size()), kGroupThreads>>>(
          v_, tasks_.as<Task>(), groups_.as<GroupSteps>(), results_.as<TaskResult>(), scratch_.as<SlotCandidate>(),
          variant_);
      HPV_CUDA_CHECK(cudaGetLastError());
      HPV_CUDA_CHECK(cudaEventRecord(finished_.e));
    }
    refresh_kernel<D><<<refresh_blocks(S_), kRefreshBlock>>>(v_, refreshed_.as<std::uint32_t>(), S_);
    HPV_CUDA_CHECK(cudaGetLastError());
    // Read back: the results, then the summary's arrays, one after the other in the pinned buffer.
    const std::size_t result_b = exchange ? tasks.size() * sizeof(TaskResult) : 0;
    const std::size_t site_b = std::size_t(S_) * D * sizeof(double), per_b = std::size_t(S_) * sizeof(double),
                      u32_b = std::size_t(S_) * sizeof(std::uint32_t);
    char* o = staged_out_.reserve(result_b + site_b + 2 * per_b + 2 * u32_b);
    char* at = o;
    copy_out(at, results_, result_b);
    copy_out(at += result_b, site_, site_b);
    copy_out(at += site_b, radius_, per_b);
    copy_out(at += per_b, energy_, per_b);
    copy_out(at += per_b, count_, u32_b);
    copy_out(at += u32_b, version_, u32_b);
    HPV_CUDA_CHECK(cudaStreamSynchronize(0));
    if (exchange) {
      float ms = 0;
      HPV_CUDA_CHECK(cudaEventElapsedTime(&ms, started_.e, finished_.e));
      kernel_seconds_ += double(ms) * 1e-3;
    }
    out->site.resize(std::size_t(S_) * D);
    out->radius.resize(S_);
    out->energy.resize(S_);
    out->count.resize(S_);
    out->version.resize(S_);
    at = o;
    std::memcpy(results->data(), at, result_b);
    std::memcpy(out->site.data(), at += result_b, site_b);
    std::memcpy(out->radius.data(), at += site_b, per_b);
    std::memcpy(out->energy.data(), at += per_b, per_b);
    std::memcpy(out->count.data(), at += per_b, u32_b);
    std::memcpy(out->version.data(), at += u32_b, u32_b);
  }

  std::uint64_t peak_bytes() const override { return peak_; }
  double kernel_seconds() const override { return kernel_seconds_; }

 private:
  // Grows a buffer to at least `bytes` (by half again, so that growth is rare).
  void reserve(DeviceBuffer* b, std::size_t bytes, const char* what) {
    if (b->size() >= bytes) return;
    *b = DeviceBuffer();  // free first: the peak is the new size, not old + new
    *b = DeviceBuffer(bytes + bytes / 2, what);
    note_bytes();
  }
  void note_bytes() {
    const std::uint64_t now = slots_.size() + count_.size() + version_.size() + sum_.size() + site_.size() +
                              radius_.size() + energy_.size() + refreshed_.size() + tasks_.size() + results_.size() + groups_.size() +
                              scratch_.size();
    peak_ = std::max(peak_, now);
  }

  std::uint32_t S_;
  DeviceBuffer slots_, count_, version_, sum_, site_, radius_, energy_, refreshed_;
  DeviceBuffer tasks_, results_, groups_, scratch_;
  PinnedBuffer staged_in_, staged_out_;
  SlotArrays<D> v_;
  KernelVariant variant_ = kernel_variant();
  CudaEvent started_, finished_;
  double kernel_seconds_ = 0;
  std::uint64_t peak_ = 0;
};

}  // namespace

template <int D>
std::unique_ptr<lccvd::SlotStore<D>> make_lccvd_store(std::uint32_t sites, std::uint32_t cap, std::uint32_t cmin,
                                                      std::uint32_t cmax, const lccvd::Geometry& geo) {
  return std::make_unique<CudaSlotStore<D>>(sites, cap, cmin, cmax, geo);
}

void device_memory(std::uint64_t* free_bytes, std::uint64_t* total_bytes) {
  std::size_t f = 0, t = 0;
  HPV_CUDA_CHECK(cudaMemGetInfo(&f, &t));
  *free_bytes = f;
  *total_bytes = t;
}

template std::unique_ptr<lccvd::SlotStore<2>> make_lccvd_store<2>(std::uint32_t, std::uint32_t, std::uint32_t,
                                                                  std::uint32_t, const lccvd::Geometry&);
template std::unique_ptr<lccvd::SlotStore<3>> make_lccvd_store<3>(std::uint32_t, std::uint32_t, std::uint32_t,
                                                                  std::uint32_t, const lccvd::Geometry&);

}  // namespace hpv::gpu
