// The LeapView of a leap volume for the per-ray code (shared by the CPU and CUDA drivers).
#pragma once
#include "core/raycast_leap.h"
#include "core/transfer_function.h"
#include "leap/leap_volume.h"
#include "render/render_setup.h"

namespace hpv {

template <class R>
LeapView<R> make_leap_view(const LeapVolume& lv, const TransferFunction& tf) {
  LeapView<R> v;
  v.data = lv.data.data();
  // Quantized q stands for q * quant_scale + quant_offset; the TF domain defaults to the source range.
  set_view_frame<R>(&v, lv.grid, tf, lv.quant_scale, lv.quant_offset, lv.min_value, lv.max_value);
  v.leap_unit = R(lv.leap_unit);
  return v;
}

}  // namespace hpv
