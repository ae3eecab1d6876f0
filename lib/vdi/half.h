// IEEE 754 binary16 ("half") conversion for VDI storage (vdigen --half). Our own small functions
// rather than the compiler's _Float16 (not available on every host compiler we build with) or
// HDF5's conversion path: the file's RGBA dataset then holds exactly the bits computed here.
#pragma once
#include <cstdint>

namespace hpv {

// Round to nearest, ties to even; overflow gives infinity, tiny values round to subnormals or
// zero (keeping the sign); NaN stays NaN (quiet, payload truncated).
std::uint16_t float_to_half(float f);

// Exact (every binary16 value is a float).
float half_to_float(std::uint16_t h);

}  // namespace hpv
