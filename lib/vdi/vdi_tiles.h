// The OpenMP tile loop of the VDI drivers (as in render_cpu.cpp): square tiles scheduled
// dynamically, because ray costs vary wildly between empty and dense regions. Every pixel is
// computed independently, so results do not depend on the thread count.
#pragma once
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <string>

#include "core/progress.h"

namespace hpv {

struct TileRect {
  int index, x0, y0, x1, y1;
};

inline int tile_count(int width, int height, int tile) {
  return ((width + tile - 1) / tile) * ((height + tile - 1) / tile);
}

inline TileRect tile_rect(int t, int width, int height, int tile) {
  const int tx = (width + tile - 1) / tile;
  TileRect r;
  r.index = t;
  r.x0 = (t % tx) * tile;
  r.y0 = (t / tx) * tile;
  r.x1 = std::min(r.x0 + tile, width);
  r.y1 = std::min(r.y0 + tile, height);
  return r;
}

// The index of the tile holding pixel (x, y).
inline int tile_index(int x, int y, int width, int tile) {
  return (y / tile) * ((width + tile - 1) / tile) + x / tile;
}

// Calls fn(const TileRect&) for every tile, in parallel.
template <class Fn>
void parallel_tiles(int width, int height, int tile, bool progress, const std::string& label, const Fn& fn) {
  const int n = tile_count(width, height, tile);
  Progress bar(label, std::uint64_t(n), progress);
#pragma omp parallel for schedule(dynamic, 1)
  for (int t = 0; t < n; ++t) {
    fn(tile_rect(t, width, height, tile));
    bar.advance();
  }
}

// The thread count the drivers report (after --threads is applied).
inline int vdi_threads(int requested) {
  if (requested > 0) omp_set_num_threads(requested);
  return omp_get_max_threads();
}

inline double vdi_seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

}  // namespace hpv
