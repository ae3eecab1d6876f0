// ldimesh refinement (lib/ldimesh/refine.h, thesis Sec. 5.2.2): validity, surface accuracy,
// hanging vertices, the backward error against the preview, combination after refinement and
// determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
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
                      int levels = 2) {
  auto src = L::make_source(source);
  L::PipelineParams p;
  p.res = res;
  p.stages = stages;
  p.threads = threads;
  p.refine_levels = levels;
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
    L::Reference reference = L::make_reference(*src, 0.75, 128, 0);
    L::Accuracy ap = L::measure_accuracy(pre.mesh, *src, 0.75, reference, 0);
    L::Accuracy ar = L::measure_accuracy(ref.mesh, *src, 0.75, reference, 0);
    std::printf("sphere N=%d: preview %zu tri, bwd mean %.3g max %.3g; refined %zu tri, bwd mean %.3g max %.3g, "
                "max | |v| - r | %.3g, non-manifold %zu -> %zu, split per pass %s\n",
                res, pre.mesh.triangle_count(), ap.backward.mean, ap.backward.max, ref.mesh.triangle_count(),
                ar.backward.mean, ar.backward.max, worst, tp.non_manifold_edges, tr.non_manifold_edges,
                ref.stats["refine"]["split_per_pass"].dump().c_str());
    EXPECT_LT(ar.backward.mean, ap.backward.mean) << res;
    EXPECT_LE(ar.backward.max, ap.backward.max) << res;
  }
}

TEST(LdimeshRefine, MarschnerLobbBackwardErrorDropsAndCombineStillWorks) {
  auto src = L::make_source("implicit:marschner-lobb");
  const double iso = src->default_iso();
  L::PipelineResult pre = run("implicit:marschner-lobb", 64, {"preview"});
  L::PipelineResult ref = run("implicit:marschner-lobb", 64, {"preview", "refine"});
  L::PipelineResult comb = run("implicit:marschner-lobb", 64, {"preview", "combine"});
  L::PipelineResult rc = run("implicit:marschner-lobb", 64, {"preview", "refine", "combine"});
  for (const L::Mesh* m : {&ref.mesh, &rc.mesh}) {
    EXPECT_EQ(L::validate_mesh(*m), "");
    EXPECT_EQ(L::validate_mesh(L::triangulate(*m)), "");
    EXPECT_EQ(L::topology(*m).non_manifold_edges, 0u);
  }
  EXPECT_EQ(t_junctions(ref.mesh), 0u);
  L::Reference reference = L::make_reference(*src, iso, 192, 0);
  L::Accuracy ap = L::measure_accuracy(pre.mesh, *src, iso, reference, 0);
  L::Accuracy ar = L::measure_accuracy(ref.mesh, *src, iso, reference, 0);
  L::Accuracy ac = L::measure_accuracy(comb.mesh, *src, iso, reference, 0);
  L::Accuracy arc = L::measure_accuracy(rc.mesh, *src, iso, reference, 0);
  L::Mesh mc = L::marching_cubes_matching(*src, iso, rc.mesh.triangle_count(), 0.05, 0, nullptr);
  L::Accuracy amc = L::measure_accuracy(mc, *src, iso, reference, 0);
  auto line = [](const char* what, const L::Mesh& m, const L::Accuracy& a) {
    std::printf("marschner-lobb N=64 %-16s %7zu tri  fwd centroid mean %.2e  bwd mean %.2e max %.2e\n", what,
                m.triangle_count(), a.forward_centroids.mean, a.backward.mean, a.backward.max);
  };
  line("preview", pre.mesh, ap);
  line("refine", ref.mesh, ar);
  line("combine", comb.mesh, ac);
  line("refine+combine", rc.mesh, arc);
  line("MC equal count", mc, amc);
  EXPECT_LT(ar.backward.mean, ap.backward.mean);
  EXPECT_LT(ar.backward.max, ap.backward.max);
  // Vertices stay on the surface through refinement and combination (Newton projection).
  EXPECT_LT(ar.forward.max, 1e-9);
  EXPECT_LT(arc.forward.max, 1e-9);
  // Against Marching Cubes at the refined+combined mesh's triangle count: faces closer to the
  // surface (centroids).
  EXPECT_LT(arc.forward_centroids.mean, amc.forward_centroids.mean);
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
}

}  // namespace
}  // namespace hpv
