#include "ldimesh/surface_smooth.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "ldimesh/distance.h"
#include "ldimesh/edge_rows.h"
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

// Whether v may move to p (normal n): every face at v (faces[inc[b .. e)]) agrees with the
// surface at least kMinAgreement, or no less than before the move. The score before matters
// only when the one after is below kMinAgreement.
bool move_acceptable(const std::vector<Face>& faces, const int* b, const int* e, int v, const Vec3d& p,
                     const Vec3d& n, const std::vector<Vec3d>& V, const std::vector<Vec3d>& N) {
  for (const int* k = b; k != e; ++k) {
    const Face& f = faces[*k];
    const double after = face_score(f, v, p, n, V, N);
    if (!(after >= kMinAgreement || after >= face_score(f, v, V[v], N[v], V, N))) return false;
  }
  return true;
}

// The movable vertices (local indices) in groups that share no face with each other, each in
// increasing order: group g is order[start[g] .. start[g + 1]). Moves are accepted in vertex
// order and a vertex's test reads only the corners of its faces, so the groups can be
// accepted in parallel, each in its order, with the result of the vertex order.
struct Groups {
  std::vector<int> order;
  std::vector<std::uint32_t> start;
};

Groups face_connected_groups(const std::vector<Face>& faces, const std::vector<int>& local, std::size_t nm) {
  std::vector<int> parent(nm);
  for (std::size_t i = 0; i < nm; ++i) parent[i] = int(i);
  auto root = [&](int i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  for (const Face& f : faces) {
    int first = -1;
    for (int c = 0; c < corners(f); ++c) {
      const int l = local[f[c]];
      if (l < 0) continue;
      if (first < 0) {
        first = root(l);
      } else {
        const int r = root(l);
        if (r != first) parent[std::max(r, first)] = std::min(r, first);
        first = std::min(r, first);
      }
    }
  }
  // Groups numbered by their first vertex; a counting sort keeps each in increasing order.
  std::vector<int> group(nm, -1), id_of_root(nm, -1);
  Groups g;
  g.start.push_back(0);
  for (std::size_t i = 0; i < nm; ++i) {
    int& id = id_of_root[root(int(i))];
    if (id < 0) {
      id = int(g.start.size()) - 1;
      g.start.push_back(0);
    }
    group[i] = id;
    ++g.start[id + 1];
  }
  for (std::size_t x = 0; x + 1 < g.start.size(); ++x) g.start[x + 1] += g.start[x];
  g.order.resize(nm);
  std::vector<std::uint32_t> fill(g.start.begin(), g.start.end() - 1);
  for (std::size_t i = 0; i < nm; ++i) g.order[fill[group[i]]++] = int(i);
  return g;
}

}  // namespace

SurfaceSmoothStats smooth_on_surface(const std::vector<Face>& faces, const std::vector<char>& candidate,
                                     std::vector<Vec3d>& V, std::vector<Vec3d>& N, const ScalarSource& src,
                                     double iso, const SurfaceSmoothParams& p) {
  SurfaceSmoothStats res;
  const std::size_t nv = V.size();
  // Interior: every edge at the vertex has two faces (not on a hole or the surface's border).
  std::vector<char> movable(candidate.begin(), candidate.end());
  movable.resize(nv, 0);
  EdgeRows<int> uses(nv, faces);
  for (const Face& f : faces)
    for (int c = 0; c < corners(f); ++c) ++uses.at(f[c], f[(c + 1) % corners(f)]);
  uses.for_each([&](int a, int b, int n) {
    if (n != 2) movable[a] = movable[b] = 0;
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
  const Groups groups = face_connected_groups(faces, local, verts.size());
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
    std::size_t moved = 0;
    const long ngroups = long(groups.start.size()) - 1;
#pragma omp parallel for schedule(dynamic, 16) num_threads(threads) reduction(+ : moved)
    for (long g = 0; g < ngroups; ++g)
      for (std::uint32_t r = groups.start[g]; r < groups.start[g + 1]; ++r) {
        const int i = groups.order[r];
        const int v = verts[i];
        if (ok[i] && move_acceptable(faces, inc.data() + start[i], inc.data() + start[i + 1], v, prop[i], prop_n[i], V, N)) {
          V[v] = prop[i];
          N[v] = prop_n[i];
          ++moved;
        }
      }
    res.moved += moved;
    res.refused += verts.size() - moved;
  }
  return res;
}

}  // namespace hpv::ldi
