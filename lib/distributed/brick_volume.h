// One brick's voxels (with its ghost layer) and the sampler that reads them with the whole
// volume's grid indices, so that a brick interpolates exactly what the whole volume does.
#pragma once
#include <array>
#include <cstdint>
#include <variant>
#include <vector>

#include "core/hd.h"
#include "core/sampler.h"
#include "core/transfer_function.h"
#include "core/volume.h"
#include "distributed/brick_grid.h"
#include "render/render_setup.h"

namespace hpv {

template <class T>
struct Brick {
  int id = -1;
  std::array<int, 3> lo{0, 0, 0};    // grid index of the first stored voxel
  std::array<int, 3> dims{0, 0, 0};  // stored voxels per axis
  std::vector<T> data;               // x fastest
  std::uint64_t bytes() const { return data.size() * sizeof(T); }
};
using AnyBrick = std::variant<Brick<std::uint8_t>, Brick<std::uint16_t>, Brick<float>>;

// What a brick's sampler needs of the whole volume: its grid and the stored-to-physical
// mapping and range (the TF domain defaults to the whole volume's range, not the brick's).
struct VolumeMapping {
  Grid grid;
  DType dtype = DType::F32;
  double value_scale = 1, value_offset = 0, min_value = 0, max_value = 0;
};
VolumeMapping mapping_of(const AnyVolume& v);

// Copies brick `id`'s stored voxels (owned plus ghost) out of the volume.
AnyBrick extract_brick(const AnyVolume& v, const BrickGrid& bg, int id);
std::uint64_t brick_bytes(const AnyBrick& b);
int brick_id(const AnyBrick& b);
// Bytes brick `id` takes for a volume of this voxel type (before it is extracted).
std::uint64_t brick_bytes(const BrickGrid& bg, DType t, int id);

template <class T, class R>
struct BrickView {
  const T* data = nullptr;
  int lx = 0, ly = 0, lz = 0;  // grid index of data[0]
  int sx = 0, sy = 0;          // stored voxels along x and y (row and slice pitch)
  int nx = 0, ny = 0, nz = 0;  // the whole volume's dims: clamp-to-edge happens there only
  Vec3<R> origin, inv_spacing;  // the whole volume's
  R tf_scale = 1, tf_offset = 0;

  // Voxel by whole-volume grid index; the ghost layer covers every index a sample it owns reads.
  HPV_HD R voxel(int i, int j, int k) const {
    return R(data[(std::size_t(k - lz) * sy + (j - ly)) * std::size_t(sx) + (i - lx)]);
  }
  HPV_HD R sample(Vec3<R> p) const { return trilinear_at(*this, p, nx, ny, nz); }
  HPV_HD R sample_tf(Vec3<R> p) const { return sample(p) * tf_scale + tf_offset; }
  HPV_HD Vec3<R> gradient_tf(Vec3<R> p) const { return central_gradient_tf(*this, p); }
};

template <class T, class R>
BrickView<T, R> make_brick_view(const Brick<T>& b, const VolumeMapping& m, const TransferFunction& tf, const T* data) {
  BrickView<T, R> v;
  v.data = data;
  v.lx = b.lo[0];
  v.ly = b.lo[1];
  v.lz = b.lo[2];
  v.sx = b.dims[0];
  v.sy = b.dims[1];
  set_view_frame<R>(&v, m.grid, tf, m.value_scale, m.value_offset, m.min_value, m.max_value);
  return v;
}

}  // namespace hpv
