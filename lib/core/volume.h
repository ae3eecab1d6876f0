// Volumes: a regular grid of voxels of one stored type (u8, u16 or f32).
//
// Conventions (README "Conventions"): voxel (i,j,k) is centred at
// origin + ((i+0.5)sx, (j+0.5)sy, (k+0.5)sz); the box is origin + [0,nx sx]x[0,ny sy]x[0,nz sz].
// A stored value s stands for the physical value s*value_scale + value_offset, so that e.g. a
// signed 16-bit CT volume is kept as u16 (offset -32768) instead of being widened to float.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <variant>
#include <vector>

#include "vec.h"

namespace hpv {

enum class DType { U8, U16, F32 };
const char* dtype_name(DType t);
std::size_t dtype_size(DType t);

template <class T> struct DTypeOf;
template <> struct DTypeOf<std::uint8_t> { static constexpr DType value = DType::U8; };
template <> struct DTypeOf<std::uint16_t> { static constexpr DType value = DType::U16; };
template <> struct DTypeOf<float> { static constexpr DType value = DType::F32; };

struct Grid {
  std::array<int, 3> dims{0, 0, 0};
  Vec3d spacing{1, 1, 1};
  Vec3d origin{0, 0, 0};

  std::size_t voxel_count() const { return std::size_t(dims[0]) * dims[1] * dims[2]; }
  Vec3d extent() const { return {dims[0] * spacing.x, dims[1] * spacing.y, dims[2] * spacing.z}; }
  Vec3d box_min() const { return origin; }
  Vec3d box_max() const { return origin + extent(); }
  // The reference length l = min(sx, sy, sz): transfer-function alpha is the opacity of a
  // slab this thick (Eq. 2.18).
  double reference_length() const;
  // Throws InputError naming `where` unless dims >= 1 and spacing finite and > 0.
  void validate(const std::string& where) const;
};

template <class T>
struct Volume {
  using value_type = T;
  Grid grid;
  std::vector<T> data;  // x fastest, then y, then z
  double value_scale = 1.0;
  double value_offset = 0.0;
  double min_value = 0.0;  // physical range of the data
  double max_value = 0.0;

  T at(int i, int j, int k) const {
    return data[(std::size_t(k) * grid.dims[1] + j) * grid.dims[0] + i];
  }
  double physical(T s) const { return double(s) * value_scale + value_offset; }
};

using AnyVolume = std::variant<Volume<std::uint8_t>, Volume<std::uint16_t>, Volume<float>>;

DType dtype_of(const AnyVolume& v);
const Grid& grid_of(const AnyVolume& v);
Grid& grid_of(AnyVolume& v);
double min_value_of(const AnyVolume& v);
double max_value_of(const AnyVolume& v);
std::size_t stored_bytes(const AnyVolume& v);

// Recomputes min_value/max_value from the data. For f32 volumes, throws InputError naming
// `where` if a voxel is NaN or infinite. Also throws if the volume is empty or the data size
// does not match the grid.
template <class T> void finalize_volume(Volume<T>& v, const std::string& where);
void finalize_volume(AnyVolume& v, const std::string& where);

}  // namespace hpv
