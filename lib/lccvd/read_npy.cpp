// NumPy particle arrays: [N,D] (one frame) or [T,N,D], D = 2 or 3 (io/npy.h parses the file).
#include "core/error.h"
#include "io/npy.h"
#include "lccvd/particles.h"

namespace hpv::lccvd {

Particles read_npy_particles(const std::string& path, const ReadOptions& opt) {
  const NpyArray a = read_npy(path);
  const std::size_t rank = a.shape.size();
  require(rank == 2 || rank == 3, path, "expected a [N,D] or [T,N,D] array (rank " + std::to_string(rank) + ")");
  const std::size_t T = rank == 3 ? a.shape[0] : 1, N = a.shape[rank - 2], D = a.shape[rank - 1];
  require(D == 2 || D == 3, path, "the last axis must hold 2 or 3 coordinates (got " + std::to_string(D) + ")");
  const std::size_t first = std::size_t(opt.first), last = opt.last < 0 ? T : std::size_t(opt.last);
  require(first < T && last <= T, path, "--steps is outside the file's " + std::to_string(T) + " frames");
  Particles p;
  p.dim = int(D);
  std::vector<std::size_t> idx(rank);
  for (std::size_t t = first; t < last; ++t) {
    Frame f;
    f.step = std::int64_t(t);
    f.time = double(t);
    f.pos.resize(N * D);
    for (std::size_t i = 0; i < N; ++i)
      for (std::size_t d = 0; d < D; ++d) {
        if (rank == 3) idx = {t, i, d};
        else idx = {i, d};
        f.pos[i * D + d] = float(a.at(idx));
      }
    p.frames.push_back(std::move(f));
  }
  return p;
}

}  // namespace hpv::lccvd
