// ldimesh refinement (lib/ldimesh/refine.h, thesis Sec. 5.2.2): validity, surface accuracy,
// hanging vertices, the backward error against the preview, combination after refinement (the
// sphere closed), the quad 2-refinement templates and determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <unordered_map>
#include <unordered_set>

#include "ldimesh/distance.h"
#include "ldimesh/marching_cubes.h"
#include "ldimesh/pipeline.h"
#include "ldimesh/topology.h"

namespace hpv {
namespace {

namespace L = ldi;

L::PipelineResult run(const std::string& source, int res, const std::vector<std::string>& stages, int threads = 0,
                      bool quad_templates = false) {
  auto src = L::make_source(source);
  L::PipelineParams p;
  p.res = res;
  p.stages = stages;
  p.threads = threads;
  p.refine_quad_templates = quad_templates;
  return L::run_pipeline(*src, src->default_iso(), p);
}

// Hanging vertices: a boundary edge a-b with boundary edges a-m and m-b through a vertex m on
// (almost) the segment, i.e. a face edge that its neighbour sees split.
std::size_t t_junctions(const L::Mesh& m) {
  std::unordered_map<std::uint64_t, int> uses;
  for (const auto& f : m.faces)
    for (int c = 0; c < L::corners(f); ++c) ++uses[L::ukey(f[c], f[(c + 1) % L::corners(f)])];
  std::unordered_map<int, std::vector<int>> nb;
  for (const auto& [k, n] : uses)
    if (n == 1) {
      int a = int(k >> 32), b = int(k & 0xffffffffu);
      nb[a].push_back(b);
      nb[b].push_back(a);
    }
  std::size_t found = 0;
  for (const auto& [k, n] : uses) {
    if (n != 1) continue;
    int a = int(k >> 32), b = int(k & 0xffffffffu);
    const double ab = length(m.vertices[a] - m.vertices[b]);
    for (int x : nb[a]) {
      if (x == b) continue;
      bool also_b = false;
      for (int y : nb[b]) also_b |= y == x;
      if (also_b && length(m.vertices[a] - m.vertices[x]) + length(m.vertices[x] - m.vertices[b]) < 1.01 * ab) ++found;
    }
  }
  return found;
}

// Backward distances (reference surface points to the mesh) in units of the domain size: the
// measure of distance.h without its forward part, which these tests do not need.
L::ErrorStats backward(const L::Mesh& m, const L::Reference& ref, double unit) {
  L::TriangleIndex idx(m);
  std::vector<double> d(ref.surface_points.size());
  const long n = long(d.size());
#pragma omp parallel for schedule(dynamic, 256)
  for (long i = 0; i < n; ++i) d[i] = idx.distance(ref.surface_points[i]);
  return L::summarize(d, unit);
}

// The largest linearized distance |f - iso| / |grad f| of the vertices to the surface.
double max_vertex_offset(const L::Mesh& m, const L::ScalarSource& src, double iso) {
  double worst = 0;
  for (const auto& v : m.vertices) worst = std::max(worst, std::fabs(src.value(v) - iso) / length(src.gradient(v)));
  return worst;
}

double max_radius_error(const L::Mesh& m, double r) {
  double worst = 0;
  for (const auto& v : m.vertices) worst = std::max(worst, std::fabs(length(v) - r));
  return worst;
}

TEST(LdimeshRefine, SphereStaysValidOnTheSurfaceAndGetsCloser) {
  auto src = L::make_source("implicit:sphere");
  for (int res : {32, 64}) {
    L::PipelineResult pre = run("implicit:sphere", res, {"preview"});
    L::PipelineResult ref = run("implicit:sphere", res, {"preview", "refine"});
    ASSERT_GT(ref.mesh.faces.size(), pre.mesh.faces.size()) << res;
    EXPECT_EQ(L::validate_mesh(ref.mesh), "") << res;
    EXPECT_EQ(L::validate_mesh(L::triangulate(ref.mesh)), "") << res;
    const double worst = max_radius_error(ref.mesh, 0.75);
    EXPECT_LT(worst, 1e-9) << res;
    const L::Topology tp = L::topology(pre.mesh), tr = L::topology(ref.mesh);
    EXPECT_EQ(tr.non_manifold_edges, tp.non_manifold_edges) << res;
    EXPECT_EQ(t_junctions(ref.mesh), 0u) << res;
    L::Reference reference = L::make_reference(*src, 0.75, 67, 0);
    const L::ErrorStats bp = backward(pre.mesh, reference, 2), br = backward(ref.mesh, reference, 2);
    std::printf("sphere N=%d: preview %zu tri, bwd mean %.3g max %.3g; refined %zu tri, bwd mean %.3g max %.3g, "
                "max | |v| - r | %.3g, non-manifold %zu -> %zu, split per pass %s\n",
                res, pre.mesh.triangle_count(), bp.mean, bp.max, ref.mesh.triangle_count(), br.mean, br.max, worst, tp.non_manifold_edges, tr.non_manifold_edges,
                ref.stats["refine"]["split_per_pass"].dump().c_str());
    EXPECT_LT(br.mean, bp.mean) << res;
    EXPECT_LE(br.max, bp.max) << res;
  }
}

TEST(LdimeshRefine, MarschnerLobbBackwardErrorDropsAndCombineStillWorks) {
  auto src = L::make_source("implicit:marschner-lobb");
  const double iso = src->default_iso(), unit = src->domain().size();
  L::PipelineResult pre = run("implicit:marschner-lobb", 64, {"preview"});
  L::PipelineResult ref = run("implicit:marschner-lobb", 64, {"preview", "refine"});
  L::PipelineResult rc = run("implicit:marschner-lobb", 64, {"preview", "refine", "combine"});
  for (const L::Mesh* m : {&ref.mesh, &rc.mesh}) {
    EXPECT_EQ(L::validate_mesh(*m), "");
    EXPECT_EQ(L::validate_mesh(L::triangulate(*m)), "");
    EXPECT_EQ(L::topology(*m).non_manifold_edges, 0u);
    // Every vertex on the surface (ray crossings, projections, and combine's moves).
    EXPECT_LT(max_vertex_offset(*m, *src, iso), 1e-9);
  }
  EXPECT_EQ(t_junctions(ref.mesh), 0u);
  // A coarse reference (67 cells, prime so that its lattice lines do not fall on the LDI rays;
  // the bench uses 384) keeps the test fast; the margins are wide.
  L::Reference reference = L::make_reference(*src, iso, 67, 0);
  L::Mesh mc = L::marching_cubes_matching(*src, iso, rc.mesh.triangle_count(), 0.05, 0, nullptr);
  const L::ErrorStats bp = backward(pre.mesh, reference, unit), br = backward(ref.mesh, reference, unit),
                      brc = backward(rc.mesh, reference, unit), bmc = backward(mc, reference, unit);
  auto line = [](const char* what, const L::Mesh& m, const L::ErrorStats& b) {
    std::printf("marschner-lobb N=64 %-15s %7zu tri  bwd mean %.2e max %.2e\n", what, m.triangle_count(), b.mean, b.max);
  };
  line("preview", pre.mesh, bp);
  line("refine", ref.mesh, br);
  line("refine+combine", rc.mesh, brc);
  line("MC equal count", mc, bmc);
  EXPECT_LT(br.mean, bp.mean);
  EXPECT_LT(br.max, bp.max);
  // Against Marching Cubes at the refined and combined mesh's triangle count: the backward mean
  // is lower (measured 7x lower; the max, set by the crest holes, is about equal and not asserted).
  EXPECT_LT(brc.mean, bmc.mean);
}

TEST(LdimeshRefine, QuadTemplatesGiveAConformingQuadMesh) {
  auto src = L::make_source("implicit:sphere");
  L::PipelineResult pre = run("implicit:sphere", 32, {"preview"});
  L::PipelineResult tri = run("implicit:sphere", 32, {"preview", "refine"});
  L::PipelineResult quad = run("implicit:sphere", 32, {"preview", "refine"}, 0, true);
  L::PipelineResult comb = run("implicit:sphere", 32, {"preview", "refine", "combine"}, 0, true);
  ASSERT_GT(quad.mesh.faces.size(), pre.mesh.faces.size());
  for (const auto& f : quad.mesh.faces) ASSERT_FALSE(L::Mesh::is_triangle(f));
  EXPECT_EQ(L::validate_mesh(quad.mesh), "");
  EXPECT_EQ(L::validate_mesh(L::triangulate(quad.mesh)), "");
  EXPECT_LT(max_radius_error(quad.mesh, 0.75), 1e-9);
  EXPECT_EQ(t_junctions(quad.mesh), 0u);
  const L::Topology tq = L::topology(quad.mesh), tt = L::topology(tri.mesh);
  EXPECT_EQ(tq.non_manifold_edges, 0u);
  // The same growth and trimming: the patch borders agree with the triangle templates' (a
  // hanging vertex would add boundary edges).
  EXPECT_EQ(tq.boundary_edges, tt.boundary_edges);
  EXPECT_EQ(L::validate_mesh(comb.mesh), "");
  EXPECT_EQ(L::topology(comb.mesh).non_manifold_edges, 0u);
  L::Reference reference = L::make_reference(*src, 0.75, 67, 0);
  const L::ErrorStats bp = backward(pre.mesh, reference, 2), bq = backward(quad.mesh, reference, 2);
  std::printf("sphere N=32 quad templates: %zu quads (preview %zu), boundary %zu, bwd mean %.3g -> %.3g, split per pass %s\n",
              quad.mesh.faces.size(), pre.mesh.faces.size(), tq.boundary_edges, bp.mean, bq.mean,
              quad.stats["refine"]["split_per_pass"].dump().c_str());
  EXPECT_LT(bq.mean, bp.mean);
}

// At N = 64 the refined patches' corner faces, where three patches meet (the cube corners),
// came within 0.1 pixel of each other after the r = 1 trim and the boundary layer; the filling
// could not get past those slivers and left a 61-edge loop. combine drops border faces that
// close to another patch (faces_crowded), after which every triangulation closes the sphere.
TEST(LdimeshRefine, SphereIsClosedAfterRefineAndCombine) {
  for (int res : {48, 64, 96}) {
    for (bool quad_templates : {false, true}) {
      L::PipelineResult r = run("implicit:sphere", res, {"preview", "refine", "combine"}, 0, quad_templates);
      const std::string what = std::to_string(res) + (quad_templates ? " quad templates" : " triangle templates");
      EXPECT_EQ(L::validate_mesh(r.mesh), "") << what;
      EXPECT_EQ(L::validate_mesh(L::triangulate(r.mesh)), "") << what;
      const L::Topology t = L::topology(r.mesh);
      std::printf("sphere N=%s: %zu faces, %zu boundary / %zu non-manifold edges, %zu components, Euler %ld, "
                  "%d faces crowded, max | |v| - r | %.3g\n",
                  what.c_str(), t.faces, t.boundary_edges, t.non_manifold_edges, t.components, t.euler,
                  int(r.stats["combine"]["faces_crowded"]), max_radius_error(r.mesh, 0.75));
      EXPECT_EQ(t.boundary_edges, 0u) << what;
      EXPECT_EQ(t.non_manifold_edges, 0u) << what;
      EXPECT_EQ(t.components, 1u) << what;
      EXPECT_EQ(t.euler, 2) << what;
      EXPECT_EQ(r.stats["combine"]["open_loops"], 0) << what;
      // LDI samples, extension samples and the quality pass's moves all lie on the sphere.
      EXPECT_LT(max_radius_error(r.mesh, 0.75), 1e-9) << what;
    }
  }
}

TEST(LdimeshRefine, SameMeshForAnyThreadCount) {
  L::PipelineResult a = run("implicit:marschner-lobb", 32, {"preview", "refine"}, 1);
  L::PipelineResult b = run("implicit:marschner-lobb", 32, {"preview", "refine"}, 2);
  ASSERT_GT(a.mesh.faces.size(), 0u);
  EXPECT_EQ(a.mesh.faces, b.mesh.faces);
  ASSERT_EQ(a.mesh.vertices.size(), b.mesh.vertices.size());
  for (std::size_t i = 0; i < a.mesh.vertices.size(); ++i) {
    EXPECT_EQ(a.mesh.vertices[i].x, b.mesh.vertices[i].x);
    EXPECT_EQ(a.mesh.vertices[i].y, b.mesh.vertices[i].y);
    EXPECT_EQ(a.mesh.vertices[i].z, b.mesh.vertices[i].z);
  }
  EXPECT_EQ(a.stats["refine"], b.stats["refine"]);
  L::PipelineResult c = run("implicit:marschner-lobb", 32, {"preview", "refine"}, 1, true);
  L::PipelineResult d = run("implicit:marschner-lobb", 32, {"preview", "refine"}, 2, true);
  EXPECT_EQ(c.mesh.faces, d.mesh.faces);
  EXPECT_EQ(c.mesh.vertices.size(), d.mesh.vertices.size());
}

}  // namespace
}  // namespace hpv
