#include "ldimesh/combine.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <queue>
#include <unordered_map>
#include <unordered_set>

#include "ldimesh/distance.h"
#include "ldimesh/flat_map.h"
#include "ldimesh/preview.h"

namespace hpv::ldi {

namespace {


// Where the surface leaves the domain the patches end about 1.5 pixels inside the box (rays
// through pixel centres, then the dropped boundary layer): hole edges with both ends within
// `band` of the same wall are the surface's true border, which the filling must not close.
struct Walls {
  Box box;
  Vec3d band;
  bool edge(const Vec3d& p, const Vec3d& q) const {
    for (int a = 0; a < 3; ++a) {
      if (p[a] - box.lo[a] < band[a] && q[a] - box.lo[a] < band[a]) return true;
      if (box.hi[a] - p[a] < band[a] && box.hi[a] - q[a] < band[a]) return true;
    }
    return false;
  }
};

// Faces none of whose edges lacks a twin, i.e. is used by one face only (the thesis's "boundary"
// layer removal; the patches are consistently oriented). `axes` (each face's LDI axis) is
// filtered alike.
std::vector<std::array<int, 4>> drop_boundary_layer(std::size_t nv, const std::vector<std::array<int, 4>>& faces,
                                                    std::vector<int>& axes) {
  HalfEdges he(nv, faces);
  std::vector<std::array<int, 4>> kept;
  std::vector<int> kept_axes;
  for (std::size_t i = 0; i < faces.size(); ++i) {
    const auto& f = faces[i];
    bool open = false;
    for (int c = 0; c < corners(f); ++c) open |= !he.has(f[(c + 1) % corners(f)], f[c]);
    if (!open) {
      kept.push_back(f);
      kept_axes.push_back(axes[i]);
    }
  }
  axes = std::move(kept_axes);
  return kept;
}

// Hash of the grid cell of edge `size` that holds p, offset by (dx, dy, dz) cells.
std::uint64_t grid_cell(const Vec3d& p, double size, int dx, int dy, int dz) {
  const std::int64_t x = std::int64_t(std::floor(p.x / size)) + dx, y = std::int64_t(std::floor(p.y / size)) + dy,
                     z = std::int64_t(std::floor(p.z / size)) + dz;
  return std::uint64_t((x * 73856093) ^ (y * 19349663) ^ (z * 83492791));
}

// Faces with a corner on their patch's border (an open edge) closer than `gap` to a border
// vertex of another LDI's patch: the patches almost touch there. The one-face boundary layer
// leaves a gap of about a pixel between pixel quads; between refined faces it is a quarter
// pixel, and where three patches meet (the sphere's cube corners) the corner faces of two
// refined patches reach within 0.1 pixel of each other. The hole between them is then a sliver
// whose ears all fail the orientation test, and the filling cannot get past the corner (a wide
// open loop at N = 64). Dropping these faces restores a gap that ear cutting can close.
std::vector<char> crowded_border_faces(const std::vector<Vec3d>& V, const std::vector<std::array<int, 4>>& faces,
                                       const std::vector<int>& face_axes, double gap) {
  HalfEdges he(V.size(), faces);
  std::vector<int> border;          // border vertices, in face order (each once)
  std::vector<int> axis(V.size(), -1);  // their patch's LDI axis (-1: not on a border)
  for (std::size_t i = 0; i < faces.size(); ++i) {
    const auto& f = faces[i];
    for (int c = 0; c < corners(f); ++c) {
      const int u = f[c], v = f[(c + 1) % corners(f)];
      if (he.has(v, u)) continue;
      for (int w : {u, v})
        if (axis[w] < 0) {
          axis[w] = face_axes[i];
          border.push_back(w);
        }
    }
  }
  std::unordered_map<std::uint64_t, std::vector<int>> grid;
  for (int v : border) grid[grid_cell(V[v], gap, 0, 0, 0)].push_back(v);
  // Each border vertex's test only reads the grid: in parallel.
  std::vector<char> crowded(V.size(), 0);
  const long nb = long(border.size());
#pragma omp parallel for schedule(static)
  for (long i = 0; i < nb; ++i) {
    const int v = border[i];
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          auto it = grid.find(grid_cell(V[v], gap, dx, dy, dz));
          if (it == grid.end()) continue;
          for (int w : it->second)
            if (axis[w] != axis[v] && length(V[w] - V[v]) < gap) crowded[v] = 1;
        }
  }
  std::vector<char> drop(faces.size(), 0);
  for (std::size_t i = 0; i < faces.size(); ++i)
    for (int c = 0; c < corners(faces[i]); ++c) drop[i] |= crowded[faces[i][c]];
  return drop;
}

// Hole loops as cyclic node lists: node k stands for vertex vert[k] and continues at next[k].
// A hole edge runs v -> u for each boundary half-edge u -> v, so the hole lies on the same side
// as the faces' orientation expects of a filling triangle.
struct Loops {
  std::vector<int> vert, next, prev;
  std::vector<int> first;  // one node per loop
};

Loops hole_loops(const HalfEdges& half, const std::vector<std::array<int, 4>>& faces) {
  // Outgoing hole edges per vertex, in face order (deterministic).
  std::unordered_map<int, std::vector<int>> out;
  std::vector<std::pair<int, int>> edges;
  for (const auto& f : faces)
    for (int c = 0; c < corners(f); ++c) {
      int u = f[c], v = f[(c + 1) % corners(f)];
      if (!half.has(v, u)) {
        out[v].push_back(int(edges.size()));
        edges.emplace_back(v, u);
      }
    }
  Loops L;
  std::vector<char> used(edges.size(), 0);
  std::unordered_map<int, std::size_t> cursor;
  for (std::size_t e0 = 0; e0 < edges.size(); ++e0) {
    if (used[e0]) continue;
    int start = int(L.vert.size());
    std::size_t e = e0;
    while (true) {
      used[e] = 1;
      int node = int(L.vert.size());
      L.vert.push_back(edges[e].first);
      L.next.push_back(node + 1);
      int to = edges[e].second;
      if (to == edges[e0].first) break;
      // Continue with an unused hole edge leaving `to` (pinch vertices have several).
      auto& lst = out[to];
      std::size_t& cur = cursor[to];
      while (cur < lst.size() && used[lst[cur]]) ++cur;
      if (cur == lst.size()) break;  // cannot happen on an orientable edge-manifold patch set
      e = std::size_t(lst[cur]);
    }
    L.next.back() = start;
    L.first.push_back(start);
  }
  L.prev.assign(L.vert.size(), -1);
  for (std::size_t k = 0; k < L.next.size(); ++k) L.prev[L.next[k]] = int(k);
  return L;
}

int find_root(std::vector<int>& p, int x) {
  while (p[x] != x) x = p[x] = p[p[x]];
  return x;
}

// Joins loops whose vertices come within max_len of each other, shortest first, one bridge per
// pair of loop groups (a spanning forest): x -> y' ... (y's loop) ... y -> x' -> (x's loop).
std::size_t bridge_loops(Loops& L, const std::vector<Vec3d>& V, double max_len) {
  const int nodes = int(L.vert.size());
  std::vector<int> loop_of(nodes, -1);
  for (int l = 0; l < int(L.first.size()); ++l) {
    int k = L.first[l];
    do {
      loop_of[k] = l;
      k = L.next[k];
    } while (k != L.first[l]);
  }
  // Candidate pairs from a hash grid of cell max_len.
  std::unordered_map<std::uint64_t, std::vector<int>> grid;
  auto cell = [&](const Vec3d& p, int dx, int dy, int dz) { return grid_cell(p, max_len, dx, dy, dz); };
  for (int k = 0; k < nodes; ++k) grid[cell(V[L.vert[k]], 0, 0, 0)].push_back(k);
  struct Cand { double d; int a, b; };
  auto before = [](const Cand& x, const Cand& y) {
    return x.d != y.d ? x.d < y.d : (x.a != y.a ? x.a < y.a : x.b < y.b);
  };
  // Only the first candidate (in the order above) of each pair of loops can become a bridge:
  // when a later one of the pair comes, the first has joined the two loops' groups or found them
  // joined. Keeping one per pair gives the same bridges and sorts far fewer candidates (refined
  // patch borders have ~4x the nodes, and each pair of close loops ~100x the pairs).
  std::vector<Cand> cands;
  FlatMap<std::size_t> of_pair;  // ukey(loop, loop) -> its candidate in cands
  for (int k = 0; k < nodes; ++k)
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          auto it = grid.find(cell(V[L.vert[k]], dx, dy, dz));
          if (it == grid.end()) continue;
          for (int j : it->second) {
            if (j <= k || loop_of[j] == loop_of[k] || L.vert[j] == L.vert[k]) continue;
            double d = length(V[L.vert[j]] - V[L.vert[k]]);
            if (!(d <= max_len)) continue;
            const Cand c{d, k, j};
            const std::uint64_t pair = ukey(loop_of[k], loop_of[j]);
            if (const std::size_t* i = of_pair.find(pair)) {
              if (before(c, cands[*i])) cands[*i] = c;
            } else {
              of_pair[pair] = cands.size();
              cands.push_back(c);
            }
          }
        }
  std::sort(cands.begin(), cands.end(), before);
  std::vector<int> parent(L.first.size());
  std::iota(parent.begin(), parent.end(), 0);
  std::size_t bridges = 0;
  for (const auto& c : cands) {
    int ra = find_root(parent, loop_of[c.a]), rb = find_root(parent, loop_of[c.b]);
    if (ra == rb) continue;
    parent[rb] = ra;
    int x = c.a, y = c.b, xn = L.next[x], yn = L.next[y];
    int yc = int(L.vert.size());
    L.vert.push_back(L.vert[y]);
    int xc = yc + 1;
    L.vert.push_back(L.vert[x]);
    L.next.push_back(yn);  // y' -> yn
    L.next.push_back(xn);  // x' -> xn
    L.prev.push_back(x);
    L.prev.push_back(y);
    L.next[x] = yc;
    L.prev[yn] = yc;
    L.next[y] = xc;
    L.prev[xn] = xc;
    ++bridges;
  }
  // One representative node per merged loop.
  std::vector<int> firsts;
  std::vector<char> seen(L.first.size(), 0);
  for (int l = 0; l < int(L.first.size()); ++l) {
    int r = find_root(parent, l);
    if (!seen[r]) {
      seen[r] = 1;
      firsts.push_back(L.first[l]);
    }
  }
  L.first = firsts;
  return bridges;
}

enum class FillResult { closed, wall, open };

struct Surface {
  const ScalarSource& src;
  double iso;
};

// Whether triangle (a, b, c) is oriented like the surface: its normal against the sum of the
// corners' gradient normals; where these differ by more than 60 degrees (the triangle spans a
// sharp crest, whose flanks face away from each other, and the sum points to one flank) against
// the gradient at the surface point found from the centroid along the triangle's normal.
bool agrees_with_surface(const Surface& s, const Vec3d& a, const Vec3d& b, const Vec3d& c, const Vec3d& na,
                         const Vec3d& nb, const Vec3d& nc, double reach) {
  Vec3d n = cross(b - a, c - a);
  if (std::min({dot(na, nb), dot(nb, nc), dot(nc, na)}) > 0.5) return dot(n, na + nb + nc) > 0;
  if (!(length(n) > 0)) return false;
  Vec3d q;
  if (!snap_along(s.src, s.iso, (a + b + c) * (1.0 / 3), normalize(n), reach, &q)) return false;
  return dot(n, s.src.gradient(q)) > 0;
}

// Ear cutting of one loop: repeatedly the ear (a, b, c) with the shortest new edge a-c that is
// not an existing edge, agrees with the gradient, does not run along a wall (a-b and b-c both
// wall edges) and is at most the round's length limit. The limit grows over the rounds
// (`limits`): seams between patches are a few pixels wide, somewhat more where two patches
// meet at 45 degrees, and the shortest edges first keeps the wide ones for where they are needed.
// No ear repeats a half-edge (see repeats_half_edge; `uses` holds the fill's half-edges, ears
// refused for it are counted in `refused`), so no edge gets a third face.
// Returns `wall` if only wall edges are left open, `open` if other edges are (both counted).
FillResult fill_loop(Loops& L, int start, const std::vector<Vec3d>& V, const std::vector<Vec3d>& N,
                     const Surface& surf, const std::vector<double>& limits, const Walls& walls, const HalfEdges& half,
                     std::unordered_set<std::uint64_t>& edges, std::unordered_set<std::uint64_t>& uses,
                     std::vector<std::array<int, 4>>& out, std::size_t* wall_edges, std::size_t* open_edges,
                     std::size_t* refused) {
  // A fill triangle must not repeat a half-edge of a patch face or of an earlier fill triangle:
  // on an edge that has its two faces it would be a third (a bridge between two vertices of an
  // edge, or two bridges between the same two vertices, leave such edges in the loops), and
  // where only the patch face is there, one stacked on it (whose diagonal the quality pass's
  // quad split then gives three faces). Such ears are refused; the hole stays open there.
  auto taken = [&](int u, int v) { return half.has(u, v) || uses.count(key(u, v)); };
  auto repeats_half_edge = [&](int a, int b, int c) { return taken(a, b) || taken(b, c) || taken(c, a); };
  auto add = [&](int a, int b, int c) {
    out.push_back({a, b, c, -1});
    uses.insert(key(a, b));
    uses.insert(key(b, c));
    uses.insert(key(c, a));
  };
  int count = 0;
  {
    int k = start;
    do {
      ++count;
      k = L.next[k];
    } while (k != start && count <= int(L.vert.size()));
  }
  std::unordered_map<int, int> stamp;
  using Ear = std::tuple<double, int, int>;  // length, node, stamp
  std::priority_queue<Ear, std::vector<Ear>, std::greater<Ear>> heap;
  auto push = [&](int b) {
    double d = length(V[L.vert[L.next[b]]] - V[L.vert[L.prev[b]]]);
    heap.emplace(d, b, ++stamp[b]);
  };
  int any = start;
  for (double max_len : limits) {
    if (count <= 3) break;
    {
      int k = any;
      for (int i = 0; i < count; ++i, k = L.next[k]) push(k);
    }
    while (count > 3 && !heap.empty()) {
      auto [d, b, s] = heap.top();
      heap.pop();
      if (s != stamp[b] || L.next[b] < 0) continue;
      int a = L.prev[b], c = L.next[b];
      int va = L.vert[a], vb = L.vert[b], vc = L.vert[c];
      if (va == vc) {
        // A spike a -> b -> a (e.g. across a bridge): both edges cancel.
        int ap = L.prev[a];
        L.next[ap] = c;
        L.prev[c] = ap;
        L.next[a] = L.next[b] = -1;
        count -= 2;
        any = c;
        push(ap);
        push(c);
        continue;
      }
      if (d > max_len || vb == va || vb == vc || half.has(va, vc) || half.has(vc, va) ||
          edges.count(ukey(va, vc)))
        continue;
      if (walls.edge(V[va], V[vb]) && walls.edge(V[vb], V[vc])) continue;
      if (repeats_half_edge(va, vb, vc)) {
        ++*refused;
        continue;
      }
      if (!agrees_with_surface(surf, V[va], V[vb], V[vc], N[va], N[vb], N[vc], max_len)) continue;
      add(va, vb, vc);
      edges.insert(ukey(va, vc));
      L.next[a] = c;
      L.prev[c] = a;
      L.next[b] = -1;
      --count;
      any = a;
      push(a);
      push(c);
    }
  }
  if (count == 3) {
    int a = any, b = L.next[a], c = L.next[b];
    Vec3d n = cross(V[L.vert[b]] - V[L.vert[a]], V[L.vert[c]] - V[L.vert[a]]);
    if (!(length(n) > 0)) return FillResult::closed;
    if (!repeats_half_edge(L.vert[a], L.vert[b], L.vert[c])) {
      add(L.vert[a], L.vert[b], L.vert[c]);
      return FillResult::closed;
    }
    ++*refused;
  }
  if (count < 3) return FillResult::closed;
  std::size_t inner = 0;
  int k = any;
  for (int i = 0; i < count; ++i, k = L.next[k]) inner += !walls.edge(V[L.vert[k]], V[L.vert[L.next[k]]]);
  *wall_edges += count - inner;
  *open_edges += inner;
  return inner ? FillResult::open : FillResult::wall;
}

}  // namespace

Mesh combine_patches(Mesh quads, const std::vector<int>& face_axes, const std::vector<int>& axes,
                     const ScalarSource& src, double iso, const CombineParams& p, CombineStats* st) {
  CombineStats s;
  Mesh m;
  const int threads = p.threads > 0 ? p.threads : omp_get_max_threads();
  // The r = 1 trim of each quad is independent: decided in parallel, kept in order.
  std::vector<char> pass(quads.faces.size());
  const long nq = long(quads.faces.size());
#pragma omp parallel for schedule(static) num_threads(threads)
  for (long f = 0; f < nq; ++f) pass[f] = quad_passes_trim(quads, quads.faces[f], face_axes[f], axes, 1.0);
  // The quads kept in place, in order; the trim was the last use of quads' arrays.
  std::vector<std::array<int, 4>> kept = std::move(quads.faces);
  std::vector<int> kept_axes;
  kept_axes.reserve(kept.size());
  std::size_t w = 0;
  for (long f = 0; f < nq; ++f)
    if (pass[f]) {
      kept[w++] = kept[f];
      kept_axes.push_back(face_axes[f]);
    }
  kept.resize(w);
  s.quads_trimmed = std::size_t(nq) - w;
  m.vertices = std::move(quads.vertices);
  std::size_t before = kept.size();
  const Walls walls{src.domain(), src.domain().extent() * (p.wall_band / p.res)};
  kept = drop_boundary_layer(m.vertices.size(), kept, kept_axes);
  s.quads_boundary_layer = before - kept.size();
  {
    const std::vector<char> drop = crowded_border_faces(m.vertices, kept, kept_axes, p.min_gap * p.spacing);
    std::size_t w = 0;
    for (std::size_t i = 0; i < kept.size(); ++i)
      if (!drop[i]) kept[w++] = kept[i];
    s.faces_crowded = kept.size() - w;
    kept.resize(w);
  }
  const double max_len = p.max_edge * p.spacing;
  HalfEdges half(m.vertices.size(), kept);
  Loops L = hole_loops(half, kept);
  s.loops = L.first.size();
  s.bridges = bridge_loops(L, m.vertices, max_len);
  // Normals at the loops' vertices, the only ones the filling reads (a few percent of all).
  std::vector<Vec3d> normals(m.vertices.size());
  std::vector<char> on_loop(m.vertices.size(), 0);
  for (int v : L.vert) on_loop[v] = 1;
  const long nv = long(m.vertices.size());
#pragma omp parallel for schedule(static) num_threads(threads)
  for (long v = 0; v < nv; ++v)
    if (on_loop[v]) normals[v] = normalize(src.gradient(m.vertices[v]));
  std::unordered_set<std::uint64_t> edges;  // edges the filling adds
  std::unordered_set<std::uint64_t> uses;  // half-edges of the fill triangles
  std::vector<std::array<int, 4>> fill;
  std::vector<double> limits;
  for (double w : p.widen) limits.push_back(w * max_len);
  for (int first : L.first) {
    FillResult r = fill_loop(L, first, m.vertices, normals, Surface{src, iso}, limits, walls, half, edges, uses, fill,
                             &s.wall_edges, &s.open_edges, &s.ears_refused_nonmanifold);
    if (r == FillResult::open) ++s.open_loops;
    if (r == FillResult::wall) ++s.wall_loops;
  }
  s.fill_triangles = fill.size();
  m.faces = std::move(kept);
  m.faces.insert(m.faces.end(), fill.begin(), fill.end());
  remove_degenerate_faces(m);
  compact(m);
  if (st) *st = s;
  return m;
}

}  // namespace hpv::ldi
