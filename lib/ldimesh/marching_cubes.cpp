#include "ldimesh/marching_cubes.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "ldimesh/vdb_mesh.h"

namespace hpv::ldi {

namespace {

// Corner c of the unit cube is at (c&1, (c>>1)&1, (c>>2)&1).
Vec3d corner_pos(int c) { return {double(c & 1), double((c >> 1) & 1), double((c >> 2) & 1)}; }

struct CubeTables {
  std::array<std::array<int, 2>, 12> edge_corners;
  // Per case: polygons as lists of cube edges, -1 separated, ending in -2.
  std::array<std::vector<int>, 256> polygons;
};

int edge_of(const CubeTables& t, int a, int b) {
  for (int e = 0; e < 12; ++e)
    if ((t.edge_corners[e][0] == a && t.edge_corners[e][1] == b) ||
        (t.edge_corners[e][0] == b && t.edge_corners[e][1] == a))
      return e;
  return -1;
}

// The six faces with corners in counter-clockwise order seen from outside the cube.
std::array<std::array<int, 4>, 6> cube_faces() {
  std::array<std::array<int, 4>, 6> faces;
  int f = 0;
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      std::vector<int> cs;
      for (int c = 0; c < 8; ++c)
        if (((c >> axis) & 1) == side) cs.push_back(c);
      // Order around the face centre by angle in the face plane.
      int u = (axis + 1) % 3, v = (axis + 2) % 3;
      std::sort(cs.begin(), cs.end(), [&](int a, int b) {
        Vec3d pa = corner_pos(a), pb = corner_pos(b);
        return std::atan2(pa[v] - 0.5, pa[u] - 0.5) < std::atan2(pb[v] - 0.5, pb[u] - 0.5);
      });
      // (u, v, axis) is right-handed, so this order is CCW seen from +axis.
      if (side == 0) std::reverse(cs.begin(), cs.end());
      faces[f++] = {cs[0], cs[1], cs[2], cs[3]};
    }
  return faces;
}

CubeTables build_tables() {
  CubeTables t;
  int e = 0;
  for (int c = 0; c < 8; ++c)
    for (int axis = 0; axis < 3; ++axis)
      if (!((c >> axis) & 1)) t.edge_corners[e++] = {c, c | (1 << axis)};
  const auto faces = cube_faces();
  for (int mask = 0; mask < 256; ++mask) {
    auto pos = [&](int c) { return (mask >> c) & 1; };
    // Directed segments entry -> exit around each positive run of every face (positive
    // corners on one side), so chaining them gives consistently oriented loops.
    std::array<int, 12> next;
    next.fill(-1);
    for (const auto& q : faces) {
      for (int i = 0; i < 4; ++i) {
        int a = q[(i + 3) % 4], b = q[i];
        if (pos(a) || !pos(b)) continue;  // b starts a positive run
        int j = i;
        while (pos(q[(j + 1) % 4])) j = (j + 1) % 4;
        next[edge_of(t, a, b)] = edge_of(t, q[j], q[(j + 1) % 4]);
      }
    }
    std::array<bool, 12> used{};
    for (int s = 0; s < 12; ++s) {
      if (next[s] < 0 || used[s]) continue;
      for (int cur = s; !used[cur]; cur = next[cur]) {
        used[cur] = true;
        t.polygons[mask].push_back(cur);
      }
      t.polygons[mask].push_back(-1);
    }
    t.polygons[mask].push_back(-2);
  }
  return t;
}

const CubeTables& tables() {
  static const CubeTables t = build_tables();
  return t;
}

}  // namespace

void sample_mc_slice(const ScalarSource& src, const McLattice& L, int k, std::vector<double>& out, int threads) {
  const int px = L.n[0] + 1, py = L.n[1] + 1;
  out.resize(std::size_t(px) * py);
#pragma omp parallel for schedule(static) num_threads(threads)
  for (int j = 0; j < py; ++j)
    for (int i = 0; i < px; ++i) out[std::size_t(j) * px + i] = src.value(L.point(i, j, k));
}

std::array<int, 3> mc_lattice(const Box& b, int cells) {
  Vec3d e = b.extent();
  double m = b.size();
  std::array<int, 3> n;
  for (int a = 0; a < 3; ++a) n[a] = std::max(1, int(std::lround(cells * e[a] / m)));
  return n;
}

McLattice make_mc_lattice(const Box& b, int cells) {
  McLattice L;
  L.n = mc_lattice(b, cells);
  L.lo = b.lo;
  for (int a = 0; a < 3; ++a) L.h[a] = b.extent()[a] / L.n[a];
  return L;
}

Mesh marching_cubes(const ScalarSource& src, double iso, const McParams& p) {
  const CubeTables& T = tables();
  const Box b = src.domain();
  const McLattice L = make_mc_lattice(b, p.cells);
  const int threads = p.threads > 0 ? p.threads : omp_get_max_threads();
  const int px = L.n[0] + 1, py = L.n[1] + 1;
  const std::size_t slice = std::size_t(px) * py;

  Mesh m;
  std::vector<double> f0, f1;
  // Vertex ids of lattice edges: x and y edges of the lower and upper slice, z edges between.
  std::vector<int> ex0(slice, -1), ey0(slice, -1), ex1(slice, -1), ey1(slice, -1), ez(slice, -1);
  // Vertices at lattice points whose value is exactly iso, shared by all edges ending there, so
  // the triangles that collapse there are dropped without opening cracks.
  std::vector<int> cv0(slice, -1), cv1(slice, -1);
  sample_mc_slice(src, L, 0, f0, threads);
  for (int k = 0; k < L.n[2]; ++k) {
    sample_mc_slice(src, L, k + 1, f1, threads);
    std::fill(ex1.begin(), ex1.end(), -1);
    std::fill(ey1.begin(), ey1.end(), -1);
    std::fill(ez.begin(), ez.end(), -1);
    std::fill(cv1.begin(), cv1.end(), -1);
    auto value = [&](int i, int j, int dk) { return (dk ? f1 : f0)[std::size_t(j) * px + i]; };
    auto corner_vertex = [&](int i, int j, int dk) -> int {
      int& slot = (dk ? cv1 : cv0)[std::size_t(j) * px + i];
      if (slot < 0) {
        slot = int(m.vertices.size());
        m.vertices.push_back(L.point(i, j, k + dk));
      }
      return slot;
    };
    // Creates (once) the vertex on the lattice edge from corner (i,j,k+dk) along `axis`.
    auto edge_vertex = [&](int i, int j, int dk, int axis) -> int {
      std::size_t id = std::size_t(j) * px + i;
      int& slot = axis == 2 ? ez[id] : axis == 0 ? (dk ? ex1 : ex0)[id] : (dk ? ey1 : ey0)[id];
      if (slot >= 0) return slot;
      int i2 = i + (axis == 0), j2 = j + (axis == 1), dk2 = dk + (axis == 2);
      double a = value(i, j, dk), c = value(i2, j2, dk2);
      double t = (iso - a) / (c - a);
      if (t <= 0) return slot = corner_vertex(i, j, dk);
      if (t >= 1) return slot = corner_vertex(i2, j2, dk2);
      Vec3d pa = L.point(i, j, k + dk), pc = L.point(i2, j2, k + dk2);
      slot = int(m.vertices.size());
      m.vertices.push_back(pa + (pc - pa) * t);
      return slot;
    };
    for (int j = 0; j < L.n[1]; ++j)
      for (int i = 0; i < L.n[0]; ++i) {
        int mask = 0;
        for (int c = 0; c < 8; ++c)
          if (value(i + (c & 1), j + ((c >> 1) & 1), (c >> 2) & 1) >= iso) mask |= 1 << c;
        if (mask == 0 || mask == 255) continue;
        int poly[12], np = 0;
        for (int e : T.polygons[mask]) {
          if (e == -2) break;
          if (e >= 0) {
            int c0 = T.edge_corners[e][0], c1 = T.edge_corners[e][1];
            int axis = (c0 ^ c1) == 1 ? 0 : (c0 ^ c1) == 2 ? 1 : 2;
            poly[np++] = edge_vertex(i + (c0 & 1), j + ((c0 >> 1) & 1), (c0 >> 2) & 1, axis);
            continue;
          }
          // The loops run so that the positive side is on the left of each face segment seen
          // from outside, which makes the fan's normal point toward the negative side: the
          // fan is emitted reversed so normals point toward larger values.
          for (int q = 1; q + 1 < np; ++q) m.faces.push_back({poly[0], poly[q + 1], poly[q], -1});
          np = 0;
        }
      }
    std::swap(f0, f1);
    std::swap(ex0, ex1);
    std::swap(ey0, ey1);
    std::swap(cv0, cv1);
  }
  remove_degenerate_faces(m);
  compact(m);
  return m;
}

Mesh lattice_mesh(const ScalarSource& src, double iso, const McParams& p, LatticeMethod method) {
  return method == LatticeMethod::vdb ? vdb_volume_to_mesh(src, iso, p) : marching_cubes(src, iso, p);
}

Mesh marching_cubes_matching(const ScalarSource& src, double iso, std::size_t target, double tolerance,
                             int threads, int* cells_used, LatticeMethod method) {
  McParams p;
  p.threads = threads;
  p.cells = std::max(2, int(std::sqrt(double(target) / 6.0)));
  Mesh best;
  double best_err = 1e300;
  int best_cells = p.cells;
  for (int it = 0; it < 6; ++it) {
    Mesh m = lattice_mesh(src, iso, p, method);
    double count = double(m.triangle_count());
    double err = std::fabs(count - double(target)) / std::max(1.0, double(target));
    if (err < best_err) {
      best_err = err;
      best = std::move(m);
      best_cells = p.cells;
    }
    if (best_err <= tolerance || count == 0) break;
    // Triangle count grows about quadratically with the lattice resolution.
    int next = std::max(2, int(std::lround(p.cells * std::sqrt(double(target) / count))));
    if (next == p.cells) next += count < target ? 1 : -1;
    p.cells = std::max(2, next);
  }
  if (cells_used) *cells_used = best_cells;
  return best;
}

}  // namespace hpv::ldi
