#include "ldimesh/surface_smooth.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "ldimesh/distance.h"
#include "ldimesh/flat_map.h"
#include "ldimesh/mesh.h"

namespace hpv::ldi {

namespace {

using Face = std::array<int, 4>;


// Agreement of a face with corner v at position pv (normal nv): the smallest over its corner
// triangles (all four of a quad, so both diagonal splits stay valid).
double face_score(const Face& f, int v, const Vec3d& pv, const Vec3d& nv, const std::vector<Vec3d>& V,
                  const std::vector<Vec3d>& N) {
  const int n = corners(f);
  auto P = [&](int x) -> const Vec3d& { return x == v ? pv : V[x]; };
  auto Nn = [&](int x) -> const Vec3d& { return x == v ? nv : N[x]; };
  double s = std::numeric_limits<double>::infinity();
  for (int c = 0; c < (n == 3 ? 1 : 4); ++c) {
    int a = f[(c + n - 1) % n], b = f[c], d = f[(c + 1) % n];
    s = std::min(s, triangle_agreement(P(a), P(b), P(d), Nn(a), Nn(b), Nn(d)));
  }
  return s;
}

}  // namespace

double triangle_agreement(const Vec3d& a, const Vec3d& b, const Vec3d& c, const Vec3d& na, const Vec3d& nb,
                          const Vec3d& nc) {
  Vec3d n = cross(b - a, c - a);
  double len = length(n);
  if (!(len > 0)) return -std::numeric_limits<double>::infinity();
  n = n * (1 / len);
  return std::min({dot(n, na), dot(n, nb), dot(n, nc)});
}

SurfaceSmoothStats smooth_on_surface(const std::vector<Face>& faces, const std::vector<char>& candidate,
                                     std::vector<Vec3d>& V, std::vector<Vec3d>& N, const ScalarSource& src,
                                     double iso, const SurfaceSmoothParams& p) {
  SurfaceSmoothStats res;
  const std::size_t nv = V.size();
  // Interior: every edge at the vertex has two faces (not on a hole or the surface's border).
  std::vector<char> movable(candidate.begin(), candidate.end());
  movable.resize(nv, 0);
  FlatMap<int> uses(2 * faces.size());
  for (const Face& f : faces)
    for (int c = 0; c < corners(f); ++c) ++uses[ukey(f[c], f[(c + 1) % corners(f)])];
  uses.for_each([&](std::uint64_t k, int n) {
    if (n != 2) movable[k >> 32] = movable[k & 0xffffffffu] = 0;
  });
  std::vector<int> verts, local(nv, -1);
  for (int v = 0; v < int(nv); ++v)
    if (movable[v]) {
      local[v] = int(verts.size());
      verts.push_back(v);
    }
  // Per movable vertex l: incident faces inc[start[l] .. start[l+1]) in face order, and edge
  // neighbours nbr[2 start[l] .. 2 start[l+1]) (each twice in a closed fan), as flat rows.
  std::vector<std::uint32_t> start(verts.size() + 1, 0);
  for (const Face& f : faces)
    for (int c = 0; c < corners(f); ++c)
      if (local[f[c]] >= 0) ++start[local[f[c]] + 1];
  for (std::size_t l = 0; l < verts.size(); ++l) start[l + 1] += start[l];
  std::vector<int> inc(start.back()), nbr(2 * std::size_t(start.back()));
  {
    std::vector<std::uint32_t> fill(start);
    for (int f = 0; f < int(faces.size()); ++f) {
      const int n = corners(faces[f]);
      for (int c = 0; c < n; ++c) {
        const int l = local[faces[f][c]];
        if (l < 0) continue;
        const std::uint32_t k = fill[l]++;
        inc[k] = f;
        nbr[2 * std::size_t(k)] = faces[f][(c + 1) % n];
        nbr[2 * std::size_t(k) + 1] = faces[f][(c + n - 1) % n];
      }
    }
  }
  const long nm = long(verts.size());
  std::vector<Vec3d> prop(verts.size()), prop_n(verts.size());
  std::vector<char> ok(verts.size());
  const int threads = p.threads > 0 ? p.threads : omp_get_max_threads();
  for (int it = 0; it < p.iterations; ++it) {
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < nm; ++i) {
      const Vec3d& x = V[verts[i]];
      Vec3d avg{0, 0, 0};
      for (std::size_t k = 2 * std::size_t(start[i]); k < 2 * std::size_t(start[i + 1]); ++k) avg = avg + V[nbr[k]];
      avg = avg * (1.0 / double(2 * (start[i + 1] - start[i])));
      Vec3d q, grad;
      ok[i] = snap_to_surface(src, iso, x + (avg - x) * p.lambda, p.spacing, &q, &grad);
      if (ok[i]) {
        prop[i] = q;
        prop_n[i] = normalize(grad);
      }
    }
    for (long i = 0; i < nm; ++i) {
      const int v = verts[i];
      bool accept = ok[i];
      for (std::uint32_t k = start[i]; k < start[i + 1] && accept; ++k) {
        const Face& f = faces[inc[k]];
        // after >= min(before, kMinAgreement): the score before the move matters only when the
        // one after is below kMinAgreement.
        const double after = face_score(f, v, prop[i], prop_n[i], V, N);
        accept = after >= kMinAgreement || after >= face_score(f, v, V[v], N[v], V, N);
      }
      if (accept) {
        V[v] = prop[i];
        N[v] = prop_n[i];
        ++res.moved;
      } else {
        ++res.refused;
      }
    }
  }
  return res;
}

}  // namespace hpv::ldi
