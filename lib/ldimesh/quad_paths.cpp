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
#include "ldimesh/flat_map.h"
#include "ldimesh/surface_smooth.h"
#include "ldimesh/vertex_faces.h"

namespace hpv::ldi {

namespace {

using Face = std::array<int, 4>;


// The mesh being converted: faces are removed (alive = 0) and appended, never renumbered.
class Work {
 public:
  // Takes the mesh's vertices over (the caller's copy would stay alive beside this one).
  Work(Mesh m, const ScalarSource& src, double iso)
      : src_(src), iso_(iso), edges_(m.vertices.size(), m.faces) {
    // Paths append a few percent of vertices and faces: room for them beside the input ones, so
    // that neither regrows (a copy of the whole array, and its new pages) while paths convert.
    const std::size_t nv = m.vertices.size() + m.vertices.size() / 8, nf = m.faces.size() + m.faces.size() / 8;
    mesh.vertices = std::move(m.vertices);
    mesh.vertices.reserve(nv);
    mesh.faces.reserve(nf);
    alive.reserve(nf);
    centroids_.reserve(nf);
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
  const ScalarSource& source() const { return src_; }
  double iso() const { return iso_; }
  void add_vertex(const Vec3d& q) {
    mesh.vertices.push_back(q);
    edges_.add_vertices(mesh.vertices.size());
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
// reaches a few hundred faces of a mesh of millions: their distances and predecessors live in a
// small hash table kept between searches (it stays in the cache, where arrays over all faces
// cost a miss per face and tens of megabytes per thread), and only the entries a search set are
// removed after it.
class PathSearch {
 public:
  // The path s ... t (empty if none within max_path).
  Path shortest_path(const Work& w, int s, double max_path) {
    popped_.clear();
    Path p = search(w, s, max_path);
    for (int f : touched_) reached_.erase(std::uint64_t(f));
    touched_.clear();
    heap_.clear();
    return p;
  }
  // The faces the last search took from its queue: it read only their edges and the faces
  // across them (and a path's conversion only the path's faces, some of these).
  const std::vector<int>& popped() const { return popped_; }

 private:
  static constexpr double kUnreached = std::numeric_limits<double>::infinity();
  using Item = std::pair<double, int>;
  // A reached face: its distance from s, the face before it and the edge between them.
  struct Reached {
    double dist = kUnreached;
    int prev = -1;
    std::uint64_t edge = 0;
  };

  double dist(int f) const {
    const Reached* r = reached_.find(std::uint64_t(f));
    return r ? r->dist : kUnreached;
  }
  void reach(int f, double d, int prev, std::uint64_t edge) {
    Reached& r = reached_[std::uint64_t(f)];
    if (r.dist == kUnreached) touched_.push_back(f);
    r = {d, prev, edge};
    // The queue of std::priority_queue<Item, vector, greater> (same order of pops).
    heap_.emplace_back(d, f);
    std::push_heap(heap_.begin(), heap_.end(), std::greater<Item>());
  }
  Path search(const Work& w, int s, double max_path) {
    touched_.push_back(s);
    reached_[std::uint64_t(s)].dist = 0;
    heap_.emplace_back(0, s);
    while (!heap_.empty()) {
      std::pop_heap(heap_.begin(), heap_.end(), std::greater<Item>());
      auto [d, f] = heap_.back();
      heap_.pop_back();
      if (d > dist(f)) continue;
      popped_.push_back(f);
      if (f != s && Mesh::is_triangle(w.mesh.faces[f])) {
        // A neighbour of s: the two would become two quads sharing two edges around a valence-2
        // vertex (pairing already refused them as one quad); look farther.
        if (reached_.find(std::uint64_t(f))->prev == s) continue;
        return path_to(s, f);
      }
      const Face& ff = w.mesh.faces[f];
      const Vec3d& cf = w.centroid(f);
      for (int c = 0; c < corners(ff); ++c) {
        int g = w.across(f, c);
        if (g < 0 || !w.alive[g]) continue;
        double nd = d + length(w.centroid(g) - cf);
        if (nd > max_path || dist(g) <= nd) continue;
        reach(g, nd, f, ukey(ff[c], ff[(c + 1) % corners(ff)]));
      }
    }
    return {};
  }
  Path path_to(int s, int t) const {
    Path p;
    for (int x = t; x != s;) {
      const Reached& r = *reached_.find(std::uint64_t(x));
      p.faces.push_back(x);
      p.crossed.push_back(r.edge);
      x = r.prev;
    }
    p.faces.push_back(s);
    std::reverse(p.faces.begin(), p.faces.end());
    std::reverse(p.crossed.begin(), p.crossed.end());
    return p;
  }

  FlatMap<Reached> reached_;
  std::vector<int> touched_, popped_;
  std::vector<Item> heap_;
};

// The corner of face f whose edge has key k.
int corner_of_edge(const Face& f, std::uint64_t k) {
  for (int c = 0; c < corners(f); ++c)
    if (ukey(f[c], f[(c + 1) % corners(f)]) == k) return c;
  return -1;
}

Face rotated(const Face& q, int k) { return {q[k % 4], q[(k + 1) % 4], q[(k + 2) % 4], q[(k + 3) % 4]}; }

// A path's conversion worked out without changing the mesh: the new vertices, numbered from
// `base` (the mesh's vertex count then), and the faces that replace the path's. Searches and
// conversions of several triangles can so be worked out in parallel and applied in order.
struct Conversion {
  bool ok = false;
  int base = 0;
  std::vector<Vec3d> vertices;
  std::vector<Face> faces;

  const Vec3d& position(const Work& w, int v) const {
    return v < base ? w.mesh.vertices[v] : vertices[std::size_t(v - base)];
  }
  // The unit gradient at vertex v, evaluated once per conversion: its faces' tests ask for each
  // corner's several times (vertices do not move while paths convert).
  Vec3d normal_at(const Work& w, int v) {
    for (const auto& [u, n] : normals)
      if (u == v) return n;
    normals.emplace_back(v, normalize(w.source().gradient(position(w, v))));
    return normals.back().second;
  }
  std::vector<std::pair<int, Vec3d>> normals;  // the few vertices asked, in the order asked
  // A new vertex on the surface near p, found along dir, else by Newton steps from p; -1 if the
  // surface is out of reach.
  int new_vertex(const Work& w, const Vec3d& p, const Vec3d& dir, double reach) {
    Vec3d q;
    bool found = length(dir) > 1e-6 && snap_along(w.source(), w.iso(), p, normalize(dir), reach, &q);
    if (!found && !snap_to_surface(w.source(), w.iso(), p, reach, &q)) return -1;
    vertices.push_back(q);
    return base + int(vertices.size()) - 1;
  }
};

// The faces replacing face f when the edges at corners `cut` (one for a triangle, two for a
// quad) are split at the vertices mid[] (mid[i] on the edge at cut[i]); empty if a quad's
// centre vertex cannot be put on the surface.
std::vector<Face> split_face(const Work& w, Conversion& cv, const Face& f, const std::vector<int>& cut,
                             const std::vector<int>& mid) {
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
  Vec3d dir = cv.normal_at(w, q[0]) + cv.normal_at(w, q[1]) + cv.normal_at(w, q[2]) + cv.normal_at(w, q[3]);
  double reach = 0.5 * length(w.mesh.vertices[q[2]] - w.mesh.vertices[q[0]]);
  int o = cv.new_vertex(w, centre, dir, reach);
  if (o < 0) return {};  // no centre on the surface: the path is given up
  return {{ma, q[1], mb, o}, {q[0], ma, o, q[3]}, {o, mb, q[2], q[3]}};
}

// Faces that keep the mesh valid: no degenerate face, each oriented like the gradient.
bool acceptable(const Work& w, Conversion& cv) {
  auto pos = [&](int v) -> const Vec3d& { return cv.position(w, v); };
  for (const Face& f : cv.faces) {
    if (is_degenerate_at(f, pos)) return false;
    Vec3d n = cross(pos(f[2]) - pos(f[0]), pos(f[3]) - pos(f[1]));
    Vec3d ref = cv.normal_at(w, f[0]) + cv.normal_at(w, f[1]) + cv.normal_at(w, f[2]) + cv.normal_at(w, f[3]);
    if (!(dot(n, ref) > 0)) return false;
  }
  return true;
}

// The conversion of the path's faces; ok = false if a new face would be invalid.
Conversion plan_conversion(const Work& w, const Path& path) {
  Conversion cv;
  cv.base = int(w.mesh.vertices.size());
  const std::size_t k = path.faces.size();
  // The vertex on each crossed edge, shared by the faces on both sides.
  std::vector<int> mids;
  for (std::uint64_t e : path.crossed) {
    int u = int(e >> 32), v = int(e & 0xffffffffu);
    const Vec3d &pu = w.mesh.vertices[u], &pv = w.mesh.vertices[v];
    mids.push_back(cv.new_vertex(w, (pu + pv) * 0.5, cv.normal_at(w, u) + cv.normal_at(w, v), 0.5 * length(pu - pv)));
    if (mids.back() < 0) return cv;
  }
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
    std::vector<Face> parts = split_face(w, cv, f, cut, mid);
    if (parts.empty()) return cv;
    cv.faces.insert(cv.faces.end(), parts.begin(), parts.end());
  }
  cv.ok = acceptable(w, cv);
  return cv;
}

// Replaces the path's faces by the conversion's; its new vertices are appended to the mesh,
// renumbered if vertices were added since it was worked out.
void apply_conversion(Work& w, const Path& path, const Conversion& cv) {
  const int shift = int(w.mesh.vertices.size()) - cv.base;
  for (const Vec3d& q : cv.vertices) w.add_vertex(q);
  for (int f : path.faces) w.remove(f);
  for (Face f : cv.faces) {
    for (int c = 0; c < corners(f); ++c)
      if (f[c] >= cv.base) f[c] += shift;
    w.add(f);
  }
}

// One triangle's search, and the conversion of its path (planned = false until worked out),
// on the mesh as it was then.
struct Attempt {
  int start = -1;
  Path path;
  std::vector<int> read;  // the faces the search popped (their corners say what it depends on)
  bool planned = false;
  Conversion conversion;
};

void search_from(const Work& w, PathSearch& search, double max_path, Attempt& a) {
  a.path = search.shortest_path(w, a.start, max_path);
  a.read = search.popped();
}

// The conversion depends only on the path's faces and crossed edges: a search found again that
// gives the same path keeps it.
void plan(const Work& w, Attempt& a) {
  if (!a.path.faces.empty()) a.conversion = plan_conversion(w, a.path);
  a.planned = true;
}

bool same_path(const Path& x, const Path& y) { return x.faces == y.faces && x.crossed == y.crossed; }

// Corners of the faces the conversions of one batch removed (vertices older than the batch: only
// those can be corners of faces its searches read).
class ChangedCorners {
 public:
  void start_batch(std::size_t vertices) {
    for (int v : marked_) changed_[v] = 0;
    marked_.clear();
    changed_.resize(vertices, 0);
  }
  void mark_face(const Face& q) {
    for (int c = 0; c < corners(q); ++c)
      if (std::size_t(q[c]) < changed_.size() && !changed_[q[c]]) {
        changed_[q[c]] = 1;
        marked_.push_back(q[c]);
      }
  }
  // Whether a conversion since the search may have changed what it read. A conversion changes
  // only the edges of the faces it removes (its new faces' other edges have a new vertex), so a
  // search none of whose popped faces has a corner of a removed face saw the same faces, edges
  // and neighbours as it would now.
  bool touches(const Work& w, const std::vector<int>& read) const {
    for (int f : read) {
      const Face& q = w.mesh.faces[f];
      for (int c = 0; c < corners(q); ++c)
        if (changed_[q[c]]) return true;
    }
    return false;
  }

 private:
  std::vector<char> changed_;
  std::vector<int> marked_;
};

// Which attempts of a batch will likely be applied: those whose start no earlier path takes
// and whose reads no earlier one changes, if every conversion succeeded. Only these are planned
// ahead in parallel; a guess that fails costs time, never the result.
std::vector<char> likely_applied(const Work& w, const std::vector<Attempt>& batch, ChangedCorners& corners_seen) {
  std::vector<char> likely(batch.size(), 0);
  std::vector<int> taken;
  for (std::size_t i = 0; i < batch.size(); ++i) {
    const Attempt& a = batch[i];
    if (std::find(taken.begin(), taken.end(), a.start) != taken.end() || corners_seen.touches(w, a.read)) continue;
    if (a.path.faces.empty()) continue;
    likely[i] = 1;
    for (int f : a.path.faces) {
      taken.push_back(f);
      corners_seen.mark_face(w.mesh.faces[f]);
    }
  }
  return likely;
}

// Paths from the triangles in face order, each search on the mesh the earlier conversions
// left. The searches of the next few triangles run in parallel on the mesh as it is, then the
// conversions of those likely applied; then all are applied in face order, and one whose reads
// an earlier conversion of the batch changed is searched (and if its path differs, planned)
// again first: the result of one triangle at a time, for any thread count.
void convert_paths(Work& w, std::size_t nf, double max_path, int threads, QuadPathStats& s) {
  constexpr std::size_t kBatch = 64;  // paths are short: few attempts of a batch meet
  std::vector<PathSearch> searches(std::size_t(std::max(threads, 1)));
  ChangedCorners changed;
  std::vector<Attempt> batch;
  for (std::size_t f = 0; f < nf;) {
    batch.clear();
    for (; f < nf && batch.size() < kBatch; ++f)
      if (w.alive[f] && Mesh::is_triangle(w.mesh.faces[f])) {
        batch.emplace_back();
        batch.back().start = int(f);
      }
    const long n = long(batch.size());
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) if (n > 1)
    for (long i = 0; i < n; ++i) search_from(w, searches[omp_get_thread_num()], max_path, batch[i]);
    changed.start_batch(w.mesh.vertices.size());
    const std::vector<char> likely = likely_applied(w, batch, changed);
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) if (n > 1)
    for (long i = 0; i < n; ++i)
      if (likely[i]) plan(w, batch[i]);
    changed.start_batch(w.mesh.vertices.size());
    for (Attempt& a : batch) {
      if (!w.alive[a.start]) continue;  // a path of this batch took it
      if (changed.touches(w, a.read)) {
        Path before = std::move(a.path);
        search_from(w, searches[0], max_path, a);
        if (!same_path(before, a.path)) a.planned = false;
      }
      if (!a.planned) plan(w, a);
      if (a.path.faces.empty() || !a.conversion.ok) continue;
      for (int pf : a.path.faces) changed.mark_face(w.mesh.faces[pf]);
      apply_conversion(w, a.path, a.conversion);
      ++s.paths;
      s.vertices_added += a.conversion.vertices.size();
    }
  }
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

Mesh split_along_paths(Mesh m, const ScalarSource& src, double iso, const QuadPathParams& p, QuadPathStats* st) {
  QuadPathStats s;
  Work w(std::move(m), src, iso);
  const std::size_t nf = w.mesh.faces.size();
  for (std::size_t f = 0; f < nf; ++f) s.triangles_in += Mesh::is_triangle(w.mesh.faces[f]);
  convert_paths(w, nf, p.max_path, p.threads > 0 ? p.threads : omp_get_max_threads(), s);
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
