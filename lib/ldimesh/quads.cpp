#include "ldimesh/quads.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "ldimesh/edge_rows.h"

namespace hpv::ldi {

namespace {


// The quad of triangles (a, b, c) and (b, a, d) sharing a -> b: b -> c -> a -> d.
bool merged_quad(const Mesh& m, const std::array<int, 4>& t1, const std::array<int, 4>& t2, int e,
                 std::array<int, 4>& q, double& quality) {
  int a = t1[e], b = t1[(e + 1) % 3], c = t1[(e + 2) % 3];
  int d = -1;
  for (int k = 0; k < 3; ++k)
    if (t2[k] == b && t2[(k + 1) % 3] == a) d = t2[(k + 2) % 3];
  if (d < 0 || d == c) return false;  // opposite orientation, or the same triangle twice
  q = {b, c, a, d};
  const auto& V = m.vertices;
  Vec3d n1 = normalize(cross(V[b] - V[a], V[c] - V[a])), n2 = normalize(cross(V[a] - V[b], V[d] - V[b]));
  if (dot(n1, n2) < 0.9) return false;  // folded: the quad would not be nearly planar
  Vec3d n = n1 + n2;
  double lo = 1e300, hi = 0;
  for (int k = 0; k < 4; ++k) {
    Vec3d p = V[q[(k + 3) % 4]], v = V[q[k]], nx = V[q[(k + 1) % 4]];
    if (!(dot(cross(v - p, nx - v), n) > 0)) return false;  // not convex at this corner
    double len = length(nx - v);
    lo = std::min(lo, len);
    hi = std::max(hi, len);
  }
  quality = lo / hi;
  return true;
}

// The triangles tris of m (the rows' sizes of their edge table).
std::vector<std::array<int, 3>> tri_faces(const Mesh& m, const std::vector<int>& tris) {
  std::vector<std::array<int, 3>> t;
  t.reserve(tris.size());
  for (int f : tris) t.push_back({m.faces[f][0], m.faces[f][1], m.faces[f][2]});
  return t;
}

}  // namespace

Mesh pair_triangles(Mesh m, QuadStats* st) {
  std::vector<int> tris;
  for (int f = 0; f < int(m.faces.size()); ++f)
    if (Mesh::is_triangle(m.faces[f])) tris.push_back(f);
  // Per edge: its first two triangles and how many use it.
  struct Users {
    int f[2] = {-1, -1};
    int n = 0;
  };
  EdgeRows<Users> by_edge(m.vertices.size(), tri_faces(m, tris));
  for (int f : tris)
    for (int e = 0; e < 3; ++e) {
      Users& u = by_edge.at(m.faces[f][e], m.faces[f][(e + 1) % 3]);
      if (u.n < 2) u.f[u.n] = f;
      ++u.n;
    }
  // Each pair once, from its first triangle: the tests are independent (in parallel, up to three
  // per triangle), the candidates kept in triangle and edge order.
  struct Cand { double quality; int f1, f2; std::array<int, 4> q; };
  std::vector<Cand> slots(3 * tris.size());
  std::vector<char> found(3 * tris.size(), 0);
  const long nt = long(tris.size());
#pragma omp parallel for schedule(static)
  for (long i = 0; i < nt; ++i) {
    const int f = tris[i];
    for (int e = 0; e < 3; ++e) {
      const Users& users = *by_edge.find(m.faces[f][e], m.faces[f][(e + 1) % 3]);
      if (users.n != 2) continue;
      int g = users.f[0] == f ? users.f[1] : users.f[0];
      if (g <= f) continue;
      Cand& c = slots[3 * i + e];
      c = Cand{0, f, g, {}};
      found[3 * i + e] = merged_quad(m, m.faces[f], m.faces[g], e, c.q, c.quality);
    }
  }
  std::vector<Cand> cands;
  for (std::size_t k = 0; k < slots.size(); ++k)
    if (found[k]) cands.push_back(slots[k]);
  std::sort(cands.begin(), cands.end(), [](const Cand& x, const Cand& y) {
    return x.quality != y.quality ? x.quality > y.quality : (x.f1 != y.f1 ? x.f1 < y.f1 : x.f2 < y.f2);
  });
  std::vector<char> used(m.faces.size(), 0);
  Mesh out;
  out.vertices = std::move(m.vertices);  // read no more: only faces below
  QuadStats s;
  s.triangles_in = tris.size();
  std::vector<std::array<int, 4>> quads;
  for (const auto& c : cands) {
    if (used[c.f1] || used[c.f2]) continue;
    used[c.f1] = used[c.f2] = 1;
    quads.push_back(c.q);
    ++s.pairs;
  }
  for (int f = 0; f < int(m.faces.size()); ++f)
    if (!used[f]) out.faces.push_back(m.faces[f]);
  out.faces.insert(out.faces.end(), quads.begin(), quads.end());
  s.triangles_left = s.triangles_in - 2 * s.pairs;
  remove_degenerate_faces(out);
  if (st) *st = s;
  return out;
}

}  // namespace hpv::ldi
