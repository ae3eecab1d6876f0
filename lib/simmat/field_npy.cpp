// NumPy .npy fields (the strict .npy parser lives in io/npy.h). Shapes: [T][H][W], [T][D][H][W], or a 2-D snapshot matrix
// [S][T] (PyDMD's convention: one column per time step) laid out by --grid WxH (default W = S).
// NaN samples are missing values (masked signals).
#include <cmath>

#include "core/error.h"
#include "io/npy.h"
#include "simmat/field.h"

namespace hpv::simmat {

Field read_npy_field(const std::string& path, const FieldOptions& opt) {
  const NpyArray h = read_npy(path);
  const std::size_t count = h.count();
  const std::size_t rank = h.shape.size();
  require(rank >= 2 && rank <= 4, path, "expected a 2-D [S][T], 3-D [T][H][W] or 4-D [T][D][H][W] array (rank " +
                                            std::to_string(rank) + ")");
  require(count > 0, path, "empty array");
  auto at = [&](const std::vector<std::size_t>& idx) { return h.at(idx); };
  int T, D = 1, H, W;
  std::vector<double> tdhw(count);
  if (rank == 2) {
    const std::size_t S = h.shape[0];
    T = int(h.shape[1]);
    W = opt.grid[0] > 0 ? opt.grid[0] : int(S);
    H = opt.grid[0] > 0 ? opt.grid[1] : 1;
    require(std::size_t(W) * H == S, path, "--grid " + std::to_string(W) + "x" + std::to_string(H) +
                                               " does not hold the " + std::to_string(S) + " signals");
    for (std::size_t s = 0; s < S; ++s)
      for (int t = 0; t < T; ++t) tdhw[std::size_t(t) * S + s] = at({s, std::size_t(t)});
  } else {
    T = int(h.shape[0]);
    if (rank == 4) D = int(h.shape[1]);
    H = int(h.shape[rank - 2]);
    W = int(h.shape[rank - 1]);
    std::vector<std::size_t> idx(rank);
    for (std::size_t k = 0; k < count; ++k) {
      std::size_t r = k;
      for (std::size_t a = rank; a-- > 0;) { idx[a] = r % h.shape[a]; r /= h.shape[a]; }
      tdhw[k] = at(idx);
    }
  }
  Field f = field_from_tdhw(tdhw, T, D, H, W, [](double v) { return std::isnan(v); }, path);
  f.variable = "npy";
  return f;
}

}  // namespace hpv::simmat
