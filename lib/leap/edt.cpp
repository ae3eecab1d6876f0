#include "leap/edt.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>

#include "leap/leap_volume.h"

namespace hpv::leap {

std::uint64_t mark_features(const Buffer<std::uint32_t>& labels, const Dims& d, Buffer<std::uint8_t>& m,
                            int threads) {
  using mask::kFeature;
  using mask::kTmpA;
  using mask::kTmpB;
  const int nx = d[0], ny = d[1], nz = d[2];
  const std::size_t sy = nx, sz = std::size_t(nx) * ny;
  const std::uint32_t* L = labels.data();
  std::uint8_t* M = m.data();
  // A: the voxel and its x-neighbours (inside the box) share its label. Rows are independent.
#pragma omp parallel for schedule(static) num_threads(threads)
  for (long r = 0; r < long(ny) * nz; ++r) {
    const std::size_t row = std::size_t(r) * nx;
    for (int i = 0; i < nx; ++i) {
      const std::size_t v = row + i;
      const bool eq = (i == 0 || L[v - 1] == L[v]) && (i == nx - 1 || L[v + 1] == L[v]);
      M[v] = eq ? kTmpA : 0;  // the mask starts here (its previous contents are ignored)
    }
  }
  // B: A holds for the rows j-1, j, j+1 and their voxels at i share the label: the clipped 3x3
  // slice around the voxel is one label. Reads only the voxel's own z-slice: parallel over z.
#pragma omp parallel for schedule(static) num_threads(threads)
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const std::size_t v = k * sz + j * sy + i;
        const bool eq = (M[v] & kTmpA) && (j == 0 || ((M[v - sy] & kTmpA) && L[v - sy] == L[v])) &&
                        (j == ny - 1 || ((M[v + sy] & kTmpA) && L[v + sy] == L[v]));
        if (eq) M[v] |= kTmpB;
      }
  // C: B holds for the slices k-1, k, k+1 and they share the label: the clipped 3x3x3 block is
  // one label, so the voxel is no feature. Reads only the voxel's own (x, z) plane: parallel over y.
#pragma omp parallel for schedule(static) num_threads(threads)
  for (int j = 0; j < ny; ++j)
    for (int k = 0; k < nz; ++k)
      for (int i = 0; i < nx; ++i) {
        const std::size_t v = k * sz + j * sy + i;
        const bool eq = (M[v] & kTmpB) && (k == 0 || ((M[v - sz] & kTmpB) && L[v - sz] == L[v])) &&
                        (k == nz - 1 || ((M[v + sz] & kTmpB) && L[v + sz] == L[v]));
        if (!eq) M[v] |= kFeature;
      }
  std::uint64_t count = 0;
  const std::ptrdiff_t n = std::ptrdiff_t(voxel_count(d));
#pragma omp parallel for schedule(static) reduction(+ : count) num_threads(threads)
  for (std::ptrdiff_t v = 0; v < n; ++v) {
    M[v] &= std::uint8_t(~(kTmpA | kTmpB));
    count += (M[v] & kFeature) != 0;
  }
  return count;
}

LeapGeometry leap_geometry(const Grid& g) {
  LeapGeometry geo;
  geo.sx = g.spacing.x;
  geo.sy = g.spacing.y;
  geo.sz = g.spacing.z;
  geo.reach = std::sqrt((geo.sx * geo.sx + geo.sy * geo.sy) + geo.sz * geo.sz);
  geo.unit = g.reference_length() / kLeapStepsPerReference;
  return geo;
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

inline double sq(double x) { return x * x; }

// The lower envelope of the parabolas y = f[q] + (s (p - q))^2 over the finite f[q]
// (Felzenszwalb & Huttenlocher, Algorithm 1): arg[p] = the q minimizing it at p, or -1 if every
// f is infinite. At each p the neighbours of the envelope's parabola are compared as well, so
// rounding in the intersection points cannot make it pick a parabola that is not minimal.
struct Envelope {
  std::vector<int> v;
  std::vector<double> z, h;  // h[k] = f[v[k]] + w v[k]^2, the parabola's offset
  void argmin(const double* f, int n, double s, int* arg) {
    v.resize(n);
    z.resize(n + 1);
    h.resize(n);
    const double w = s * s, w2 = 2 * w;
    int k = -1;
    for (int q = 0; q < n; ++q) {
      if (!(f[q] < kInf)) continue;
      const double hq = f[q] + w * double(q) * q;
      if (k < 0) {
        k = 0;
        v[0] = q;
        h[0] = hq;
        z[0] = -kInf;
        z[1] = kInf;
        continue;
      }
      double x;
      for (;;) {
        x = (hq - h[k]) / (w2 * double(q - v[k]));
        if (x <= z[k]) --k;  // z[0] = -inf ends this
        else break;
      }
      ++k;
      v[k] = q;
      h[k] = hq;
      z[k] = x;
      z[k + 1] = kInf;
    }
    if (k < 0) {
      for (int p = 0; p < n; ++p) arg[p] = -1;
      return;
    }
    const int last = k;
    k = 0;
    for (int p = 0; p < n; ++p) {
      while (z[k + 1] < p) ++k;
      int best = v[k];
      // Near an intersection (closer than any rounding error of it, which is far below 1e-6 of an
      // index here) the neighbouring parabola may be the true minimum: compare exactly.
      if ((k > 0 && p - z[k] < 1e-6) || (k < last && z[k + 1] - p < 1e-6)) {
        double bv = f[best] + sq(double(p - best) * s);
        for (int c : {k - 1, k + 1}) {
          if (c < 0 || c > last) continue;
          const double cv = f[v[c]] + sq(double(p - v[c]) * s);
          if (cv < bv) {
            bv = cv;
            best = v[c];
          }
        }
      }
      arg[p] = best;
    }
  }
};

// Bits needed for the values 0..n-1.
int bit_width(std::uint64_t n) {
  int b = 0;
  while (b < 64 && (std::uint64_t(1) << b) < n) ++b;
  return b;
}

// E holds, per voxel: after pass 1 the x index of the nearest feature in the row; after pass 2
// the nearest feature in the z-slice packed as x | y << shift; after pass 3 the leap value S.
// kNone (all bits set) marks "no feature"; the packed values stay below it.
template <class E>
void run_edt(const Buffer<std::uint8_t>& m, const Dims& d, const LeapGeometry& geo, int threads, E* e) {
  constexpr E kNone = std::numeric_limits<E>::max();
  const int nx = d[0], ny = d[1];
  const int shift = bit_width(std::uint64_t(nx));
  const E xmask = E((E(1) << shift) - 1);
  // Pass 1 (x): the nearest feature in the voxel's row, as its x index.
#pragma omp parallel num_threads(threads)
  {
    std::vector<int> prev(nx);
#pragma omp for schedule(static)
    for (long r = 0; r < long(ny) * d[2]; ++r) {
      const std::uint8_t* M = m.data() + std::size_t(r) * nx;
      E* out = e + std::size_t(r) * nx;
      int last = -1;
      for (int i = 0; i < nx; ++i) {
        if (M[i] & mask::kFeature) last = i;
        prev[i] = last;
      }
      int next = -1;
      for (int i = nx - 1; i >= 0; --i) {
        if (M[i] & mask::kFeature) next = i;
        const int p = prev[i];
        if (p < 0 && next < 0) out[i] = kNone;
        else if (next < 0 || (p >= 0 && i - p <= next - i)) out[i] = E(p);
        else out[i] = E(next);
      }
    }
  }
  // Pass 2 (y): the nearest feature in the voxel's z-slice, as x + nx * y.
  for_each_line(e, d, 1, threads, [&] {
    return [&, xs = std::vector<E>(), f = std::vector<double>(), arg = std::vector<int>(), env = Envelope()](
               E* line, int n, int i, int) mutable {
      xs.assign(line, line + n);
      f.resize(n);
      arg.resize(n);
      for (int j = 0; j < n; ++j) f[j] = xs[j] == kNone ? kInf : sq(double(long(i) - long(xs[j])) * geo.sx);
      env.argmin(f.data(), n, geo.sy, arg.data());
      for (int j = 0; j < n; ++j) line[j] = arg[j] < 0 ? kNone : E(xs[arg[j]] | (E(arg[j]) << shift));
    };
  });
  // Pass 3 (z): the nearest feature in the volume; its squared distance becomes S.
  for_each_line(e, d, 2, threads, [&] {
    return [&, f = std::vector<double>(), arg = std::vector<int>(), env = Envelope()](E* line, int n, int i,
                                                                                      int j) mutable {
      f.resize(n);
      arg.resize(n);
      for (int k = 0; k < n; ++k) {
        if (line[k] == kNone) {
          f[k] = kInf;
          continue;
        }
        const long fx = long(line[k] & xmask), fy = long(line[k] >> shift);
        f[k] = sq(double(i - fx) * geo.sx) + sq(double(j - fy) * geo.sy);
      }
      env.argmin(f.data(), n, geo.sz, arg.data());
      for (int k = 0; k < n; ++k)
        line[k] = E(arg[k] < 0 ? leap_steps(kInf, geo)
                               : leap_steps(f[arg[k]] + sq(double(k - arg[k]) * geo.sz), geo));
    };
  });
}

}  // namespace

Buffer<std::uint32_t> leap_values_edt(const Buffer<std::uint8_t>& m, const Grid& g, int threads) {
  const LeapGeometry geo = leap_geometry(g);
  const Dims& d = g.dims;
  // The packed in-slice position of pass 2 must stay below the "none" marker of 4 bytes.
  if (bit_width(std::uint64_t(d[0])) + bit_width(std::uint64_t(d[1])) <= 31) {
    Buffer<std::uint32_t> s(voxel_count(d));
    run_edt(m, d, geo, threads, s.data());
    return s;
  }
  Buffer<std::uint64_t> wide(voxel_count(d));  // huge slices: 8 bytes a voxel
  run_edt(m, d, geo, threads, wide.data());
  Buffer<std::uint32_t> s(wide.size());
  for (std::size_t v = 0; v < wide.size(); ++v) s[v] = std::uint32_t(wide[v]);
  return s;
}

bool leap_values_local(const Buffer<std::uint8_t>& m, const Grid& g, int threads, std::uint64_t budget,
                       Buffer<std::uint32_t>& out) {
  const LeapGeometry geo = leap_geometry(g);
  const Dims& d = g.dims;
  const long nx = d[0], ny = d[1], nz = d[2];
  const std::size_t sz = std::size_t(nx) * ny;
  const std::ptrdiff_t n = std::ptrdiff_t(voxel_count(d));
  const double smin = std::min({geo.sx, geo.sy, geo.sz});
  const long rmax = std::max({nx, ny, nz});
  const std::uint8_t* M = m.data();
  out = Buffer<std::uint32_t>(std::size_t(n));  // only candidates are written (and read later)
  std::atomic<std::uint64_t> visited{0};
  std::atomic<bool> over{false};
#pragma omp parallel for schedule(dynamic, 1024) num_threads(threads)
  for (std::ptrdiff_t v = 0; v < n; ++v) {
    if (!(M[v] & mask::kCandidate) || over.load(std::memory_order_relaxed)) continue;
    const long ci = long(v % nx), cj = long((v / nx) % ny), ck = long(v / std::ptrdiff_t(sz));
    double best = kInf;
    std::uint64_t seen = 0;
    for (long r = 0; r <= rmax; ++r) {
      // The voxels at Chebyshev distance exactly r (inside the box).
      for (long k = std::max(0L, ck - r); k <= std::min(nz - 1, ck + r); ++k)
        for (long j = std::max(0L, cj - r); j <= std::min(ny - 1, cj + r); ++j) {
          const bool face = std::labs(k - ck) == r || std::labs(j - cj) == r;
          const long step = face ? 1 : std::max(1L, 2 * r);
          const std::size_t row = std::size_t(k) * sz + std::size_t(j) * nx;
          for (long i = ci - r; i <= ci + r; i += step) {
            if (i < 0 || i >= nx) continue;
            ++seen;
            if (M[row + std::size_t(i)] & mask::kFeature)
              best = std::min(best, squared_distance(i - ci, j - cj, k - ck, geo));
          }
        }
      // Every voxel beyond shell r is at least (r + 1) * smin away.
      if (best <= sq(double(r + 1) * smin)) break;
    }
    out[std::size_t(v)] = leap_steps(best, geo);
    if (visited.fetch_add(seen, std::memory_order_relaxed) + seen > budget) over.store(true, std::memory_order_relaxed);
  }
  return !over.load();
}

Buffer<std::uint32_t> leap_values_exact(const Buffer<std::uint8_t>& m, const Grid& g, std::uint64_t candidates,
                                        int threads) {
  const std::uint64_t n = g.voxel_count();
  if (candidates <= n / 256) {
    Buffer<std::uint32_t> s;
    if (leap_values_local(m, g, threads, n, s)) return s;
  }
  return leap_values_edt(m, g, threads);
}

}  // namespace hpv::leap
