// Step 1 of leapgen: quantize a volume to 15 bits.
//   q = round((v - min) / (max - min) * 32767),  v = the physical value of a voxel;
//   quant_scale = (max - min) / 32767, quant_offset = min, so q * scale + offset is within half
//   a quantum (0.5 * scale) of v. A constant volume (max = min) has scale 1 and q = 0 everywhere.
// For u8 and u16 sources whose stored values span at most 32768 values (every u8 volume, CT data
// in u16 + offset), distinct stored values stay distinct: neighbouring values are at least one
// quantum apart before rounding.
#pragma once
#include <cstdint>
#include <vector>

#include "core/volume.h"

namespace hpv::leap {

struct Quantized {
  std::vector<std::uint16_t> q;  // x fastest, 0..32767
  double scale = 1, offset = 0;  // physical value = q * scale + offset
  double min_value = 0, max_value = 0;
};

Quantized quantize_volume(const AnyVolume& v, int threads);

}  // namespace hpv::leap
