// The storage and executor of the slot arrays behind a plain C++ interface (no CUDA types, no
// Diagram), so that lib/cuda/lccvd_kernel.cu can implement it and exchange_slots.cpp drive it.
#pragma once
#include <cstdint>
#include <memory>
#include <vector>

#include "lccvd/slot_arrays.h"

namespace hpv::lccvd {

// What the host reads back after each refresh: enough to partition and prune.
struct SiteSummary {
  std::vector<double> site, radius, energy;  // S * D, S, S
  std::vector<std::uint32_t> count, version;
};

// The refresh version of a site never refreshed (versions count up from 0).
constexpr std::uint32_t kNeverRefreshed = 0xffffffffu;

// Steps of one group: tasks[first * kWarpLanes, (first + steps) * kWarpLanes).
struct GroupSteps {
  std::uint32_t first = 0, steps = 0;
};

// The storage and executor of the slot arrays: host memory (HostSlotStore, for tests) or the
// GPU (lib/cuda/lccvd_kernel.cu).
template <int D>
class SlotStore {
 public:
  virtual ~SlotStore() = default;
  // Whole arrays in and out: slots (S * cap of them), count, sum, site, radius, version.
  virtual void upload(const Slot<D>* slots, const SiteSummary& s, const std::vector<double>& sum) = 0;
  virtual void download_slots(Slot<D>* slots, std::vector<std::uint32_t>* count) = 0;
  // Exact sums, positions, radii and energies of every site (refresh_slot_site), read back.
  // Only sites whose version changed since their last refresh are recomputed: the others'
  // points, and so the refresh's values, are the same (their radii, which an exchange scan may
  // rewrite, by the same formula).
  virtual void refresh(SiteSummary* out) = 0;
  // One iteration: every group's steps (results[k] belongs to tasks[k]), then refresh(out).
  // On the GPU both go in one stream with one synchronization at the end.
  virtual void step(const std::vector<Task>& tasks, const std::vector<GroupSteps>& groups,
                    std::vector<TaskResult>* results, SiteSummary* out) = 0;
  virtual std::uint64_t peak_bytes() const = 0;
  // Seconds in the exchange kernels themselves so far (the GPU's own timing; 0 on the host):
  // the rest of the store's time is launches, transfers and the refreshes.
  virtual double kernel_seconds() const { return 0; }
};

// Slot arrays in host memory; a step's items run one after the other (tests: the same tasks,
// results and final state as the GPU up to floating-point contraction).
template <int D>
std::unique_ptr<SlotStore<D>> make_host_slot_store(std::uint32_t sites, std::uint32_t cap, std::uint32_t cmin,
                                                   std::uint32_t cmax, const Geometry& geo);

}  // namespace hpv::lccvd
