#include "brick_volume.h"

namespace hpv {

VolumeMapping mapping_of(const AnyVolume& v) {
  return std::visit(
      [](const auto& vol) {
        VolumeMapping m;
        m.grid = vol.grid;
        m.dtype = DTypeOf<typename std::decay_t<decltype(vol)>::value_type>::value;
        m.value_scale = vol.value_scale;
        m.value_offset = vol.value_offset;
        m.min_value = vol.min_value;
        m.max_value = vol.max_value;
        return m;
      },
      v);
}

namespace {

template <class T>
Brick<T> copy_brick(const Volume<T>& v, const BrickGrid& bg, int id) {
  Brick<T> b;
  b.id = id;
  b.lo = bg.stored_lo(id);
  const auto hi = bg.stored_hi(id);
  for (int a = 0; a < 3; ++a) b.dims[a] = hi[a] - b.lo[a];
  b.data.resize(std::size_t(b.dims[0]) * b.dims[1] * b.dims[2]);
  const std::size_t nx = v.grid.dims[0], ny = v.grid.dims[1];
  T* out = b.data.data();
  for (int k = b.lo[2]; k < hi[2]; ++k)
    for (int j = b.lo[1]; j < hi[1]; ++j) {
      const T* row = v.data.data() + (std::size_t(k) * ny + j) * nx + b.lo[0];
      out = std::copy(row, row + b.dims[0], out);
    }
  return b;
}

}  // namespace

AnyBrick extract_brick(const AnyVolume& v, const BrickGrid& bg, int id) {
  return std::visit([&](const auto& vol) { return AnyBrick(copy_brick(vol, bg, id)); }, v);
}

std::uint64_t brick_bytes(const AnyBrick& b) {
  return std::visit([](const auto& x) { return x.bytes(); }, b);
}

int brick_id(const AnyBrick& b) {
  return std::visit([](const auto& x) { return x.id; }, b);
}

std::uint64_t brick_bytes(const BrickGrid& bg, DType t, int id) { return bg.stored_voxels(id) * dtype_size(t); }

}  // namespace hpv
