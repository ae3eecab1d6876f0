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
        edges_(m.vertices.size(), m.faces),
        changed_(m.vertices.size(), 0) {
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

  // One pass over the edges present when it starts, in key order; returns the flips made.
  // An edge whose last try failed is tried again only if a flip since then may have changed
  // its test (changed_ below): few edges flip after the first pass, and the rest would fail
  // exactly as before.
  std::size_t pass() {
    list_edges();
    std::size_t done = 0;
    for (std::size_t i = 0; i < keys_.size(); ++i) {
      ++clock_;
      const bool unchanged = unchanged_since(keys_[i], tried_[i]);
      tried_[i] = clock_;
      if (!unchanged) done += try_flip(keys_[i]);
    }
    return done;
  }

 private:
  // keys_: all edges now, sorted; tried_: when each was last tried (0: never), carried over
  // from the last list.
  void list_edges() {
    std::vector<std::uint64_t> keys = edges_.sorted_keys(), tried(keys.size(), 0);
    std::size_t j = 0;
    for (std::size_t i = 0; i < keys.size(); ++i) {
      while (j < keys_.size() && keys_[j] < keys[i]) ++j;
      if (j < keys_.size() && keys_[j] == keys[i]) tried[i] = tried_[j];
    }
    keys_.swap(keys);
    tried_.swap(tried);
  }

  // Whether edge k's test still fails as at its last try (at clock `tried`). The test reads
  // the edge's two faces, the valences of their corners and which edges join those corners; a
  // flip changes only the faces, valences and edges of its hexagon, and then marks every
  // corner of a face at a hexagon vertex, the edge's ends among them.
  bool unchanged_since(std::uint64_t k, std::uint64_t tried) const {
    const int u = int(k >> 32), v = int(k & 0xffffffffu);
    return tried > all_changed_ && changed_[u] < tried && changed_[v] < tried;
  }

  // After a flip of hexagon h into faces fa and fb: marks the corners of the faces at each
  // hexagon vertex as changed now, or everything where those faces cannot be listed.
  void note_flip(const int (&h)[6], int fa, int fb) {
    for (int x : h) {
      const Face& qa = m_.faces[fa];
      const bool in_a = qa[0] == x || qa[1] == x || qa[2] == x || qa[3] == x;
      if (!mark_faces_at(x, in_a ? fa : fb)) all_changed_ = clock_;
    }
  }

  // Marks the corners of every face at x, found by walking around x from face `start`; false
  // where the walk does not find every edge at x once (x not inside one consistently oriented
  // fan), as the count of valence_ tells.
  bool mark_faces_at(int x, int start) {
    constexpr int kMaxFan = 32;
    const int edges_at_x = valence_[x];
    if (edges_at_x > kMaxFan) return false;
    int ends[kMaxFan];  // the other ends of the edges at x, in walk order
    int count = 0, f = start;
    do {
      const Face& q = m_.faces[f];
      const int n = corners(q);
      int c = 0;
      while (c < n && q[c] != x) ++c;
      if (c == n || count == edges_at_x) return false;
      const EdgeFaces* e = edges_.find(x, q[(c + 1) % n]);
      if (!e || e->n != 2) return false;
      ends[count++] = q[(c + 1) % n];
      f = e->f[0] == f ? e->f[1] : e->f[0];
    } while (f != start);
    if (count != edges_at_x) return false;
    for (int i = 0; i < count; ++i)
      for (int j = 0; j < i; ++j)
        if (ends[i] == ends[j]) return false;
    // Every face at x has an edge at x, and each of those edges has exactly these two faces.
    for (int i = 0; i < count; ++i) {
      const EdgeFaces* e = edges_.find(x, ends[i]);
      for (int g : e->f)
        for (int c = 0; c < corners(m_.faces[g]); ++c) changed_[m_.faces[g][c]] = clock_;
    }
    return true;
  }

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
    note_flip(h, fa, fb);
    return true;
  }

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
  std::vector<std::uint64_t> keys_, tried_;  // see list_edges()
  // Per vertex, the clock of the last flip that may have changed a test reading it; clock_
  // counts the edges taken, all_changed_ is the last flip after which nothing was skipped.
  std::vector<std::uint64_t> changed_;
  std::uint64_t clock_ = 0, all_changed_ = 0;
};

}  // namespace

void flip_quads_for_valence(Mesh& m, const ScalarSource& src, int passes, QuadFlipStats* st) {
  QuadFlipStats s;
  QuadMesh q(m, src);
  s.irregular_before = q.irregular();
  for (int pass = 0; pass < passes; ++pass) {
    const std::size_t done = q.pass();
    s.flips += done;
    if (done == 0) break;
  }
  s.irregular_after = q.irregular();
  if (st) *st = s;
}

}  // namespace hpv::ldi
