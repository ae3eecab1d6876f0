// A point slot: a copy of the point's coordinates (imaged for its site on periodic axes) and its
// index. The CPU keeps a vector of slots per site (diagram.h), the slot arrays of the GPU path a
// fixed block of c_max slots per site (slot_arrays.h).
#pragma once
#include <cstdint>

namespace hpv::lccvd {

template <int D>
struct Slot {
  float x[D];
  std::uint32_t id;
};

}  // namespace hpv::lccvd
