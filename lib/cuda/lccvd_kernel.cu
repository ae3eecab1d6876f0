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

constexpr int kBlock = 128;  // threads per block: four groups (warps)

template <int D>
__global__ void refresh_kernel(SlotArrays<D> v, std::uint32_t sites) {
  const std::uint32_t s = blockIdx.x * blockDim.x + threadIdx.x;
  if (s < sites) lccvd::refresh_slot_site(v, s);
}

template <int D>
__global__ void exchange_kernel(SlotArrays<D> v, const Task* tasks, const GroupSteps* groups, std::uint32_t n_groups,
                                TaskResult* results, SlotCandidate* scratch) {
  const std::uint32_t warp = (blockIdx.x * blockDim.x + threadIdx.x) / kWarpLanes;
  const std::uint32_t lane = threadIdx.x % kWarpLanes;
  if (warp >= n_groups) return;  // blockDim is a multiple of the warp size: whole warps leave
  const GroupSteps g = groups[warp];
  SlotCandidate* ci = scratch + (std::size_t(warp) * kWarpLanes + lane) * 2 * v.cap;
  SlotCandidate* cj = ci + v.cap;
  for (std::uint32_t k = 0; k < g.steps; ++k) {
    const std::size_t t = (std::size_t(g.first) + k) * kWarpLanes + lane;
    results[t] = lccvd::run_task(v, tasks[t], ci, cj);
    __syncwarp();  // the next step's items see this step's slots, sums and versions
  }
}

std::uint32_t blocks_for(std::size_t threads) { return std::uint32_t((threads + kBlock - 1) / kBlock); }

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
    refresh_kernel<D><<<blocks_for(S_), kBlock>>>(v_, S_);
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
    exchange_kernel<D><<<blocks_for(groups.size() * kWarpLanes), kBlock>>>(
        v_, tasks_.as<Task>(), groups_.as<GroupSteps>(), std::uint32_t(groups.size()), results_.as<TaskResult>(),
        scratch_.as<SlotCandidate>());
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
