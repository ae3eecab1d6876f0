#include "ldimesh/quad_paths.h"

#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <functional>
#include <limits>
#include <utility>
#include <vector>

#include "ldimesh/distance.h"
#include "ldimesh/edge_faces.h"
#include "ldimesh/surface_smooth.h"
#include "ldimesh/vertex_faces.h"

namespace hpv::ldi {

namespace {

using Face = std::array<int, 4>;


// The mesh being converted: faces are removed (alive = 0) and appended, never renumbered.
class Work {
 public:
  Work(const Mesh& m, const ScalarSource& src, double iso)
      : src_(src), iso_(iso), edges_(m.vertices.size(), m.faces) {
    mesh.vertices = m.vertices;
    // Paths append a few percent of faces: room for the input ones, not regrown while copying.
    mesh.faces.reserve(m.faces.size());
    alive.reserve(m.faces.size());
    centroids_.reserve(m.faces.size());
    for (const Face& f : m.faces) add(f);
  }

  Mesh mesh;
  std::vector<char> alive;

  void add(const Face& f) {
    const int id = int(mesh.faces.size());
    mesh.faces.push_back(f);
    alive.push_back(1);
    centroids_.push_back(centroid_of(f));
    edges_.link(id, f);
  }
  void remove(int id) {
    alive[id] = 0;
    edges_.unlink(id, mesh.faces[id]);
  }
  // The face across corner c's edge of face id, or -1 (border, non-manifold).
  int across(int id, int c) const {
    const Face& f = mesh.faces[id];
    const EdgeFaces* e = edges_.find(f[c], f[(c + 1) % corners(f)]);  // add() made it
    if (e->n != 2) return -1;
    return e->f[0] == id ? e->f[1] : e->f[0];
  }
  // Vertices do not move while paths are converted, so each face's centroid is found once.
  const Vec3d& centroid(int id) const { return centroids_[id]; }
  Vec3d normal_at(int v) const { return normalize(src_.gradient(mesh.vertices[v])); }
  // A new vertex on the surface near p, found along dir, else by Newton steps from p; -1 if the
  // surface is out of reach.
  int new_vertex(const Vec3d& p, const Vec3d& dir, double reach) {
    Vec3d q;
    bool found = length(dir) > 1e-6 && snap_along(src_, iso_, p, normalize(dir), reach, &q);
    if (!found && !snap_to_surface(src_, iso_, p, reach, &q)) return -1;
    mesh.vertices.push_back(q);
    edges_.add_vertices(mesh.vertices.size());
    return int(mesh.vertices.size()) - 1;
  }

 private:
  Vec3d centroid_of(const Face& f) const {
    Vec3d s{0, 0, 0};
    for (int c = 0; c < corners(f); ++c) s = s + mesh.vertices[f[c]];
    return s * (1.0 / corners(f));
  }

  const ScalarSource& src_;
  double iso_;
  EdgeFaceTable edges_;
  std::vector<Vec3d> centroids_;
};

// A path of faces and the edges it crosses (crossed[i] between faces[i] and faces[i + 1]; two
// faces may share two edges, so the edge is recorded, not found again).
struct Path {
  std::vector<int> faces;
  std::vector<std::uint64_t> crossed;
};

// Dijkstra over faces from triangle s through quads to the nearest other triangle. A search
// reaches a few hundred faces of a mesh of millions: the distance and predecessor arrays are
// kept between searches, and only the entries a search set are reset after it.
class PathSearch {
 public:
  // The path s ... t (empty if none within max_path).
  Path shortest_path(const Work& w, int s, double max_path) {
    grow(w.mesh.faces.size());
    Path p = search(w, s, max_path);
    for (int f : touched_) dist_[f] = kUnreached;
    touched_.clear();
    heap_.clear();
    return p;
  }

 private:
  static constexpr double kUnreached = std::numeric_limits<double>::infinity();
  using Item = std::pair<double, int>;

  void grow(std::size_t faces) {
    if (dist_.size() < faces) {
      dist_.resize(faces, kUnreached);
      from_.resize(faces);
    }
  }
  void reach(int f, double d, int prev, std::uint64_t edge) {
    if (dist_[f] == kUnreached) touched_.push_back(f);
    dist_[f] = d;
    from_[f] = {prev, edge};
    // The queue of std::priority_queue<Item, vector, greater> (same order of pops).
    heap_.emplace_back(d, f);
    std::push_heap(heap_.begin(), heap_.end(), std::greater<Item>());
  }
  Path search(const Work& w, int s, double max_path) {
    touched_.push_back(s);
    dist_[s] = 0;
    heap_.emplace_back(0, s);
    while (!heap_.empty()) {
      std::pop_heap(heap_.begin(), heap_.end(), std::greater<Item>());
      auto [d, f] = heap_.back();
      heap_.pop_back();
      if (d > dist_[f]) continue;
      if (f != s && Mesh::is_triangle(w.mesh.faces[f])) {
        // A neighbour of s: the two would become two quads sharing two edges around a valence-2
        // vertex (pairing already refused them as one quad); look farther.
        if (from_[f].first == s) continue;
        return path_to(s, f);
      }
      const Face& ff = w.mesh.faces[f];
      const Vec3d& cf = w.centroid(f);
      for (int c = 0; c < corners(ff); ++c) {
        int g = w.across(f, c);
        if (g < 0 || !w.alive[g]) continue;
        double nd = d + length(w.centroid(g) - cf);
        if (nd > max_path || dist_[g] <= nd) continue;
        reach(g, nd, f, ukey(ff[c], ff[(c + 1) % corners(ff)]));
      }
    }
    return {};
  }
  Path path_to(int s, int t) const {
    Path p;
    for (int x = t; x != s; x = from_[x].first) {
      p.faces.push_back(x);
      p.crossed.push_back(from_[x].second);
    }
    p.faces.push_back(s);
    std::reverse(p.faces.begin(), p.faces.end());
    std::reverse(p.crossed.begin(), p.crossed.end());
    return p;
  }

  std::vector<double> dist_;
  std::vector<std::pair<int, std::uint64_t>> from_;
  std::vector<int> touched_;
  std::vector<Item> heap_;
};

// The corner of face f whose edge has key k.
int corner_of_edge(const Face& f, std::uint64_t k) {
  for (int c = 0; c < corners(f); ++c)
    if (ukey(f[c], f[(c + 1) % corners(f)]) == k) return c;
  return -1;
}

Face rotated(const Face& q, int k) { return {q[k % 4], q[(k + 1) % 4], q[(k + 2) % 4], q[(k + 3) % 4]}; }

// The faces replacing face f when the edges at corners `cut` (one for a triangle, two for a
// quad) are split at the vertices mid[] (mid[i] on the edge at cut[i]); empty if a quad's
// centre vertex cannot be put on the surface.
std::vector<Face> split_face(Work& w, const Face& f, const std::vector<int>& cut, const std::vector<int>& mid) {
  if (Mesh::is_triangle(f)) {
    int c = cut[0];
    int x = f[c], y = f[(c + 1) % 3], z = f[(c + 2) % 3];
    return {{mid[0], y, z, x}};  // starts at the new vertex: both halves along 0-2 have area
  }
  int a = cut[0], b = cut[1], ma = mid[0], mb = mid[1];
  if ((b - a + 4) % 4 == 2) {  // straight through: two quads
    Face q = rotated(f, a);
    return {{q[0], ma, mb, q[3]}, {ma, q[1], q[2], mb}};
  }
  if ((a - b + 4) % 4 == 1) {  // order the two cut edges as (0, 1) and (1, 2)
    std::swap(a, b);
    std::swap(ma, mb);
  }
  Face q = rotated(f, a);
  Vec3d centre = (w.mesh.vertices[q[0]] + w.mesh.vertices[q[1]] + w.mesh.vertices[q[2]] + w.mesh.vertices[q[3]]) * 0.25;
  Vec3d dir = w.normal_at(q[0]) + w.normal_at(q[1]) + w.normal_at(q[2]) + w.normal_at(q[3]);
  double reach = 0.5 * length(w.mesh.vertices[q[2]] - w.mesh.vertices[q[0]]);
  int o = w.new_vertex(centre, dir, reach);
  if (o < 0) return {};  // no centre on the surface: the path is given up
  return {{ma, q[1], mb, o}, {q[0], ma, o, q[3]}, {o, mb, q[2], q[3]}};
}

// Faces that keep the mesh valid: no degenerate face, each oriented like the gradient.
bool acceptable(const Work& w, const std::vector<Face>& faces) {
  for (const Face& f : faces) {
    if (is_degenerate(w.mesh, f)) return false;
    const auto& V = w.mesh.vertices;
    Vec3d n = cross(V[f[2]] - V[f[0]], V[f[3]] - V[f[1]]);
    Vec3d ref = w.normal_at(f[0]) + w.normal_at(f[1]) + w.normal_at(f[2]) + w.normal_at(f[3]);
    if (!(dot(n, ref) > 0)) return false;
  }
  return true;
}

// Converts the path's faces; false (nothing changed) if a new face would be invalid.
bool convert_path(Work& w, const Path& path) {
  const std::size_t vertices_before = w.mesh.vertices.size();
  const std::size_t k = path.faces.size();
  // The vertex on each crossed edge, shared by the faces on both sides.
  std::vector<int> mids;
  for (std::uint64_t e : path.crossed) {
    int u = int(e >> 32), v = int(e & 0xffffffffu);
    const Vec3d &pu = w.mesh.vertices[u], &pv = w.mesh.vertices[v];
    mids.push_back(w.new_vertex((pu + pv) * 0.5, w.normal_at(u) + w.normal_at(v), 0.5 * length(pu - pv)));
    if (mids.back() < 0) {
      w.mesh.vertices.resize(vertices_before);
      return false;
    }
  }
  std::vector<Face> made;
  for (std::size_t i = 0; i < k; ++i) {
    const Face& f = w.mesh.faces[path.faces[i]];
    std::vector<int> cut, mid;
    if (i > 0) {
      cut.push_back(corner_of_edge(f, path.crossed[i - 1]));
      mid.push_back(mids[i - 1]);
    }
    if (i + 1 < k) {
      cut.push_back(corner_of_edge(f, path.crossed[i]));
      mid.push_back(mids[i]);
    }
    std::vector<Face> parts = split_face(w, f, cut, mid);
    if (parts.empty()) {
      w.mesh.vertices.resize(vertices_before);
      return false;
    }
    made.insert(made.end(), parts.begin(), parts.end());
  }
  if (!acceptable(w, made)) {
    w.mesh.vertices.resize(vertices_before);
    return false;
  }
  for (int f : path.faces) w.remove(f);
  for (const Face& f : made) w.add(f);
  return true;
}

// Quads sharing two edges around a vertex of valence 2, (v, a, x, b) and (v, b, y, a), become
// one quad (a, x, b, y) (the thesis's last clean-up; split along its diagonal the pair would
// use that diagonal twice). Returns the merges; faces are marked dead in `alive`.
std::size_t merge_double_neighbours(Mesh& out, const ScalarSource& src) {
  const std::size_t nv = out.vertices.size();
  VertexFaces inc(nv, [&](auto&& visit) {
    for (int f = 0; f < int(out.faces.size()); ++f)
      for (int c = 0; c < corners(out.faces[f]); ++c) visit(f, out.faces[f][c]);
  });
  std::vector<char> dead(out.faces.size(), 0);
  std::size_t merges = 0;
  for (std::size_t v = 0; v < nv; ++v) {
    if (inc.size(int(v)) != 2) continue;
    int f1 = inc.at(int(v), 0), f2 = inc.at(int(v), 1);
    if (dead[f1] || dead[f2] || Mesh::is_triangle(out.faces[f1]) || Mesh::is_triangle(out.faces[f2])) continue;
    auto from_v = [&](int f) {
      const Face& q = out.faces[f];
      int c = 0;
      while (q[c] != int(v)) ++c;
      return rotated(q, c);
    };
    Face q1 = from_v(f1), q2 = from_v(f2);  // (v, a, x, b) and (v, b, y, a)
    if (q2[1] != q1[3] || q2[3] != q1[1]) continue;
    Face merged{q1[1], q1[2], q1[3], q2[2]};
    if (merged[1] == merged[3] || is_degenerate(out, merged)) continue;
    const auto& V = out.vertices;
    Vec3d n = cross(V[merged[2]] - V[merged[0]], V[merged[3]] - V[merged[1]]);
    Vec3d ref{0, 0, 0};
    for (int c = 0; c < 4; ++c) ref = ref + normalize(src.gradient(V[merged[c]]));
    if (!(dot(n, ref) > 0)) continue;
    out.faces[f1] = merged;
    dead[f2] = 1;
    for (int c = 0; c < 4; ++c) {
      inc.erase_all(q2[c], f2);
      if (q2[c] != int(v)) inc.add_unique(q2[c], f1);
    }
    inc.clear(int(v));
    ++merges;
  }
  std::size_t w = 0;
  for (std::size_t f = 0; f < out.faces.size(); ++f)
    if (!dead[f]) out.faces[w++] = out.faces[f];
  out.faces.resize(w);
  return merges;
}

// Smoothing of the corners of the faces the paths made (the new vertices sit on edge midpoints
// and quad centres, the converted triangles have a straight angle there).
SurfaceSmoothStats smooth_new_faces(Mesh& out, std::size_t original_faces, const std::vector<char>& alive,
                                    const ScalarSource& src, double iso, const QuadPathParams& p) {
  std::vector<char> candidate(out.vertices.size(), 0);
  // out.faces lists the alive faces in order; the made ones are those appended to the work mesh.
  std::size_t kept_original = 0;
  for (std::size_t f = 0; f < original_faces; ++f) kept_original += alive[f];
  for (std::size_t f = kept_original; f < out.faces.size(); ++f)
    for (int c = 0; c < corners(out.faces[f]); ++c) candidate[out.faces[f][c]] = 1;
  std::vector<Face> faces;
  for (const Face& f : out.faces) {
    bool touch = false;
    for (int c = 0; c < corners(f); ++c) touch |= candidate[f[c]] != 0;
    if (touch) faces.push_back(f);
  }
  // Normals at the candidates and every corner of their faces, each once, in parallel.
  std::vector<char> need(candidate);
  for (const Face& f : faces)
    for (int c = 0; c < corners(f); ++c) need[f[c]] = 1;
  std::vector<Vec3d> N(out.vertices.size());
  const long nv = long(N.size());
#pragma omp parallel for schedule(dynamic, 1024) num_threads(p.threads > 0 ? p.threads : omp_get_max_threads())
  for (long v = 0; v < nv; ++v)
    if (need[v]) N[v] = normalize(src.gradient(out.vertices[v]));
  SurfaceSmoothParams sp;
  sp.iterations = p.smooth_iterations;
  sp.spacing = p.spacing;
  sp.threads = p.threads;
  return smooth_on_surface(faces, candidate, out.vertices, N, src, iso, sp);
}

}  // namespace

Mesh split_along_paths(const Mesh& m, const ScalarSource& src, double iso, const QuadPathParams& p,
                       QuadPathStats* st) {
  QuadPathStats s;
  Work w(m, src, iso);
  PathSearch search;
  const std::size_t nf = w.mesh.faces.size();
  for (std::size_t f = 0; f < nf; ++f) s.triangles_in += Mesh::is_triangle(w.mesh.faces[f]);
  // Triangles in face order; each search starts from a triangle still present.
  for (std::size_t f = 0; f < nf; ++f) {
    if (!w.alive[f] || !Mesh::is_triangle(w.mesh.faces[f])) continue;
    Path path = search.shortest_path(w, int(f), p.max_path);
    if (path.faces.empty()) continue;
    std::size_t before = w.mesh.vertices.size();
    if (convert_path(w, path)) {
      ++s.paths;
      s.vertices_added += w.mesh.vertices.size() - before;
    }
  }
  Mesh out;
  out.vertices = std::move(w.mesh.vertices);
  out.faces.reserve(w.mesh.faces.size());
  for (std::size_t f = 0; f < w.mesh.faces.size(); ++f)
    if (w.alive[f]) {
      out.faces.push_back(w.mesh.faces[f]);
      s.triangles_left += Mesh::is_triangle(w.mesh.faces[f]);
    }
  if (p.smooth_iterations > 0) {
    SurfaceSmoothStats sm = smooth_new_faces(out, nf, w.alive, src, iso, p);
    s.smoothed = sm.moved;
    s.refused = sm.refused;
  }
  s.merges = merge_double_neighbours(out, src);
  compact(out);
  if (st) *st = s;
  return out;
}

}  // namespace hpv::ldi
