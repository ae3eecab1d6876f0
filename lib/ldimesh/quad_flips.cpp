#include "ldimesh/quad_flips.h"

#include <algorithm>
#include <cstdint>
#include <vector>

#include "ldimesh/edge_faces.h"
#include "ldimesh/surface_smooth.h"

namespace hpv::ldi {

namespace {

using Face = std::array<int, 4>;

Face rotated(const Face& q, int k) { return {q[k % 4], q[(k + 1) % 4], q[(k + 2) % 4], q[(k + 3) % 4]}; }

class QuadMesh {
 public:
  QuadMesh(Mesh& m, const ScalarSource& src)
      : m_(m),
        src_(src),
        valence_(m.vertices.size(), 0),
        border_(m.vertices.size(), 0),
        normals_(m.vertices.size()),
        normal_known_(m.vertices.size(), 0),
        edges_(m.vertices.size(), m.faces) {
    for (int f = 0; f < int(m.faces.size()); ++f) edges_.link(f, m.faces[f]);
    edges_.for_each([&](int a, int b, const EdgeFaces& e) {
      ++valence_[a];
      ++valence_[b];
      if (e.n != 2) border_[a] = border_[b] = 1;
    });
  }

  std::size_t irregular() const {
    std::size_t n = 0;
    for (std::size_t v = 0; v < valence_.size(); ++v) n += !border_[v] && valence_[v] > 0 && valence_[v] != 4;
    return n;
  }

  // The keys of all edges now, sorted: a pass tries the edges present when it starts.
  std::vector<std::uint64_t> edge_keys() const { return edges_.sorted_keys(); }

  // Turns edge k if that improves the valences; returns whether it did.
  bool try_flip(std::uint64_t k) {
    const int u = int(k >> 32), v = int(k & 0xffffffffu);
    const EdgeFaces* e = edges_.find(u, v);
    if (!e || e->n != 2) return false;
    int fa = e->f[0], fb = e->f[1];
    if (Mesh::is_triangle(m_.faces[fa]) || Mesh::is_triangle(m_.faces[fb])) return false;
    Face A = from_edge(m_.faces[fa], u, v), B = from_edge(m_.faces[fb], v, u);
    if (A[0] < 0) {  // the edge runs v -> u in fa
      std::swap(fa, fb);
      A = from_edge(m_.faces[fa], u, v);
      B = from_edge(m_.faces[fb], v, u);
    }
    if (A[0] < 0 || B[0] < 0) return false;
    // Hexagon v, a1, a2, u, b1, b2 (A = u v a1 a2, B = v u b1 b2).
    const int h[6] = {v, A[2], A[3], u, B[2], B[3]};
    for (int x : h)
      if (border_[x]) return false;
    for (int i = 0; i < 6; ++i)
      for (int j = i + 1; j < 6; ++j)
        if (h[i] == h[j]) return false;
    auto energy = [&](const int* dv) {
      int e = 0;
      for (int i = 0; i < 6; ++i) e += (valence_[h[i]] + dv[i] - 4) * (valence_[h[i]] + dv[i] - 4);
      return e;
    };
    const int none[6] = {0, 0, 0, 0, 0, 0};
    const int e0 = energy(none);
    // Diagonal h1-h4 or h2-h5 instead of h0-h3.
    int best = -1, best_e = e0;
    for (int s = 1; s <= 2; ++s) {
      int dv[6] = {-1, 0, 0, -1, 0, 0};
      dv[s] = dv[s + 3] = 1;
      int e = energy(dv);
      // Not at the cost of shape: the new middle edge at most 20% longer than the old one.
      double len = length(m_.vertices[h[s]] - m_.vertices[h[s + 3]]);
      if (e < best_e && len <= 1.2 * length(m_.vertices[u] - m_.vertices[v]) && !edges_.contains(h[s], h[s + 3])) {
        best = s;
        best_e = e;
      }
    }
    if (best < 0) return false;
    const int s = best;
    Face qa{h[s], h[s + 1], h[s + 2], h[s + 3]}, qb{h[s + 3], h[(s + 4) % 6], h[(s + 5) % 6], h[s]};
    if (!valid(qa) || !valid(qb)) return false;
    edges_.unlink(fa, m_.faces[fa]);
    edges_.unlink(fb, m_.faces[fb]);
    m_.faces[fa] = qa;
    m_.faces[fb] = qb;
    edges_.link(fa, qa);
    edges_.link(fb, qb);
    --valence_[u];
    --valence_[v];
    ++valence_[h[s]];
    ++valence_[h[s + 3]];
    return true;
  }

 private:
  // q rotated so that it starts with the edge a -> b, or {-1, ...} if it has no such edge.
  static Face from_edge(const Face& q, int a, int b) {
    for (int c = 0; c < 4; ++c)
      if (q[c] == a && q[(c + 1) % 4] == b) return rotated(q, c);
    return {-1, -1, -1, -1};
  }
  // Convex and close to the surface's orientation at every corner, not degenerate.
  bool valid(const Face& q) {
    if (is_degenerate(m_, q)) return false;
    const auto& V = m_.vertices;
    for (int c = 0; c < 4; ++c) {
      int a = q[(c + 3) % 4], b = q[c], d = q[(c + 1) % 4];
      if (triangle_agreement(V[a], V[b], V[d], normal(a), normal(b), normal(d)) < kMinAgreement) return false;
    }
    return true;
  }
  // The unit gradient at vertex v, evaluated when first asked: only the corners of proposed
  // flips need one (vertices do not move here), a few percent of the mesh.
  const Vec3d& normal(int v) {
    if (!normal_known_[v]) {
      normals_[v] = normalize(src_.gradient(m_.vertices[v]));
      normal_known_[v] = 1;
    }
    return normals_[v];
  }
  Mesh& m_;
  const ScalarSource& src_;
  std::vector<int> valence_;
  std::vector<char> border_;
  std::vector<Vec3d> normals_;
  std::vector<char> normal_known_;
  EdgeFaceTable edges_;
};

}  // namespace

void flip_quads_for_valence(Mesh& m, const ScalarSource& src, int passes, QuadFlipStats* st) {
  QuadFlipStats s;
  QuadMesh q(m, src);
  s.irregular_before = q.irregular();
  for (int pass = 0; pass < passes; ++pass) {
    std::size_t done = 0;
    for (std::uint64_t k : q.edge_keys()) done += q.try_flip(k);
    s.flips += done;
    if (done == 0) break;
  }
  s.irregular_after = q.irregular();
  if (st) *st = s;
}

}  // namespace hpv::ldi
