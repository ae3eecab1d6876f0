#include "ldimesh/sew_quality.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>
#include <limits>
#include <deque>
#include <exception>
#include <queue>
#include <vector>

#include "ldimesh/distance.h"
#include "ldimesh/edge_rows.h"
#include "ldimesh/flat_map.h"
#include "ldimesh/surface_smooth.h"
#include "ldimesh/vertex_faces.h"

namespace hpv::ldi {

namespace {

using Tri = std::array<int, 3>;
using Face = std::array<int, 4>;


// The mesh split into quads that stay and the triangles of the sewing region: the fill
// triangles and the quads within `rings` vertex rings of them, split along the shorter diagonal.
struct Region {
  std::vector<Face> quads;
  std::vector<Tri> tris;  // {-1, -1, -1}: removed by a merge
  std::vector<char> in_region;  // per vertex: used by a region triangle
  std::size_t quads_split = 0;
};

// Estimated deviation of the chord a-b from the surface (a circular arc between the end
// normals: l * angle / 8).
double chord_deviation(const Vec3d& a, const Vec3d& b, const Vec3d& na, const Vec3d& nb) {
  return length(a - b) * length(na - nb) / 8;
}

// A quad of a patch that straddles a feature sharper than its pixel (e.g. a crest of
// Marschner-Lobb between two rays): some side or diagonal deviates more than max_dev.
bool quad_too_coarse(const Face& q, const std::vector<Vec3d>& V, const std::vector<Vec3d>& N, double max_dev) {
  for (int i = 0; i < 4; ++i)
    for (int j = i + 1; j < 4; ++j)
      if (chord_deviation(V[q[i]], V[q[j]], N[q[i]], N[q[j]]) > max_dev) return true;
  return false;
}

// The region's seeds are the fill triangles and the quads too coarse for the surface.
Region split_sewing_region(const Mesh& m, const std::vector<Vec3d>& N, int rings, double max_dev, int threads) {
  Region r;
  const std::size_t nv = m.vertices.size();
  std::vector<char> mark(nv, 0), split(m.faces.size(), 0);
  // The seed test of each face is independent (in parallel); marking follows in face order.
  const long nf = long(m.faces.size());
#pragma omp parallel for schedule(static) num_threads(threads)
  for (long f = 0; f < nf; ++f)
    split[f] = Mesh::is_triangle(m.faces[f]) || quad_too_coarse(m.faces[f], m.vertices, N, max_dev);
  for (std::size_t f = 0; f < m.faces.size(); ++f)
    if (split[f])
      for (int c = 0; c < corners(m.faces[f]); ++c) mark[m.faces[f][c]] = 1;
  for (int ring = 0; ring < rings; ++ring) {
    std::vector<std::size_t> grow;
    for (std::size_t f = 0; f < m.faces.size(); ++f) {
      if (split[f]) continue;
      const Face& q = m.faces[f];
      if (mark[q[0]] || mark[q[1]] || mark[q[2]] || mark[q[3]]) grow.push_back(f);
    }
    for (std::size_t f : grow) {
      split[f] = 1;
      for (int c = 0; c < 4; ++c) mark[m.faces[f][c]] = 1;
    }
  }
  std::vector<Face> tris;
  // A diagonal that is already an edge (either way round; e.g. a fill triangle's across two
  // opposite corners of the quad) would get a third face: such quads are split along the other.
  // The split quads' corners are marked, so the faces with a marked corner hold those edges.
  std::vector<Face> near;
  for (const Face& q : m.faces)
    if (mark[q[0]] || mark[q[1]] || mark[q[2]] || (q[3] >= 0 && mark[q[3]])) near.push_back(q);
  const HalfEdges half(nv, near);
  for (std::size_t f = 0; f < m.faces.size(); ++f) {
    const Face& q = m.faces[f];
    if (Mesh::is_triangle(q)) {
      tris.push_back(q);
    } else if (split[f]) {
      append_quad_split(m, q, tris, half);
      ++r.quads_split;
    } else {
      r.quads.push_back(q);
    }
  }
  r.in_region.assign(nv, 0);
  for (const Face& t : tris) {
    r.tris.push_back({t[0], t[1], t[2]});
    for (int c = 0; c < 3; ++c) r.in_region[t[c]] = 1;
  }
  return r;
}

// Per edge of the region: its region triangles and the number of faces (quads included).
struct EdgeUse {
  int t[2] = {-1, -1};
  int faces = 0;
  void replace(int from, int to) {
    if (t[0] == from) t[0] = to; else if (t[1] == from) t[1] = to;
  }
};
using EdgeMap = EdgeRows<EdgeUse>;

// Whether quad q touches the region: its edges count toward the region edges' faces.
bool touches_region(const Region& r, const Face& q) {
  return r.in_region[q[0]] || r.in_region[q[1]] || r.in_region[q[2]] || r.in_region[q[3]];
}

EdgeMap region_edges(const Region& r) {
  std::vector<Face> quads;
  for (const Face& q : r.quads)
    if (touches_region(r, q)) quads.push_back(q);
  std::vector<std::uint32_t> sides(r.in_region.size(), 0);
  EdgeMap::count_sides(r.tris, sides);
  EdgeMap::count_sides(quads, sides);
  EdgeMap em(sides);
  for (int t = 0; t < int(r.tris.size()); ++t)
    for (int c = 0; c < 3; ++c) {
      EdgeUse& e = em.at(r.tris[t][c], r.tris[t][(c + 1) % 3]);
      if (e.t[0] < 0) e.t[0] = t; else if (e.t[1] < 0) e.t[1] = t;
      ++e.faces;
    }
  for (const Face& q : quads)
    for (int c = 0; c < 4; ++c) ++em.at(q[c], q[(c + 1) % 4]).faces;
  return em;
}

struct Geometry {
  std::vector<Vec3d>& V;
  std::vector<Vec3d>& N;
  double agree(const Tri& t) const { return triangle_agreement(V[t[0]], V[t[1]], V[t[2]], N[t[0]], N[t[1]], N[t[2]]); }
};

// The corner after u -> v in triangle x, or -1 if x has no edge u -> v.
int third_corner(const Tri& x, int u, int v) {
  for (int c = 0; c < 3; ++c)
    if (x[c] == u && x[(c + 1) % 3] == v) return x[(c + 2) % 3];
  return -1;
}

// Edge (a, b) of triangles (a, b, c) and (b, a, d) becomes (c, d) if that is shorter: triangles
// (a, d, c) and (d, b, c).
bool try_flip(Region& r, EdgeMap& em, const Geometry& g, std::uint64_t k, int* c_out, int* d_out) {
  const EdgeUse* e = em.find(k);
  if (!e || e->faces != 2 || e->t[1] < 0) return false;
  int t1 = e->t[0], t2 = e->t[1];
  int a = int(k >> 32), b = int(k & 0xffffffffu);
  int c = third_corner(r.tris[t1], a, b);
  if (c < 0) {
    std::swap(t1, t2);
    c = third_corner(r.tris[t1], a, b);
  }
  int d = third_corner(r.tris[t2], b, a);
  if (c < 0 || d < 0 || c == d || em.contains(ukey(c, d))) return false;
  if (!(length(g.V[c] - g.V[d]) < length(g.V[a] - g.V[b]))) return false;
  Tri n1{a, d, c}, n2{d, b, c};
  if (g.agree(n1) < kMinAgreement || g.agree(n2) < kMinAgreement) return false;
  r.tris[t1] = n1;
  r.tris[t2] = n2;
  em.erase(k);
  EdgeUse cd;
  cd.t[0] = t1;
  cd.t[1] = t2;
  cd.faces = 2;
  em.at(c, d) = cd;
  em.at(a, d).replace(t2, t1);
  em.at(b, c).replace(t1, t2);
  *c_out = c;
  *d_out = d;
  return true;
}

// Flips until no edge improves: all edges in key order first, then the edges around each flip
// (a worklist, so later rounds touch only where something changed).
std::size_t flip_edges(Region& r, EdgeMap& em, const Geometry& g, std::size_t max_flips) {
  std::deque<std::uint64_t> work;
  for (std::uint64_t k : em.sorted_keys()) {
    const EdgeUse& e = *em.find(k);
    if (e.faces == 2 && e.t[1] >= 0) work.push_back(k);
  }
  std::size_t flips = 0;
  while (!work.empty() && flips < max_flips) {
    std::uint64_t k = work.front();
    work.pop_front();
    int a = int(k >> 32), b = int(k & 0xffffffffu);
    int c = -1, d = -1;
    if (!try_flip(r, em, g, k, &c, &d)) continue;
    ++flips;
    for (std::uint64_t x : {ukey(a, d), ukey(d, b), ukey(b, c), ukey(c, a)}) work.push_back(x);
  }
  return flips;
}

// A vertex as a split reads it: its position and unit normal (no split moves one).
struct Sample {
  Vec3d p, n;
};

// The new surface point of a split of edge a-b, with its normal: the crossing nearest to the
// midpoint along the mean of the end normals (across a crest the gradient at the chord's
// midpoint points sideways, onto a flank; the mean normal toward the crest). A pure function of
// the ends, which no split moves. ok = false where the surface is out of reach.
struct SplitPoint {
  Vec3d q, n;
  bool ok = false;
};

SplitPoint split_point(const ScalarSource& src, double iso, const Sample& a, const Sample& b) {
  const double l = length(a.p - b.p);
  const Vec3d dir = a.n + b.n;
  SplitPoint sp;
  if (!(length(dir) > 1e-6) || !snap_along(src, iso, (a.p + b.p) * 0.5, normalize(dir), 0.5 * l, &sp.q))
    return sp;
  sp.n = normalize(src.gradient(sp.q));
  sp.ok = true;
  return sp;
}

// The split points of the queued edges, found by helper threads while the splits run one at a
// time: a point depends only on its edge's ends (copied into the job), so whoever finds it finds
// the same one. Helpers take jobs in queue order; the splitting thread takes the one it needs
// next itself if no helper has yet, and waits for it otherwise. Same splits for any thread count.
class PointJobs {
 public:
  PointJobs(const ScalarSource& src, double iso, std::size_t max_jobs)
      : src_(src), iso_(iso), chunks_(new std::atomic<Chunk*>[max_jobs / kChunk + 1]), max_jobs_(max_jobs) {
    for (std::size_t c = 0; c <= max_jobs / kChunk; ++c) chunks_[c].store(nullptr, std::memory_order_relaxed);
  }
  ~PointJobs() {
    for (std::size_t c = 0; c * kChunk < queued_; ++c) delete chunks_[c].load(std::memory_order_relaxed);
  }

  // Queues the point of edge a-b (splitting thread only); returns the job's number, or -1 once
  // max_jobs are queued (the point is then found where it is needed).
  long queue(const Sample& a, const Sample& b) {
    const std::size_t j = queued_.load(std::memory_order_relaxed);
    if (j == max_jobs_) return -1;
    if (j % kChunk == 0) chunks_[j / kChunk].store(new Chunk, std::memory_order_release);
    Job& job = at(j);
    job.a = a;
    job.b = b;
    queued_.store(j + 1, std::memory_order_release);  // publishes the job to the helpers
    return long(j);
  }
  // The point of job j (splitting thread only).
  SplitPoint take(std::size_t j) {
    Job& job = at(j);
    if (claim(job)) return split_point(src_, iso_, job.a, job.b);
    while (job.state.load(std::memory_order_acquire) != kDone) pause();
    return job.sp;
  }
  // Job j's point is not needed (its edge went away); a helper that has not started skips it.
  void cancel(std::size_t j) { claim(at(j)); }
  // A helper's loop: finds the points of queued jobs in order until stop().
  void help() {
    while (!stop_.load(std::memory_order_acquire)) {
      std::size_t j = next_.load(std::memory_order_relaxed);
      if (j >= queued_.load(std::memory_order_acquire)) {
        pause();
        continue;
      }
      if (!next_.compare_exchange_weak(j, j + 1, std::memory_order_relaxed)) continue;
      Job& job = at(j);
      if (!claim(job)) continue;
      job.sp = split_point(src_, iso_, job.a, job.b);
      job.state.store(kDone, std::memory_order_release);
    }
  }
  void stop() { stop_.store(true, std::memory_order_release); }

 private:
  static constexpr std::size_t kChunk = 4096;
  static constexpr int kQueued = 0, kTaken = 1, kDone = 2;
  struct Job {
    Sample a, b;
    SplitPoint sp;
    std::atomic<int> state{kQueued};
  };
  struct Chunk {
    Job jobs[kChunk];
  };
  Job& at(std::size_t j) const { return chunks_[j / kChunk].load(std::memory_order_acquire)->jobs[j % kChunk]; }
  static bool claim(Job& job) {
    int expected = kQueued;
    return job.state.compare_exchange_strong(expected, kTaken, std::memory_order_acq_rel);
  }
  static void pause() { std::this_thread::yield(); }

  const ScalarSource& src_;
  double iso_;
  std::unique_ptr<std::atomic<Chunk*>[]> chunks_;  // fixed: helpers read it while jobs are queued
  std::size_t max_jobs_;
  std::atomic<std::size_t> queued_{0}, next_{0};
  std::atomic<bool> stop_{false};
};

// Splits region edges longer than max_len, or longer than min_len and deviating more than
// max_dev from the surface, most urgent first, at their midpoint projected onto the surface (a
// new sample of the exact source): the fill triangles span gaps of several pixels without
// samples, and on a curved surface (e.g. the sharp crests of Marschner-Lobb, where trimming with
// r = 1 leaves no patch) their error grows with the square of their size.
// Only edges between two region triangles are split (no hanging vertex on a quad).
std::size_t split_long_edges(Region& r, EdgeMap& em, Geometry& g, const ScalarSource& src, double iso,
                             double max_len, double min_len, double max_dev, std::size_t max_splits,
                             int threads) {
  using Item = std::pair<double, std::uint64_t>;
  std::priority_queue<Item> heap;
  // The splits run one at a time, most urgent first; the points of the queued edges are found
  // ahead by the other threads (PointJobs). `job` maps a queued edge to its job.
  const std::vector<std::uint64_t> initial = em.sorted_keys();
  PointJobs jobs(src, iso, initial.size() + 4 * max_splits);  // every split queues at most 4
  FlatMap<long> job;
  auto ends = [&](std::uint64_t k) {
    const int a = int(k >> 32), b = int(k & 0xffffffffu);
    return std::pair{Sample{g.V[a], g.N[a]}, Sample{g.V[b], g.N[b]}};
  };
  // Urgency > 1: too long, or (longer than min_len) too far from the surface, the chord's
  // deviation estimated from the end normals as for a circular arc (l * angle / 8).
  auto urgency = [&](std::uint64_t k) {
    int a = int(k >> 32), b = int(k & 0xffffffffu);
    double l = length(g.V[a] - g.V[b]);
    double u = l / max_len;
    if (l > min_len) u = std::max(u, chord_deviation(g.V[a], g.V[b], g.N[a], g.N[b]) / max_dev);
    return u;
  };
  auto consider = [&](std::uint64_t k) {
    const EdgeUse& e = em.at(k);
    double u = urgency(k);
    if (e.faces == 2 && e.t[1] >= 0 && u > 1) {
      heap.emplace(u, k);
      const auto [a, b] = ends(k);
      job[k] = jobs.queue(a, b);
    }
  };
  // The point of edge k, taken from its job (a key queued twice has the later job; one whose
  // job is gone is found here).
  auto point_of = [&](std::uint64_t k) {
    const long* j = job.find(k);
    const long n = j ? *j : -1;
    job.erase(k);
    if (n >= 0) return jobs.take(std::size_t(n));
    const auto [a, b] = ends(k);
    return split_point(src, iso, a, b);
  };
  auto forget = [&](std::uint64_t k) {
    if (const long* j = job.find(k)) {
      if (*j >= 0) jobs.cancel(std::size_t(*j));
      job.erase(k);
    }
  };
  std::size_t splits = 0;
  auto split_all = [&] {
    for (std::uint64_t k : initial) consider(k);
    while (!heap.empty() && splits < max_splits) {
      auto [u, k] = heap.top();
      heap.pop();
      const EdgeUse* e = em.find(k);
      if (!e || e->faces != 2 || e->t[1] < 0 || urgency(k) != u) {
        forget(k);
        continue;
      }
      const SplitPoint sp = point_of(k);
      int a = int(k >> 32), b = int(k & 0xffffffffu);
      int t1 = e->t[0], t2 = e->t[1];
      int c = third_corner(r.tris[t1], a, b);
      if (c < 0) {
        std::swap(t1, t2);
        c = third_corner(r.tris[t1], a, b);
      }
      int d = third_corner(r.tris[t2], b, a);
      if (c < 0 || d < 0 || !sp.ok) continue;
      const int m = int(g.V.size());
      g.V.push_back(sp.q);
      g.N.push_back(sp.n);
      const Tri n1{a, m, c}, n3{m, b, c}, n2{b, m, d}, n4{m, a, d};
      // A split adds a point of the surface, so only a fold is refused (at sharp features the
      // corners' normals differ too much for kMinAgreement).
      if (!(std::min({g.agree(n1), g.agree(n2), g.agree(n3), g.agree(n4)}) > 0)) {
        g.V.pop_back();
        g.N.pop_back();
        continue;
      }
      em.add_vertices(g.V.size());
      const int t3 = int(r.tris.size()), t4 = t3 + 1;
      r.tris[t1] = n1;
      r.tris[t2] = n2;
      r.tris.push_back(n3);
      r.tris.push_back(n4);
      r.in_region.push_back(1);
      em.erase(k);
      auto set = [&](int u, int v, int x, int y) {
        EdgeUse e;
        e.t[0] = x;
        e.t[1] = y;
        e.faces = 2;
        em.at(u, v) = e;
      };
      set(a, m, t1, t4);
      set(m, b, t3, t2);
      set(m, c, t1, t3);
      set(m, d, t2, t4);
      em.at(b, c).replace(t1, t3);
      em.at(a, d).replace(t2, t4);
      for (int x : {a, b, c, d}) consider(ukey(m, x));
      ++splits;
    }
    jobs.stop();
  };
  // Thread 0 splits; the others find points. An exception of the splitting thread (out of
  // memory) stops the helpers and leaves the region before it is rethrown: thrown across the
  // region it would end the process, and the helpers would wait for jobs forever.
  std::exception_ptr failure;
#pragma omp parallel num_threads(threads)
  {
    if (omp_get_thread_num() == 0) {
      try {
        split_all();
      } catch (...) {
        failure = std::current_exception();
        jobs.stop();
      }
    } else {
      jobs.help();
    }
  }
  if (failure) std::rethrow_exception(failure);
  return splits;
}

// 3-to-1 merges: a vertex inside a closed fan of three region triangles (v, p0, p1), (v, p1, p2),
// (v, p2, p0) that lies within `tol` of the plane of p0 p1 p2 is removed; one triangle remains.
std::size_t merge_triples(Region& r, EdgeMap& em, const Geometry& g, double tol) {
  const std::size_t nv = r.in_region.size();
  std::vector<char> on_quad(nv, 0);
  for (const Face& q : r.quads)
    for (int c = 0; c < 4; ++c) on_quad[q[c]] = 1;
  VertexFaces inc(nv, [&](auto&& visit) {
    for (int t = 0; t < int(r.tris.size()); ++t)
      if (r.tris[t][0] >= 0)
        for (int c = 0; c < 3; ++c) visit(t, r.tris[t][c]);
  });
  std::size_t merges = 0;
  auto drop = [&](int v, int t) { inc.erase_first(v, t); };
  for (int v = 0; v < int(nv); ++v) {
    if (inc.size(v) != 3 || on_quad[v]) continue;
    // Rotate each triangle to (v, p, q) and chain them around v.
    int p[3], q[3], t[3];
    for (int i = 0; i < 3; ++i) {
      const Tri& x = r.tris[inc.at(v, i)];
      int c = x[0] == v ? 0 : (x[1] == v ? 1 : 2);
      t[i] = inc.at(v, i);
      p[i] = x[(c + 1) % 3];
      q[i] = x[(c + 2) % 3];
    }
    int order[3] = {0, -1, -1};
    for (int i = 1; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        if (p[j] == q[order[i - 1]]) order[i] = j;
    if (order[1] < 0 || order[2] < 0 || order[1] == order[2] || q[order[2]] != p[order[0]]) continue;
    int p0 = p[order[0]], p1 = p[order[1]], p2 = p[order[2]];
    int t0 = t[order[0]], t1 = t[order[1]], t2 = t[order[2]];
    bool interior = true;
    for (int x : {p0, p1, p2}) interior &= em.at(v, x).faces == 2;
    if (!interior) continue;
    // The new triangle must not already exist on the other side (a closed tetrahedron).
    bool exists = false;
    const std::array<int, 4> sides[3] = {{p0, p1, p2, t0}, {p1, p2, p0, t1}, {p2, p0, p1, t2}};
    for (const auto& [x, y, z, own] : sides) {
      const EdgeUse& e = em.at(x, y);
      for (int s : e.t)
        if (s >= 0 && s != own) {
          const Tri& o = r.tris[s];
          exists |= o[0] == z || o[1] == z || o[2] == z;
        }
    }
    if (exists) continue;
    const Vec3d &a = g.V[p0], &b = g.V[p1], &c = g.V[p2], &o = g.V[v];
    Vec3d n = cross(b - a, c - a);
    double area2 = length(n);
    if (!(area2 > 0) || std::fabs(dot(n, o - a)) / area2 > tol) continue;
    Tri merged{p0, p1, p2};
    if (g.agree(merged) < kMinAgreement) continue;
    r.tris[t0] = merged;
    r.tris[t1] = r.tris[t2] = {-1, -1, -1};
    for (int x : {p0, p1, p2}) em.erase(ukey(v, x));
    em.at(p1, p2).replace(t1, t0);
    em.at(p2, p0).replace(t2, t0);
    drop(p0, t2);
    drop(p1, t1);
    drop(p2, t1);
    drop(p2, t2);
    inc.push(p2, t0);
    inc.clear(v);
    ++merges;
  }
  return merges;
}

// Seconds since t, and t reset to now.
double lap(std::chrono::steady_clock::time_point& t) {
  const auto now = std::chrono::steady_clock::now();
  const double s = std::chrono::duration<double>(now - t).count();
  t = now;
  return s;
}

// Laplacian smoothing of the region's interior vertices, projected onto the surface.
SurfaceSmoothStats smooth_region(const Region& r, Geometry& g, const ScalarSource& src, double iso,
                                 const SewQualityParams& p) {
  std::vector<Face> faces;
  std::vector<char> candidate(g.V.size(), 0);
  for (const Tri& t : r.tris)
    if (t[0] >= 0) {
      faces.push_back({t[0], t[1], t[2], -1});
      for (int c = 0; c < 3; ++c) candidate[t[c]] = 1;
    }
  for (const Face& q : r.quads)
    if (candidate[q[0]] || candidate[q[1]] || candidate[q[2]] || candidate[q[3]]) faces.push_back(q);
  SurfaceSmoothParams sp;
  sp.iterations = p.smooth_iterations;
  sp.lambda = p.smooth_lambda;
  sp.spacing = p.spacing;
  sp.threads = p.threads;
  return smooth_on_surface(faces, candidate, g.V, g.N, src, iso, sp);
}

}  // namespace

Mesh improve_sewing(Mesh m, const ScalarSource& src, double iso, const SewQualityParams& p, SewQualityStats* st) {
  SewQualityStats s;
  auto t_part = std::chrono::steady_clock::now();
  std::vector<Vec3d> N(m.vertices.size());
  const long nv = long(N.size());
  const int threads = p.threads > 0 ? p.threads : omp_get_max_threads();
#pragma omp parallel for schedule(static) num_threads(threads)
  for (long v = 0; v < nv; ++v) N[v] = normalize(src.gradient(m.vertices[v]));
  const double max_dev = p.max_deviation_pixels * p.spacing;
  Region r = split_sewing_region(m, N, p.rings, p.split_pixels > 0 ? max_dev : HUGE_VAL, threads);
  s.quads_split = r.quads_split;
  // The region holds its own faces: m's vertices become the ones the passes edit.
  std::vector<Vec3d> V = std::move(m.vertices);
  Geometry g{V, N};
  EdgeMap em = region_edges(r);
  s.seconds_region = lap(t_part);
  const std::size_t max_flips = 8 * r.tris.size() + 1024;  // a bound only; flips shorten edges
  s.flips = flip_edges(r, em, g, max_flips);
  s.seconds_flips += lap(t_part);
  if (p.split_pixels > 0) {
    s.splits = split_long_edges(r, em, g, src, iso, p.split_pixels * p.spacing, p.min_split_pixels * p.spacing, max_dev, 4 * r.tris.size() + 1024, threads);
    s.seconds_splits = lap(t_part);
    s.flips += flip_edges(r, em, g, max_flips);
    s.seconds_flips += lap(t_part);
  }
  s.merges = merge_triples(r, em, g, p.merge_tol * p.spacing);
  s.seconds_merges = lap(t_part);
  if (s.merges) s.flips += flip_edges(r, em, g, max_flips);
  s.seconds_flips += lap(t_part);
  SurfaceSmoothStats sm = smooth_region(r, g, src, iso, p);
  s.smoothed = sm.moved;
  s.refused = sm.refused;
  s.seconds_smooth = lap(t_part);
  Mesh out;
  out.vertices = std::move(V);
  out.faces = std::move(r.quads);
  for (const Tri& t : r.tris)
    if (t[0] >= 0) {
      out.faces.push_back({t[0], t[1], t[2], -1});
      ++s.region_triangles;
    }
  remove_degenerate_faces(out);
  compact(out);
  s.seconds_output = lap(t_part);
  if (st) *st = s;
  return out;
}

}  // namespace hpv::ldi
