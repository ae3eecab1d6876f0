#include <omp.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Dense.h>
#include <openvdb/tools/VolumeToMesh.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <mutex>
#include <string>
#include <tuple>
#include <vector>

#include "core/error.h"
#include "ldimesh/vdb_mesh.h"

namespace hpv::ldi {

namespace {

void init_openvdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

void check_lattice_size(const McLattice& L) {
  const double points = double(L.n[0] + 1) * (L.n[1] + 1) * (L.n[2] + 1);
  if (points <= kVdbMaxLatticePoints) return;
  throw InputError("--method vdb: a lattice of " + std::to_string(L.n[0]) + "x" + std::to_string(L.n[1]) + "x" +
                   std::to_string(L.n[2]) + " cells needs a dense OpenVDB grid of " +
                   std::to_string(std::lround(points * 8e-9)) + " GB (at most 1025^3 points, --mc-cells 1024; "
                   "--method mc keeps two slices)");
}

// The field minus iso, lattice point (i, j, k) at index i + (n0+1) (j + (n1+1) k) (OpenVDB's
// LayoutXYZ, the order sample_mc_slice fills a slice in). The difference is taken in double
// before the rounding to float, so values near the surface keep their relative precision and
// the crossings their position (float(v) - iso would lose it for a large iso).
std::vector<float> sample_shifted(const ScalarSource& src, double iso, const McLattice& L, int threads) {
  const std::size_t slice = std::size_t(L.n[0] + 1) * (L.n[1] + 1);
  std::vector<float> values(slice * (L.n[2] + 1));
  std::vector<double> f;
  for (int k = 0; k <= L.n[2]; ++k) {
    sample_mc_slice(src, L, k, f, threads);
    float* out = values.data() + slice * k;
    for (std::size_t s = 0; s < slice; ++s) out[s] = float(f[s] - iso);
  }
  return values;
}

// A grid in index space (identity transform): voxel (i, j, k) is lattice point (i, j, k), and
// the output points go to world coordinates in double (to_world) rather than through OpenVDB's
// float Vec3s world points. Background 0 is "outside" (volumeToMesh's inside is value < iso),
// so cells beyond the box get crossings on their lattice-to-background edges at the background
// corner itself (t = 1); drop_outside_faces removes them.
openvdb::FloatGrid::Ptr make_grid(std::vector<float>& values, const McLattice& L) {
  using namespace openvdb;
  FloatGrid::Ptr grid = FloatGrid::create(0.0f);
  const CoordBBox box(Coord(0, 0, 0), Coord(L.n[0], L.n[1], L.n[2]));
  tools::Dense<float, tools::LayoutXYZ> dense(box, values.data());
  // Tolerance 0: only values exactly 0 (= iso) become inactive background, with the same value.
  tools::copyFromDense(dense, *grid, 0.0f);
  return grid;
}

Vec3d to_world(const McLattice& L, const openvdb::Vec3s& p) {
  return {L.lo.x + double(p.x()) * L.h.x, L.lo.y + double(p.y()) * L.h.y, L.lo.z + double(p.z()) * L.h.z};
}

// A vertex of a cell beyond the lattice [0, n]: its edge group has a crossing at a background
// corner, 1 beyond the box, and at most 12 crossings, so it lies at least 1/12 beyond; vertices
// of lattice cells are inside their cell. Half of 1/12 separates the two with room for the
// float rounding of the points.
bool outside_lattice(const McLattice& L, const openvdb::Vec3s& p) {
  constexpr double kMargin = 1.0 / 24;
  for (int a = 0; a < 3; ++a)
    if (p[a] < -kMargin || p[a] > L.n[a] + kMargin) return true;
  return false;
}

// volumeToMesh can place two vertices of one cell (two edge groups of an ambiguous cell) at the
// same point where the data are symmetric (nucleon at 116 cells: a pair at a cell's centre
// plane). The quads between the two then have no area, and dropping them would open a hole:
// welded into one vertex, each becomes the triangle of its three distinct corners (the mesh is
// pinched there, as two cones meeting at a point). Returns each vertex's representative.
bool same_point(const Vec3d& a, const Vec3d& b) { return a.x == b.x && a.y == b.y && a.z == b.z; }

std::vector<int> weld_coincident(const std::vector<Vec3d>& v) {
  std::vector<int> order(v.size()), rep(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) order[i] = int(i);
  auto less = [&](int a, int b) {
    return std::tie(v[a].x, v[a].y, v[a].z, a) < std::tie(v[b].x, v[b].y, v[b].z, b);
  };
  std::sort(order.begin(), order.end(), less);
  for (std::size_t i = 0; i < order.size(); ++i)
    rep[order[i]] = i > 0 && same_point(v[order[i]], v[order[i - 1]]) ? rep[order[i - 1]] : order[i];
  return rep;
}

// The face of quad q's distinct corners after welding: a quad, a triangle, or none (false).
bool welded_face(const openvdb::Vec4I& q, const std::vector<int>& rep, std::array<int, 4>* f) {
  int c[4], n = 0;
  for (int i = 0; i < 4; ++i) {
    const int r = rep[q[i]];
    if (n == 0 || (r != c[n - 1] && (i < 3 || r != c[0]))) c[n++] = r;
  }
  if (n < 3) return false;
  *f = {c[0], c[1], c[2], n == 4 ? c[3] : -1};
  return true;
}

// volumeToMesh winds its quads counter-clockwise seen from the values above iso (its "outside"):
// already our convention (mesh.h, marching_cubes), so the corners keep their order. Checked
// against the field's gradient by the tests LdimeshVdb.* (reversed corners fail them).
Mesh quads_to_mesh(const McLattice& L, const std::vector<openvdb::Vec3s>& points,
                   const std::vector<openvdb::Vec4I>& quads) {
  Mesh m;
  m.vertices.reserve(points.size());
  std::vector<char> outside(points.size());
  for (std::size_t v = 0; v < points.size(); ++v) {
    m.vertices.push_back(to_world(L, points[v]));
    outside[v] = outside_lattice(L, points[v]);
  }
  const std::vector<int> rep = weld_coincident(m.vertices);
  m.faces.reserve(quads.size());
  std::array<int, 4> f;
  for (const auto& q : quads) {
    if (outside[q[0]] || outside[q[1]] || outside[q[2]] || outside[q[3]]) continue;
    if (welded_face(q, rep, &f)) m.faces.push_back(f);
  }
  return m;
}

}  // namespace

bool vdb_mesh_available() { return true; }

Mesh vdb_volume_to_mesh(const ScalarSource& src, double iso, const McParams& p) {
  const McLattice L = make_mc_lattice(src.domain(), p.cells);
  check_lattice_size(L);
  init_openvdb();
  const int threads = p.threads > 0 ? p.threads : omp_get_max_threads();
  std::vector<float> values = sample_shifted(src, iso, L, threads);
  std::vector<openvdb::Vec3s> points;
  std::vector<openvdb::Vec3I> triangles;  // none at adaptivity 0
  std::vector<openvdb::Vec4I> quads;
  // OpenVDB runs on TBB: the arena keeps it to --threads, as our OpenMP loops are.
  tbb::task_arena arena(threads);
  arena.execute([&] {
    openvdb::FloatGrid::Ptr grid = make_grid(values, L);
    std::vector<float>().swap(values);  // the grid has its own copy
    openvdb::tools::volumeToMesh(*grid, points, triangles, quads, 0.0, 0.0);
  });
  if (!triangles.empty()) throw Error("internal: volumeToMesh made triangles at adaptivity 0");
  Mesh m = quads_to_mesh(L, points, quads);
  remove_degenerate_faces(m);
  compact(m);
  // volumeToMesh's quads are not planar (four cell vertices around a lattice edge). Of the two
  // splits, the shorter diagonal joins the two nearer vertices: the triangles stay closer to a
  // curved surface (the longer one cuts across the bend) and have larger smallest angles. It is
  // the rule our quad meshes' triangle output uses (triangulate), so the counts compare alike.
  Mesh t = triangulate(m);
  remove_degenerate_faces(t);
  compact(t);
  return t;
}

}  // namespace hpv::ldi
