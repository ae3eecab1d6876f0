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
  v.nx = lv.grid.dims[0];
  v.ny = lv.grid.dims[1];
  v.nz = lv.grid.dims[2];
  v.origin = Vec3<R>(lv.grid.origin);
  v.inv_spacing = Vec3<R>(R(1 / lv.grid.spacing.x), R(1 / lv.grid.spacing.y), R(1 / lv.grid.spacing.z));
  double s, o;
  // Quantized q stands for q * quant_scale + quant_offset; the TF domain defaults to the source range.
  tf_mapping(tf, lv.quant_scale, lv.quant_offset, lv.min_value, lv.max_value, &s, &o);
  v.tf_scale = R(s);
  v.tf_offset = R(o);
  v.leap_unit = R(lv.leap_unit);
  return v;
}

}  // namespace hpv
