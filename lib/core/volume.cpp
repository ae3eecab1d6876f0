#include "volume.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "error.h"

namespace hpv {

const char* dtype_name(DType t) {
  switch (t) {
    case DType::U8: return "u8";
    case DType::U16: return "u16";
    case DType::F32: return "f32";
  }
  return "?";
}

std::size_t dtype_size(DType t) {
  switch (t) {
    case DType::U8: return 1;
    case DType::U16: return 2;
    case DType::F32: return 4;
  }
  return 0;
}

double Grid::reference_length() const { return std::min({spacing.x, spacing.y, spacing.z}); }

void Grid::validate(const std::string& where) const {
  for (int a = 0; a < 3; ++a) {
    require(dims[a] >= 1, where, "dimensions must be at least 1 in every axis");
    require(std::isfinite(spacing[a]) && spacing[a] > 0, where, "spacing must be finite and > 0");
    require(std::isfinite(origin[a]), where, "origin must be finite");
  }
  // 2^40 voxels is far beyond any machine here; refuse before allocating.
  require(double(dims[0]) * dims[1] * dims[2] < 1.1e12, where, "absurd dimensions");
}

DType dtype_of(const AnyVolume& v) {
  return std::visit([](const auto& x) { return DTypeOf<typename std::decay_t<decltype(x)>::value_type>::value; }, v);
}
const Grid& grid_of(const AnyVolume& v) {
  return std::visit([](const auto& x) -> const Grid& { return x.grid; }, v);
}
Grid& grid_of(AnyVolume& v) {
  return std::visit([](auto& x) -> Grid& { return x.grid; }, v);
}
double min_value_of(const AnyVolume& v) {
  return std::visit([](const auto& x) { return x.min_value; }, v);
}
double max_value_of(const AnyVolume& v) {
  return std::visit([](const auto& x) { return x.max_value; }, v);
}
std::size_t stored_bytes(const AnyVolume& v) {
  return std::visit([](const auto& x) { return x.data.size() * sizeof(x.data[0]); }, v);
}

template <class T>
void finalize_volume(Volume<T>& v, const std::string& where) {
  v.grid.validate(where);
  require(v.data.size() == v.grid.voxel_count(), where,
          "data holds " + std::to_string(v.data.size()) + " voxels, dimensions say " +
              std::to_string(v.grid.voxel_count()));
  require(std::isfinite(v.value_scale) && v.value_scale != 0 && std::isfinite(v.value_offset),
          where, "invalid value scale/offset");
  T lo = std::numeric_limits<T>::max(), hi = std::numeric_limits<T>::lowest();
  if constexpr (std::is_floating_point_v<T>) {
    std::size_t bad = 0;
    for (T x : v.data) {
      if (!std::isfinite(x)) { ++bad; continue; }
      lo = std::min(lo, x);
      hi = std::max(hi, x);
    }
    require(bad == 0, where, std::to_string(bad) + " voxels are NaN or infinite");
  } else {
    for (T x : v.data) {
      lo = std::min(lo, x);
      hi = std::max(hi, x);
    }
  }
  double a = v.physical(lo), b = v.physical(hi);
  v.min_value = std::min(a, b);
  v.max_value = std::max(a, b);
}

template void finalize_volume(Volume<std::uint8_t>&, const std::string&);
template void finalize_volume(Volume<std::uint16_t>&, const std::string&);
template void finalize_volume(Volume<float>&, const std::string&);

void finalize_volume(AnyVolume& v, const std::string& where) {
  std::visit([&](auto& x) { finalize_volume(x, where); }, v);
}

}  // namespace hpv
