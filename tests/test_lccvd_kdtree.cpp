// The k-d tree of the initialization (A) (lib/lccvd/kdtree.h) against brute force: k nearest
// alive points with removals, ties by index (duplicate points), k above the alive count; and
// the parallel rounds of the first phase (take_nearest_points) against the one-thread result.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <array>
#include <random>
#include <vector>

#include "lccvd/kdtree.h"
#include "lccvd/lccvd.h"
#include "lccvd/particles.h"

namespace hpv::lccvd {
namespace {

template <int D>
std::vector<std::uint32_t> brute_nearest(const std::vector<float>& pts, const std::vector<bool>& alive,
                                         const double* q, std::size_t k) {
  std::vector<std::pair<double, std::uint32_t>> all;
  for (std::uint32_t i = 0; i < alive.size(); ++i) {
    if (!alive[i]) continue;
    double d2 = 0;
    for (int a = 0; a < D; ++a) d2 += (double(pts[i * D + a]) - q[a]) * (double(pts[i * D + a]) - q[a]);
    all.push_back({d2, i});
  }
  const std::size_t m = std::min(k, all.size());
  std::partial_sort(all.begin(), all.begin() + std::ptrdiff_t(m), all.end());
  all.resize(m);
  std::vector<std::uint32_t> ids;
  for (const auto& c : all) ids.push_back(c.second);
  return ids;
}

template <int D>
void check_against_brute_force(std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  const std::size_t n = 6000;
  std::vector<float> pts(n * D);
  for (auto& x : pts) x = u(rng);
  for (std::size_t i = 0; i < 300; ++i)  // exact duplicates: ties decided by the index
    for (int a = 0; a < D; ++a) pts[(n - 1 - i) * D + a] = pts[i * D + a];
  KdTree<D> tree(pts.data(), n, 8);
  std::vector<bool> alive(n, true);
  std::vector<std::uint32_t> got;
  for (int round = 0; round < 40; ++round) {
    double q[D];
    for (int a = 0; a < D; ++a) q[a] = u(rng);
    const std::size_t k = std::size_t(1 + rng() % 200);  // 40 rounds leave points alive
    double kth = -1;
    tree.nearest(q, k, &got, &kth);
    const auto want = brute_nearest<D>(pts, alive, q, k);
    ASSERT_EQ(got, want) << "round " << round << ", k " << k;
    ASSERT_FALSE(got.empty());
    double d2 = 0;
    for (int a = 0; a < D; ++a) d2 += (double(pts[got.back() * D + a]) - q[a]) * (double(pts[got.back() * D + a]) - q[a]);
    EXPECT_EQ(kth, d2);
    // Remove what the query found, half one by one and half at once.
    std::vector<std::uint32_t> batch(got.begin() + std::ptrdiff_t(got.size() / 2), got.end());
    for (std::size_t r = 0; r < got.size() / 2; ++r) tree.remove(got[r]);
    tree.remove_all(batch);
    for (std::uint32_t i : got) alive[i] = false;
    std::size_t left = 0;
    for (bool b : alive) left += b;
    ASSERT_EQ(tree.alive_count(), left);
    for (std::uint32_t i : got) EXPECT_FALSE(tree.alive(i));
  }
  // k beyond the points left: all of them, nearest first.
  const double q[D] = {};
  tree.nearest(q, n, &got);
  EXPECT_EQ(got, brute_nearest<D>(pts, alive, q, n));
}

TEST(LccvdKdTree, NearestAliveMatchesBruteForce2D) { check_against_brute_force<2>(5); }
TEST(LccvdKdTree, NearestAliveMatchesBruteForce3D) { check_against_brute_force<3>(6); }

// Above 4M points the top levels split by libstdc++'s parallel selection (kParallelSelect):
// queries must still return the brute-force answer, for one thread and for several.
TEST(LccvdKdTree, LargeTreeWithParallelSelectionMatchesBruteForce) {
  const std::size_t n = (std::size_t(1) << 22) + 12345;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  std::vector<float> pts(n * 2);
  for (auto& x : pts) x = u(rng);
  const std::vector<bool> alive(n, true);
  std::vector<std::array<double, 2>> queries;
  std::vector<std::vector<std::uint32_t>> want;
  for (int k = 0; k < 3; ++k) {
    queries.push_back({u(rng), u(rng)});
    want.push_back(brute_nearest<2>(pts, alive, queries.back().data(), 300));
  }
  const int threads = omp_get_max_threads();
  for (int t : {1, std::max(2, threads)}) {
    omp_set_num_threads(t);
    KdTree<2> tree(pts.data(), n);
    std::vector<std::uint32_t> got;
    for (std::size_t k = 0; k < queries.size(); ++k) {
      tree.nearest(queries[k].data(), 300, &got);
      EXPECT_EQ(got, want[k]) << t << " threads";
    }
  }
  omp_set_num_threads(threads);
}

// The point tree's build splits ranges of 2^16 items and more with sampled_nth_element: it must
// give std::nth_element's element at mid with no greater item before it and no smaller after,
// at any rank: for random items (the sample's bracket holds mid), for many equal keys (ties by
// index), and for items whose sampled positions hold the smallest keys (the bracket misses mid
// and the whole range is selected in).
TEST(LccvdKdTree, SampledSelectionGivesTheNthElement) {
  using Item = std::pair<float, std::uint32_t>;  // (key, index): a strict total order
  const auto less = [](const Item& a, const Item& b) { return a < b; };
  std::mt19937 rng(13);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  for (const int kind : {0, 1, 2})
    for (const std::size_t n : {std::size_t(1000), std::size_t(65536), std::size_t(200003)}) {
      std::vector<Item> items(n);
      for (std::uint32_t i = 0; i < n; ++i) {
        float key = u(rng);
        if (kind == 1) key = float(rng() % 7);                            // ties
        if (kind == 2 && n >= 1024 && i % (n / 1024) == 0) key = -1.f - u(rng);  // a misleading sample
        items[i] = {key, i};
      }
      for (const double rank : {0.0, 0.01, 0.5, 0.77, 1.0 - 1e-9}) {
        const std::size_t m = std::size_t(rank * double(n));
        std::vector<Item> got = items, want = items;
        sampled_nth_element(got.data(), got.data() + m, got.data() + n, less);
        std::nth_element(want.begin(), want.begin() + std::ptrdiff_t(m), want.end(), less);
        ASSERT_EQ(got[m], want[m]) << "kind " << kind << ", n " << n << ", rank " << m;
        for (std::size_t k = 0; k < m; ++k) ASSERT_FALSE(less(got[m], got[k])) << k;
        for (std::size_t k = m + 1; k < n; ++k) ASSERT_FALSE(less(got[k], got[m])) << k;
        std::sort(got.begin(), got.end());
        std::sort(want.begin(), want.end());
        ASSERT_EQ(got, want);  // a permutation
      }
    }
}

// The first phase of (A) takes the nearest points of several sites per round in parallel; with
// 1, 3 and 8 threads (rounds of different sizes) it must give the sequential loop's diagram.
TEST(LccvdKdTree, ParallelInitializationRoundsMatchOneThread) {
  const Particles pts = read_particles("synthetic:balzer-constant?n=80000&seed=3", ReadOptions{});
  std::vector<double> first;
  std::vector<std::uint32_t> first_assignment;
  for (int threads : {1, 3, 8}) {
    Params p;
    p.points_per_site = 400;  // >= 256: the rounds run in parallel (init.cpp)
    p.threads = threads;
    p.max_iterations = 0;  // the initialization alone
    Solver solver(pts, p);
    const StepResult r = solver.step(0);
    if (first.empty()) {
      first = r.sites;
      first_assignment = r.assignment;
    } else {
      EXPECT_EQ(first, r.sites) << threads << " threads";
      EXPECT_EQ(first_assignment, r.assignment) << threads << " threads";
    }
  }
}

}  // namespace
}  // namespace hpv::lccvd
