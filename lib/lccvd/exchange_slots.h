// (B) on slot arrays (slot_arrays.h), the GPU path's exchange (thesis Sec. 3.2.2 B, Fig. 3.13(d)).
// Per iteration the host, as in the thesis, partitions the sites into groups (site_groups),
// prunes each group's pairs by the bounding-sphere criterion, orders them by the swap network
// and consolidates every pass into steps of kWarpLanes task items; a SlotStore then runs each
// group's steps in order, the items of a step side by side (on the GPU: one block per group,
// the running items of a step on teams of its warps, in lockstep). No site is in two items of one step, so the items of a step are
// independent and the result does not depend on their order.
// The host keeps the stability records (diagram.h) and passes each pair's record with its item.
#pragma once
#include <cstdint>

#include "lccvd/diagram.h"
#include "lccvd/slot_store.h"

namespace hpv::lccvd {

struct SlotExchangeOptions {
  // Groups whose sites and versions are those of their last clean plan are not planned again
  // (plan_cache.h; the same result). Off only to test that.
  bool keep_clean_plans = true;
};

// (B) with a SlotStore made for g (g.sites() sites, cap = g.cmax): uploads g, iterates as
// exchange() does (ExchangeLoop), downloads the points into g.
template <int D>
void exchange_slots(Diagram<D>& g, const Params& p, StepStats* st, SlotStore<D>& store,
                    const SlotExchangeOptions& o = SlotExchangeOptions());

// Bytes of the slot arrays and of the candidate scratch of `groups` groups (kWarpLanes lanes of
// 2 * cap candidates each), for the memory check of the GPU path.
std::uint64_t slot_array_bytes(std::size_t sites, std::uint32_t cap, int dim);
std::uint64_t scratch_bytes(std::size_t groups, std::uint32_t cap);

}  // namespace hpv::lccvd
