#include "ldimesh/quad_flips.h"

#include <algorithm>
#include <cstdint>
#include <vector>

#include "ldimesh/flat_map.h"
#include "ldimesh/surface_smooth.h"

namespace hpv::ldi {

namespace {

using Face = std::array<int, 4>;

// Lookups this many keys ahead are announced to the cache.
constexpr std::size_t kPrefetchAhead = 16;

Face rotated(const Face& q, int k) { return {q[k % 4], q[(k + 1) % 4], q[(k + 2) % 4], q[(k + 3) % 4]}; }

struct EdgeFaces {
  int f[2] = {-1, -1};
  int n = 0;
};

class QuadMesh {
 public:
  // About two edges per quad: the edge table is sized once, not regrown.
  QuadMesh(Mesh& m, const ScalarSource& src)
      : m_(m), valence_(m.vertices.size(), 0), border_(m.vertices.size(), 0), edges_(2 * m.faces.size()) {
    for (int f = 0; f < int(m.faces.size()); ++f) link(f);
    edges_.for_each([&](std::uint64_t k, const EdgeFaces& e) {
      ++valence_[k >> 32];
      ++valence_[k & 0xffffffffu];
      if (e.n != 2) border_[k >> 32] = border_[k & 0xffffffffu] = 1;
    });
    normals_.resize(m.vertices.size());
    const long nv = long(normals_.size());
#pragma omp parallel for schedule(static)
    for (long v = 0; v < nv; ++v) normals_[v] = normalize(src.gradient(m.vertices[v]));
  }

  std::size_t irregular() const {
    std::size_t n = 0;
    for (std::size_t v = 0; v < valence_.size(); ++v) n += !border_[v] && valence_[v] > 0 && valence_[v] != 4;
    return n;
  }

  // The keys of all edges now, sorted. After the first call, the keys of the last call merged
  // with the edges made since, less those gone: the same list without sorting all edges again.
  const std::vector<std::uint64_t>& edge_keys() {
    if (!listed_) {
      keys_.reserve(edges_.size());
      edges_.for_each([&](std::uint64_t k, const EdgeFaces&) { keys_.push_back(k); });
      std::sort(keys_.begin(), keys_.end());
      listed_ = true;
    } else {
      std::sort(created_.begin(), created_.end());
      std::vector<std::uint64_t> merged(keys_.size() + created_.size());
      merged.erase(std::merge(keys_.begin(), keys_.end(), created_.begin(), created_.end(), merged.begin()),
                   merged.end());
      merged.erase(std::unique(merged.begin(), merged.end()), merged.end());
      keys_.clear();
      for (std::size_t i = 0; i < merged.size(); ++i) {
        if (i + kPrefetchAhead < merged.size()) edges_.prefetch(merged[i + kPrefetchAhead]);
        if (edges_.contains(merged[i])) keys_.push_back(merged[i]);
      }
    }
    created_.clear();
    return keys_;
  }

  void prefetch(std::uint64_t k) const { edges_.prefetch(k); }

  // Turns edge k if that improves the valences; returns whether it did.
  bool try_flip(std::uint64_t k) {
    const EdgeFaces* e = edges_.find(k);
    if (!e || e->n != 2) return false;
    int fa = e->f[0], fb = e->f[1];
    if (Mesh::is_triangle(m_.faces[fa]) || Mesh::is_triangle(m_.faces[fb])) return false;
    int u = int(k >> 32), v = int(k & 0xffffffffu);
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
      if (e < best_e && len <= 1.2 * length(m_.vertices[u] - m_.vertices[v]) && !edges_.contains(ukey(h[s], h[s + 3]))) {
        best = s;
        best_e = e;
      }
    }
    if (best < 0) return false;
    const int s = best;
    Face qa{h[s], h[s + 1], h[s + 2], h[s + 3]}, qb{h[s + 3], h[(s + 4) % 6], h[(s + 5) % 6], h[s]};
    if (!valid(qa) || !valid(qb)) return false;
    unlink(fa);
    unlink(fb);
    m_.faces[fa] = qa;
    m_.faces[fb] = qb;
    link(fa);
    link(fb);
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
  bool valid(const Face& q) const {
    if (is_degenerate(m_, q)) return false;
    const auto& V = m_.vertices;
    for (int c = 0; c < 4; ++c) {
      int a = q[(c + 3) % 4], b = q[c], d = q[(c + 1) % 4];
      if (triangle_agreement(V[a], V[b], V[d], normals_[a], normals_[b], normals_[d]) < kMinAgreement) return false;
    }
    return true;
  }
  void link(int f) {
    const Face& q = m_.faces[f];
    for (int c = 0; c < corners(q); ++c) {
      const std::uint64_t k = ukey(q[c], q[(c + 1) % corners(q)]);
      EdgeFaces& e = edges_[k];
      // New (unlink erases edges whose count drops to 0); before the first list all are new.
      if (e.n == 0 && listed_) created_.push_back(k);
      if (e.n < 2) e.f[e.n] = f;
      ++e.n;
    }
  }
  void unlink(int f) {
    const Face& q = m_.faces[f];
    for (int c = 0; c < corners(q); ++c) {
      const std::uint64_t k = ukey(q[c], q[(c + 1) % corners(q)]);
      EdgeFaces& e = *edges_.find(k);  // link() made it
      if (e.f[0] == f) {
        e.f[0] = e.f[1];
        e.f[1] = -1;
      } else if (e.f[1] == f) {
        e.f[1] = -1;
      }
      if (--e.n == 0) edges_.erase(k);
    }
  }

  Mesh& m_;
  std::vector<int> valence_;
  std::vector<char> border_;
  std::vector<Vec3d> normals_;
  FlatMap<EdgeFaces> edges_;
  std::vector<std::uint64_t> keys_, created_;  // edge_keys(): the last list, edges made since
  bool listed_ = false;
};

}  // namespace

void flip_quads_for_valence(Mesh& m, const ScalarSource& src, int passes, QuadFlipStats* st) {
  QuadFlipStats s;
  QuadMesh q(m, src);
  s.irregular_before = q.irregular();
  for (int pass = 0; pass < passes; ++pass) {
    std::size_t done = 0;
    const std::vector<std::uint64_t>& keys = q.edge_keys();
    for (std::size_t i = 0; i < keys.size(); ++i) {
      if (i + kPrefetchAhead < keys.size()) q.prefetch(keys[i + kPrefetchAhead]);
      done += q.try_flip(keys[i]);
    }
    s.flips += done;
    if (done == 0) break;
  }
  s.irregular_after = q.irregular();
  if (st) *st = s;
}

}  // namespace hpv::ldi
