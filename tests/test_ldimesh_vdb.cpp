// OpenVDB's volumeToMesh as the second lattice baseline of ldimesh (lib/ldimesh/vdb_mesh.h).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>

#include <nlohmann/json.hpp>

#include "ldimesh/distance.h"
#include "ldimesh/marching_cubes.h"
#include "ldimesh/source.h"
#include "ldimesh/topology.h"
#include "ldimesh/vdb_mesh.h"
#include "support/run_tool.h"

namespace hpv {
namespace {

using test::run_tool;
using test::TempDir;
namespace L = ldi;

#define SKIP_WITHOUT_OPENVDB() \
  if (!L::vdb_mesh_available()) GTEST_SKIP() << "this build has no OpenVDB: --method vdb is not tested"

// Faces whose normal (counter-clockwise corners) points toward larger values, as our convention
// (mesh.h) asks, out of all; the gradient is taken at the face's centroid.
double fraction_along_gradient(const L::Mesh& m, const L::ScalarSource& src) {
  std::size_t along = 0;
  for (const auto& f : m.faces) {
    const Vec3d a = m.vertices[f[0]], b = m.vertices[f[1]], c = m.vertices[f[2]];
    along += dot(cross(b - a, c - a), src.gradient((a + b + c) * (1.0 / 3))) > 0;
  }
  return m.faces.empty() ? 0 : double(along) / double(m.faces.size());
}

L::Mesh lattice_mesh_at(const L::ScalarSource& src, double iso, int cells, L::LatticeMethod method) {
  L::McParams p;
  p.cells = cells;
  return L::lattice_mesh(src, iso, p, method);
}

TEST(LdimeshVdb, SphereIsClosedOnTheSurface) {
  SKIP_WITHOUT_OPENVDB();
  auto src = L::make_source("implicit:sphere");  // f = |p|, iso R = 0.75 on [-1, 1]^3
  const double R = 0.75;
  const int cells = 48;
  const double h = 2.0 / cells;
  L::Mesh m = lattice_mesh_at(*src, R, cells, L::LatticeMethod::vdb);
  EXPECT_EQ(L::validate_mesh(m), "");
  // A crossing interpolated linearly on a lattice edge of length h: |p| is convex along the
  // edge with second derivative <= 1/|p| <= 1/(R - h), so the crossing lies inside the sphere
  // by at most delta = h^2 / (8 (R - h)). A vertex of volumeToMesh averages such crossings of
  // one cell, inside the ball of radius rho = sqrt(3) h / 2 around the cell's centre, so it lies
  // in the convex hull of the shell R - delta <= |p| <= R within that ball: at most
  // rho^2 / (R - delta) deeper. Outside R only by the float rounding of OpenVDB's points.
  const double delta = h * h / (8 * (R - h)), rho2 = 0.75 * h * h;
  const double inside_tol = delta + rho2 / (R - delta), outside_tol = 1e-6;
  double lo = 1e9, hi = -1e9;
  for (const Vec3d& v : m.vertices) {
    lo = std::min(lo, length(v) - R);
    hi = std::max(hi, length(v) - R);
  }
  std::printf("vdb sphere %d cells: %zu triangles, |v| - R in [%.3g, %.3g], bound [-%.3g, %.3g]\n", cells,
              m.triangle_count(), lo, hi, inside_tol, outside_tol);
  EXPECT_GE(lo, -inside_tol);
  EXPECT_LE(hi, outside_tol);
  const L::Topology t = L::topology(m);
  EXPECT_EQ(t.boundary_edges, 0u);
  EXPECT_EQ(t.non_manifold_edges, 0u);
  EXPECT_EQ(t.components, 1u);
  EXPECT_EQ(t.euler, 2);
  // Winding as our Marching Cubes: every normal points outward (toward larger |p|).
  EXPECT_EQ(fraction_along_gradient(m, *src), 1.0);
  EXPECT_EQ(fraction_along_gradient(lattice_mesh_at(*src, R, cells, L::LatticeMethod::mc), *src), 1.0);
}

TEST(LdimeshVdb, MarschnerLobbAgreesWithOurMcOnTheSameLattice) {
  SKIP_WITHOUT_OPENVDB();
  auto src = L::make_source("implicit:marschner-lobb");
  const double iso = 0.5;
  const int cells = 64;
  L::Mesh vdb = lattice_mesh_at(*src, iso, cells, L::LatticeMethod::vdb);
  L::Mesh mc = lattice_mesh_at(*src, iso, cells, L::LatticeMethod::mc);
  EXPECT_EQ(L::validate_mesh(vdb), "");
  L::Reference ref = L::make_reference(*src, iso, 128, 0);
  L::Accuracy av = L::measure_accuracy(vdb, *src, iso, ref, 0);
  L::Accuracy am = L::measure_accuracy(mc, *src, iso, ref, 0);
  std::printf("Marschner-Lobb %d cells: vdb %zu triangles, forward mean %.3g max %.3g, centroids %.3g, backward "
              "mean %.3g; MC %zu triangles, forward mean %.3g max %.3g, centroids %.3g, backward mean %.3g\n",
              cells, vdb.triangle_count(), av.forward.mean, av.forward.max, av.forward_centroids.mean,
              av.backward.mean, mc.triangle_count(), am.forward.mean, am.forward.max, am.forward_centroids.mean,
              am.backward.mean);
  // One quad (two triangles) per crossed lattice edge against MC's about two triangles per
  // crossing vertex (Euler: F ~ 2V); they differ where the surface leaves the box (MC keeps
  // the boundary cells, volumeToMesh's outer cells are dropped).
  EXPECT_NEAR(double(vdb.triangle_count()), double(mc.triangle_count()), 0.05 * mc.triangle_count());
  // MC's vertices lie on lattice edges, volumeToMesh's average a cell's crossings (off the
  // surface by up to a cap height): the vertex error is larger, the faces' comparable.
  EXPECT_GT(av.forward.mean, am.forward.mean);
  EXPECT_LT(av.forward.mean, 4 * am.forward.mean);
  EXPECT_LT(av.forward_centroids.mean, 2 * am.forward_centroids.mean);
  EXPECT_GT(av.forward_centroids.mean, am.forward_centroids.mean / 2);
  EXPECT_LT(av.backward.mean, 2 * am.backward.mean);
  EXPECT_GT(av.backward.mean, am.backward.mean / 2);
  // The same topology: one open sheet ending on the box's walls, manifold.
  const L::Topology tv = L::topology(vdb), tm = L::topology(mc);
  EXPECT_EQ(tv.non_manifold_edges, 0u);
  EXPECT_EQ(tv.components, tm.components);
  EXPECT_EQ(tv.euler, tm.euler);
  EXPECT_GT(tv.boundary_edges, 0u);
  // The same winding as ours. At 64 cells the ripples are about 5 cells a period, and a few
  // faces across a ripple's crest face off the gradient at their centroid (ours: 94% along).
  EXPECT_GT(fraction_along_gradient(vdb, *src), 0.9);
  EXPECT_GT(fraction_along_gradient(mc, *src), 0.9);
}

TEST(LdimeshVdb, CoincidentVerticesOfSymmetricDataLeaveNoHole) {
  SKIP_WITHOUT_OPENVDB();
  const std::string path = test::shared_data("volumes/nucleon.nrrd");
  if (!test::file_exists(path)) GTEST_SKIP() << path << " missing";
  auto src = L::make_source(path);
  // At 116 cells volumeToMesh puts two vertices of one cell at the same point (the data's
  // symmetry); unwelded, the two quads between them have no area and leave a hole of 6 edges.
  const L::Topology tv = L::topology(lattice_mesh_at(*src, src->default_iso(), 116, L::LatticeMethod::vdb));
  const L::Topology tm = L::topology(lattice_mesh_at(*src, src->default_iso(), 116, L::LatticeMethod::mc));
  EXPECT_EQ(tv.boundary_edges, 0u);
  EXPECT_EQ(tv.non_manifold_edges, 0u);
  EXPECT_EQ(tv.components, tm.components);
  EXPECT_EQ(tv.euler, tm.euler);
}

TEST(LdimeshVdb, CliMatchesTriangleCountAndReportsLikeMc) {
  SKIP_WITHOUT_OPENVDB();
  TempDir t;
  auto r = run_tool("ldimesh", "implicit:sphere --method vdb --mc-triangles 20000 -q -o " + t.file("v.ply") +
                                   " --stats " + t.file("v.json"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::ifstream in(t.file("v.json"));
  nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["parameters"]["method"], "vdb");
  EXPECT_NEAR(double(j["triangles"]), 20000.0, 0.05 * 20000);
  EXPECT_GT(int(j["parameters"]["mc_cells"]), 2);
  EXPECT_TRUE(j["seconds"].contains("mc"));
  EXPECT_EQ(j["tool"], "ldimesh");
  EXPECT_EQ(j["topology"]["boundary_edges"], 0);
}

// ldimesh refuses `args` (exit 2, as every input error) with a message containing `message`,
// and writes no mesh.
void expect_refused(const std::string& args, const std::string& message) {
  TempDir t;
  auto r = run_tool("ldimesh", args + " -o " + t.file("m.ply"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find(message), std::string::npos) << r.output;
  EXPECT_FALSE(test::file_exists(t.file("m.ply")));
}

TEST(LdimeshVdb, AbsurdLatticesAreRefused) {
  SKIP_WITHOUT_OPENVDB();
  // Within --mc-cells' range for our two-slice MC, but a dense grid of 4097^3 points.
  expect_refused("implicit:sphere --method vdb --mc-cells 4096", "--method vdb: a lattice of 4096x4096x4096 cells");
  expect_refused("implicit:sphere --method vdb --mc-cells 100000", "--mc-cells");
}

TEST(LdimeshVdb, RefusedWithoutOpenVdb) {
  if (L::vdb_mesh_available()) GTEST_SKIP() << "this build has OpenVDB: the refusal is not reachable";
  expect_refused("implicit:sphere --method vdb", "needs OpenVDB");
}

}  // namespace
}  // namespace hpv
