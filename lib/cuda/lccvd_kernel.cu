// Kernels and device storage of the lccvd slot arrays (lccvd_kernel.h).
#include <algorithm>
#include <string>
#include <vector>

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

template <int D>
__global__ void refresh_kernel(SlotArrays<D> v, std::uint32_t sites) {
  const std::uint32_t s = (blockIdx.x * blockDim.x + threadIdx.x) / kWarpLanes;
  if (s < sites) refresh_warp(v, s, int(threadIdx.x % kWarpLanes));  // whole warps: uniform s
}

// collect_slot_candidates across the warp: ballots keep the slot order.
template <int D>
__device__ std::uint32_t warp_collect(const SlotArrays<D>& v, std::uint32_t s, std::uint32_t n, const double* u,
                                      double sign, double threshold, SlotCandidate* out, int lane) {
  std::uint32_t m = 0;
  const unsigned below = (1u << lane) - 1u;
  constexpr int B = lccvd::kLaneBatch;  // chunks tested before their ballots: loads in flight
  for (std::uint32_t base = 0; base < n; base += B * kWarpLanes) {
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
      if (take[b]) out[m + __popc(mask & below)] = SlotCandidate{p[b], base + std::uint32_t(b * kWarpLanes + lane)};
      m += __popc(mask);
    }
  }
  return m;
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

// exchange_slot_pair (slot_arrays.h) with the scans, the candidate collection and the gap
// closing across the warp; lane 0 runs the serial part (heaps, swaps, moves) and the finish.
// Every lane computes the same frame, scope and counts, so the control flow is uniform.
template <int D>
__device__ std::uint32_t exchange_pair_warp(const SlotArrays<D>& v, std::uint32_t i, std::uint32_t j,
                                            SlotCandidate* ci, SlotCandidate* cj, int lane) {
  const lccvd::PairFrame<D> f = lccvd::pair_frame(v, i, j);
  if (!(f.dist > 0)) return 0;
  double P, Q, ri2, rj2;
  lccvd::lane_scan_site(v, i, f.u, 1.0, lane, &P, &ri2);
  lccvd::lane_scan_site(v, j, f.u, -1.0, lane, &Q, &rj2);
  P = warp_max(P);
  Q = warp_max(Q);
  ri2 = warp_max(ri2);
  rj2 = warp_max(rj2);
  const std::uint32_t ni = v.count[i], nj = v.count[j];
  __syncwarp();  // every lane has read the counts and radii before lane 0 writes them
  if (lane == 0) {
    v.radius[i] = hsqrt(ri2);
    v.radius[j] = hsqrt(rj2);
  }
  const lccvd::ExchangeScope scope = lccvd::exchange_scope(P, Q, f.dist, ni, nj, v.cmin, v.cmax);
  if (!scope.any) return 0;
  const std::uint32_t hi = warp_collect(v, i, ni, f.u, 1.0, scope.thr_i, ci, lane);
  const std::uint32_t hj = warp_collect(v, j, nj, f.u, -1.0, scope.thr_j, cj, lane);
  __syncwarp();  // the candidates are in memory
  lccvd::PairMoves<D> m;
  if (lane == 0) m = lccvd::pair_swaps_and_moves(v, i, j, f, ni, nj, ci, hi, cj, hj);
  const std::uint32_t changed = __shfl_sync(kFull, m.changed, 0);
  const std::uint32_t mi = __shfl_sync(kFull, m.mi, 0), mj = __shfl_sync(kFull, m.mj, 0);
  if (changed == 0) return 0;
  __syncwarp();  // lane 0's moves are visible to the compaction
  if (mi) warp_close_gaps(v, i, ni, lane);
  if (mj) warp_close_gaps(v, j, nj, lane);
  __syncwarp();
  if (lane == 0) lccvd::finish_pair(v, i, j, m);
  return changed;
}

template <int D>
__device__ TaskResult run_task_warp(const SlotArrays<D>& v, const Task& t, SlotCandidate* ci, SlotCandidate* cj,
                                    int lane) {
  TaskResult r;
  r.status = lccvd::task_precheck(v, t);
  if (r.status != lccvd::kTaskChanged) return r;
  r.changed = exchange_pair_warp(v, t.i, t.j, ci, cj, lane);
  __syncwarp();
  r.status = r.changed ? lccvd::kTaskChanged : lccvd::kTaskUnchanged;
  r.vi = v.version[t.i];
  r.vj = v.version[t.j];
  return r;
}

// One block per group, one warp per item of a step: the items of a step touch disjoint sites,
// so their warps run side by side; __syncthreads() orders the steps (the thesis's lockstep).
template <int D>
__global__ void __launch_bounds__(kGroupThreads) exchange_kernel(SlotArrays<D> v, const Task* tasks,
                                                                 const GroupSteps* groups, TaskResult* results,
                                                                 SlotCandidate* scratch) {
  const std::uint32_t item = threadIdx.x / kWarpLanes;
  const int lane = int(threadIdx.x % kWarpLanes);
  const GroupSteps g = groups[blockIdx.x];
  SlotCandidate* ci = scratch + (std::size_t(blockIdx.x) * kWarpLanes + item) * 2 * v.cap;
  SlotCandidate* cj = ci + v.cap;
  for (std::uint32_t k = 0; k < g.steps; ++k) {
    const std::size_t t = (std::size_t(g.first) + k) * kWarpLanes + item;
    const TaskResult r = run_task_warp(v, tasks[t], ci, cj, lane);
    if (lane == 0) results[t] = r;
    __syncthreads();  // the next step's items see this step's slots, sums and versions
  }
}

std::uint32_t refresh_blocks(std::uint32_t sites) {
  return std::uint32_t((std::size_t(sites) * kWarpLanes + kRefreshBlock - 1) / kRefreshBlock);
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
        energy_(S * sizeof(double), "the site energies") {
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

  void upload(const std::vector<Slot<D>>& slots, const SiteSummary& s, const std::vector<double>& sum) override {
    slots_.upload(slots.data(), slots.size() * sizeof(Slot<D>));
    count_.upload(s.count.data(), S_ * sizeof(std::uint32_t));
    version_.upload(s.version.data(), S_ * sizeof(std::uint32_t));
    site_.upload(s.site.data(), std::size_t(S_) * D * sizeof(double));
    radius_.upload(s.radius.data(), S_ * sizeof(double));
    sum_.upload(sum.data(), std::size_t(S_) * D * sizeof(double));
  }

  void download_slots(std::vector<Slot<D>>* slots, std::vector<std::uint32_t>* count) override {
    slots->resize(std::size_t(S_) * v_.cap);
    count->resize(S_);
    slots_.download(slots->data(), slots->size() * sizeof(Slot<D>));
    count_.download(count->data(), S_ * sizeof(std::uint32_t));
  }

  void refresh(SiteSummary* out) override {
    refresh_kernel<D><<<refresh_blocks(S_), kRefreshBlock>>>(v_, S_);
    HPV_CUDA_CHECK(cudaGetLastError());
    HPV_CUDA_CHECK(cudaDeviceSynchronize());
    out->site.resize(std::size_t(S_) * D);
    out->radius.resize(S_);
    out->energy.resize(S_);
    out->count.resize(S_);
    out->version.resize(S_);
    site_.download(out->site.data(), out->site.size() * sizeof(double));
    radius_.download(out->radius.data(), S_ * sizeof(double));
    energy_.download(out->energy.data(), S_ * sizeof(double));
    count_.download(out->count.data(), S_ * sizeof(std::uint32_t));
    version_.download(out->version.data(), S_ * sizeof(std::uint32_t));
  }

  void run(const std::vector<Task>& tasks, const std::vector<GroupSteps>& groups,
           std::vector<TaskResult>* results) override {
    results->assign(tasks.size(), TaskResult());
    if (tasks.empty() || groups.empty()) return;
    reserve(&tasks_, tasks.size() * sizeof(Task), "the task items");
    reserve(&results_, tasks.size() * sizeof(TaskResult), "the task results");
    reserve(&groups_, groups.size() * sizeof(GroupSteps), "the group steps");
    reserve(&scratch_, groups.size() * kWarpLanes * 2 * std::size_t(v_.cap) * sizeof(SlotCandidate),
            "the candidate scratch");
    tasks_.upload(tasks.data(), tasks.size() * sizeof(Task));
    groups_.upload(groups.data(), groups.size() * sizeof(GroupSteps));
    exchange_kernel<D><<<std::uint32_t(groups.size()), kGroupThreads>>>(
        v_, tasks_.as<Task>(), groups_.as<GroupSteps>(), results_.as<TaskResult>(), scratch_.as<SlotCandidate>());
    HPV_CUDA_CHECK(cudaGetLastError());
    HPV_CUDA_CHECK(cudaDeviceSynchronize());
    results_.download(results->data(), tasks.size() * sizeof(TaskResult));
  }

  std::uint64_t peak_bytes() const override { return peak_; }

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
                              radius_.size() + energy_.size() + tasks_.size() + results_.size() + groups_.size() +
                              scratch_.size();
    peak_ = std::max(peak_, now);
  }

  std::uint32_t S_;
  DeviceBuffer slots_, count_, version_, sum_, site_, radius_, energy_;
  DeviceBuffer tasks_, results_, groups_, scratch_;
  SlotArrays<D> v_;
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
