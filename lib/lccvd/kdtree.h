// A static k-d tree over float points with removal, for the initialization (A): "each site takes
// its c_min nearest unassigned points" needs k-nearest queries among the points still alive,
// which nanoflann's static index cannot answer without re-querying ever larger k. Every node
// keeps the number of alive points below it, so dead subtrees are skipped in O(1).
// Distances are Euclidean (no periodic images): the initialization is a starting point only,
// the exchange works with toroidal distances.
//
// The points are copied in tree order (a leaf's points are contiguous), so a query reads
// memory in order instead of chasing indices; the build splits subtrees in parallel (OpenMP
// tasks; the top levels by libstdc++'s parallel selection) and numbers the nodes in preorder
// from the subtree sizes alone. Every split is by a total order, so each node holds the same
// points for any thread count (only their order inside a leaf may differ), and a query returns
// the same points. Queries are const and may run concurrently with each other.
#pragma once
#include <algorithm>
#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <numeric>
#include <optional>
#include <parallel/algorithm>
#include <queue>
#include <vector>

#include "lccvd/trace.h"

namespace hpv::lccvd {

// std::nth_element's result for a strict total order `less` (then the items on each side of
// mid are the same whatever the method), in fewer passes over a large range: the build's levels
// above the caches read and write a range two to three times in introselect. A sorted strided
// sample of 1024 items brackets mid's rank, one three-way partition pass moves the items below,
// inside and above the bracket into place, and only the bracket (about an eighth of the range)
// is selected in. Should the bracket miss mid (about 1e-4 for items in random order; always for
// a sample that misleads), the whole range is selected in instead. Ranges below 2^16 items go
// to std::nth_element directly.
template <class T, class Less>
void sampled_nth_element(T* first, T* mid, T* last, Less less) {
  constexpr std::size_t kMinSize = std::size_t(1) << 16, kSample = 1024, kBand = 64;
  const std::size_t n = std::size_t(last - first);
  if (n < kMinSize) {
    std::nth_element(first, mid, last, less);
    return;
  }
  std::vector<T> sample(kSample);
  for (std::size_t k = 0; k < kSample; ++k) sample[k] = first[k * (n / kSample)];
  std::sort(sample.begin(), sample.end(), less);
  const std::size_t at = std::size_t(mid - first) * kSample / n;
  const T lo = sample[at > kBand ? at - kBand : 0], hi = sample[std::min(kSample - 1, at + kBand)];
  // Dijkstra's three-way partition: [first, below) < lo <= [below, above) <= hi < [above, last).
  T *below = first, *it = first, *above = last;
  while (it < above) {
    if (less(*it, lo)) std::swap(*below++, *it++);
    else if (less(hi, *it)) std::swap(*it, *--above);
    else ++it;
  }
  if (below <= mid && mid < above) std::nth_element(below, mid, above, less);
  else std::nth_element(first, mid, last, less);
}

template <int D>
class KdTree {
 public:
  // pts: n points of D floats (copied).
  KdTree(const float* pts, std::size_t n, int leaf_size = 16) : n_(n), leaf_size_(std::max(1, leaf_size)) {
    // Sub-phases for HPV_LCCVD_TRACE (the GPU host has no profiler): copy, top levels, subtrees.
    std::optional<PhaseTrace> phase(std::in_place, "kdtree_copy");
    // The arrays are left uninitialized and first written by the threads (a serial zero fill
    // of n * 21 bytes would fault every page in on one core): leaf_of_ by the leaves of the
    // build, pos_of_ after it.
    items_.reset(new Item[n]);
    alive_.reset(new std::uint8_t[n]);
    pos_of_.reset(new std::uint32_t[n]);
    leaf_of_.reset(new int[n]);
    const std::ptrdiff_t N = std::ptrdiff_t(n);
#pragma omp parallel for schedule(static) if (n > kParallelBuild)
    for (std::ptrdiff_t i = 0; i < N; ++i) {
      for (int a = 0; a < D; ++a) items_[i].x[a] = pts[std::size_t(i) * D + a];
      items_[i].id = std::uint32_t(i);
      alive_[i] = 1;
    }
    if (n == 0) return;
    nodes_.resize(node_count(n));
    // The top levels split with a parallel selection (outside any parallel region: nested
    // regions would run on one thread); below, each subtree is an OpenMP task.
    std::vector<Subtree> below;
    phase.emplace("kdtree_top");
    build_top(Subtree{0, 0, std::uint32_t(n), -1}, &below);
    phase.emplace("kdtree_subtrees");
#pragma omp parallel
#pragma omp single
    for (const Subtree& t : below) {
#pragma omp task firstprivate(t)
      build(t.id, t.b, t.e, t.parent);
    }
#pragma omp parallel for schedule(static) if (n > kParallelBuild)
    for (std::ptrdiff_t s = 0; s < N; ++s) pos_of_[items_[s].id] = std::uint32_t(s);
  }

  std::size_t alive_count() const { return n_ == 0 ? 0 : nodes_[0].alive; }
  bool alive(std::uint32_t i) const { return alive_[pos_of_[i]] != 0; }

  void remove(std::uint32_t i) {
    const std::uint32_t s = pos_of_[i];
    if (!alive_[s]) return;
    alive_[s] = 0;
    for (int nd = leaf_of_[s]; nd >= 0; nd = nodes_[nd].parent) --nodes_[nd].alive;
  }

  // Removes the points `ids` (alive, distinct); see remove_positions.
  void remove_all(const std::vector<std::uint32_t>& ids) {
    std::vector<std::uint32_t> at(ids.size());
    for (std::size_t r = 0; r < ids.size(); ++r) at[r] = pos_of_[ids[r]];
    remove_positions(at);
  }

  // Removes the points at tree positions `at` (distinct). Calls for disjoint sets may run
  // concurrently (no query at the same time): the counts are decremented atomically, and
  // integer sums do not depend on the order. Each node's count drops once, by all of its points
  // that `at` removes: a site's points lie in a few neighbouring leaves whose paths to the root
  // share all but their last levels, and the top nodes are every thread's (one atomic per leaf
  // and level, and a sort of the points' leaves, were most of the initialization's removals).
  void remove_positions(const std::vector<std::uint32_t>& at) {
    // The leaves' paths, in node order, walked as one depth-first path from the root: a node
    // is decremented when the walk leaves it, by what was removed below it.
    struct Open {
      int node;
      std::uint32_t removed;
    };
    std::vector<Open> path;
    const auto close_deepest = [&] {
      const Open o = path.back();
      path.pop_back();
      __atomic_fetch_sub(&nodes_[o.node].alive, o.removed, __ATOMIC_RELAXED);
      if (!path.empty()) path.back().removed += o.removed;
    };
    const auto contains = [&](int nd, std::uint32_t s) { return nodes_[nd].begin <= s && s < nodes_[nd].end; };
    for (const auto& [leaf, removed] : removed_per_leaf(at)) {
      const std::uint32_t s = nodes_[leaf].begin;
      while (!path.empty() && !contains(path.back().node, s)) close_deepest();
      const std::size_t base = path.size();
      const int stop = path.empty() ? -1 : path.back().node;  // the deepest open ancestor
      for (int nd = leaf; nd != stop; nd = nodes_[nd].parent) path.push_back({nd, 0});
      std::reverse(path.begin() + std::ptrdiff_t(base), path.end());
      path.back().removed += removed;
    }
    while (!path.empty()) close_deepest();
  }

  // Up to k nearest alive points to q, nearest first (ties: lower index first), as point
  // indices; *kth_d2: the squared distance of the last one returned (0 when none).
  void nearest(const double* q, std::size_t k, std::vector<std::uint32_t>* out, double* kth_d2 = nullptr) const {
    nearest_positions(q, k, out, kth_d2);
    for (std::uint32_t& s : *out) s = items_[s].id;
  }

  // The same points as nearest(), as tree positions (id_at, x_at, alive_at and
  // remove_positions read them without the index's random accesses). The candidates go into a
  // buffer that is cut back to the k best whenever it holds 2k (nth_element), which costs O(1)
  // per candidate instead of a heap's O(log k) at k in the thousands.
  void nearest_positions(const double* q, std::size_t k, std::vector<std::uint32_t>* out,
                         double* kth_d2 = nullptr) const {
    out->clear();
    if (kth_d2) *kth_d2 = 0;
    if (k == 0 || alive_count() == 0) return;
    std::vector<Cand> cand;
    cand.reserve(2 * std::min(k, alive_count()) + leaf_size_);
    double worst = std::numeric_limits<double>::infinity();  // k-th best so far, once cut
    auto cut = [&] {
      std::nth_element(cand.begin(), cand.begin() + std::ptrdiff_t(k - 1), cand.end());
      cand.resize(k);
      worst = cand[k - 1].d2;
    };
    std::priority_queue<std::pair<double, int>, std::vector<std::pair<double, int>>, std::greater<>> todo;
    todo.push({0.0, 0});
    while (!todo.empty()) {
      auto [bound, nd] = todo.top();
      todo.pop();
      if (bound > worst) break;  // every point left is farther than k found ones
      const Node& node = nodes_[nd];
      if (node.alive == 0) continue;
      if (node.left < 0) {
        for (std::uint32_t s = node.begin; s < node.end; ++s) {
          if (!alive_[s]) continue;
          const double d2 = distance2(s, q);
          if (d2 <= worst) cand.push_back({d2, items_[s].id, s});  // ties kept: the sort decides
        }
        if (cand.size() >= 2 * k) {
          cut();
        } else if (worst == std::numeric_limits<double>::infinity() && cand.size() >= k) {
          // The first k candidates bound the k-th distance already: prune from here on.
          worst = std::max_element(cand.begin(), cand.end())->d2;
        }
        continue;
      }
      for (int c : {node.left, node.right})
        if (nodes_[c].alive > 0) todo.push({box_distance(nodes_[c], q), c});
    }
    if (cand.size() > k) cut();
    std::sort(cand.begin(), cand.end());
    out->resize(cand.size());
    for (std::size_t r = 0; r < cand.size(); ++r) (*out)[r] = cand[r].at;
    if (kth_d2) *kth_d2 = cand.back().d2;
  }

  // The squared distance from q to the point at tree position s, computed as nearest() does.
  double distance2(std::uint32_t s, const double* q) const {
    double d2 = 0;
    for (int a = 0; a < D; ++a) {
      const double d = double(items_[s].x[a]) - q[a];
      d2 += d * d;
    }
    return d2;
  }
  std::uint32_t id_at(std::uint32_t s) const { return items_[s].id; }
  const float* x_at(std::uint32_t s) const { return items_[s].x; }
  bool alive_at(std::uint32_t s) const { return alive_[s] != 0; }

 private:
  struct Item {
    float x[D];
    std::uint32_t id;
  };
  // A query's candidate: ordered by (squared distance, point index), a total order.
  struct Cand {
    double d2;
    std::uint32_t id, at;
    bool operator<(const Cand& o) const { return d2 < o.d2 || (d2 == o.d2 && id < o.id); }
  };
  struct Node {
    float lo[D], hi[D];
    std::uint32_t begin = 0, end = 0, alive = 0;
    int left = -1, right = -1, parent = -1;
  };

  // (leaf, points removed) for the alive points among tree positions `at`, in leaf order; marks
  // them dead. Counted in a hash table of the leaves (open addressing) instead of sorting the
  // points' leaves: a site's thousands of points fall in tens of leaves.
  std::vector<std::pair<int, std::uint32_t>> removed_per_leaf(const std::vector<std::uint32_t>& at) {
    std::size_t cap = 16;
    while (cap < 2 * at.size()) cap *= 2;
    std::vector<std::pair<int, std::uint32_t>> table(cap, {-1, 0u});
    for (std::uint32_t s : at) {
      if (!alive_[s]) continue;
      alive_[s] = 0;
      const int leaf = leaf_of_[s];
      std::size_t h = (std::uint32_t(leaf) * 2654435761u) & (cap - 1);
      while (table[h].first != -1 && table[h].first != leaf) h = (h + 1) & (cap - 1);
      table[h].first = leaf;
      ++table[h].second;
    }
    table.erase(std::remove_if(table.begin(), table.end(), [](const auto& e) { return e.first < 0; }), table.end());
    std::sort(table.begin(), table.end());
    return table;
  }

  // Nodes of a subtree of m points (preorder numbering needs the left subtree's size): a split
  // makes halves of floor and ceil size, so only two sizes per level occur; memoized.
  std::size_t node_count(std::size_t m) {
    if (m <= std::size_t(leaf_size_)) return 1;
    auto it = count_memo_.find(m);
    if (it != count_memo_.end()) return it->second;
    const std::size_t c = 1 + node_count(m / 2) + node_count(m - m / 2);
    count_memo_[m] = c;
    return c;
  }

  double box_distance(const Node& n, const double* q) const {
    double d2 = 0;
    for (int a = 0; a < D; ++a) {
      double d = 0;
      if (q[a] < n.lo[a]) d = n.lo[a] - q[a];
      else if (q[a] > n.hi[a]) d = q[a] - n.hi[a];
      d2 += d * d;
    }
    return d2;
  }

  struct Subtree {
    int id;
    std::uint32_t b, e;
    int parent;
  };

  // The split order of a node: its axis, ties by the point index (a total order, so every
  // selection puts the same points on each side).
  struct AxisLess {
    int axis;
    bool operator()(const Item& x, const Item& y) const {
      return x.x[axis] < y.x[axis] || (x.x[axis] == y.x[axis] && x.id < y.id);
    }
  };

  // The box of items_[b, e). The top levels' nodes (tens of millions of points, outside any
  // parallel region) reduce over threads; min and max do not depend on the order.
  void bounding_box(std::uint32_t b, std::uint32_t e, float* lo_out, float* hi_out) const {
    float lo[D], hi[D];
    for (int a = 0; a < D; ++a) { lo[a] = std::numeric_limits<float>::max(); hi[a] = -lo[a]; }
    // lo and hi are passed, not captured: inside the region they name the threads' copies.
    auto extend = [this](std::ptrdiff_t s, float* l, float* h) {
      for (int a = 0; a < D; ++a) {
        l[a] = std::min(l[a], items_[s].x[a]);
        h[a] = std::max(h[a], items_[s].x[a]);
      }
    };
    const std::ptrdiff_t B = b, E = e;
    if (e - b > kParallelSelect) {  // not as an if clause: an inactive region per node costs
#pragma omp parallel for schedule(static) reduction(min : lo[:D]) reduction(max : hi[:D])
      for (std::ptrdiff_t s = B; s < E; ++s) extend(s, lo, hi);
    } else {
      for (std::ptrdiff_t s = B; s < E; ++s) extend(s, lo, hi);
    }
    for (int a = 0; a < D; ++a) { lo_out[a] = lo[a]; hi_out[a] = hi[a]; }
  }

  // Node t's box and counts; false for a leaf (its points then name it), else *axis (the
  // widest) and the children's ids: id + 1 and id + 1 + (nodes of the left half).
  bool make_node(const Subtree& t, int* axis) {
    Node nd;
    nd.begin = t.b;
    nd.end = t.e;
    nd.alive = t.e - t.b;
    nd.parent = t.parent;
    bounding_box(t.b, t.e, nd.lo, nd.hi);
    if (t.e - t.b <= std::uint32_t(leaf_size_)) {
      for (std::uint32_t s = t.b; s < t.e; ++s) leaf_of_[s] = t.id;
      nodes_[t.id] = nd;
      return false;
    }
    *axis = 0;
    for (int a = 1; a < D; ++a)
      if (nd.hi[a] - nd.lo[a] > nd.hi[*axis] - nd.lo[*axis]) *axis = a;
    nd.left = t.id + 1;
    nd.right = t.id + 1 + int(count_memo_or_leaf((t.e - t.b) / 2));
    nodes_[t.id] = nd;
    return true;
  }

  // The levels above kParallelSelect points, one after the other, each split by a parallel
  // selection; the subtrees below go to *below.
  void build_top(const Subtree& t, std::vector<Subtree>* below) {
    if (t.e - t.b <= kParallelSelect) {
      below->push_back(t);
      return;
    }
    int axis = 0;
    if (!make_node(t, &axis)) return;
    const std::uint32_t mid = t.b + (t.e - t.b) / 2;
    __gnu_parallel::nth_element(items_.get() + t.b, items_.get() + mid, items_.get() + t.e, AxisLess{axis});
    build_top(Subtree{nodes_[t.id].left, t.b, mid, t.id}, below);
    build_top(Subtree{nodes_[t.id].right, mid, t.e, t.id}, below);
  }

  // Builds the subtree of node `id` over items_[b, e), its halves as tasks while large.
  void build(int id, std::uint32_t b, std::uint32_t e, int parent) {
    int axis = 0;
    if (!make_node(Subtree{id, b, e, parent}, &axis)) return;
    const std::uint32_t mid = b + (e - b) / 2;
    sampled_nth_element(items_.get() + b, items_.get() + mid, items_.get() + e, AxisLess{axis});
    const int left = nodes_[id].left, right = nodes_[id].right;
    const bool spawn = e - b > kParallelBuild;
#pragma omp task if (spawn)
    build(left, b, mid, id);
#pragma omp task if (spawn)
    build(right, mid, e, id);
#pragma omp taskwait
  }

  // node_count for a size already memoized by the constructor (read-only during the build).
  std::size_t count_memo_or_leaf(std::size_t m) const {
    return m <= std::size_t(leaf_size_) ? 1 : count_memo_.at(m);
  }

  static constexpr std::uint32_t kParallelBuild = 1u << 16;   // smaller subtrees: no task
  static constexpr std::uint32_t kParallelSelect = 1u << 22;  // larger nodes: parallel selection

  std::size_t n_;
  int leaf_size_;
  std::unique_ptr<Item[]> items_;           // tree order
  std::unique_ptr<std::uint8_t[]> alive_;   // tree order
  std::unique_ptr<std::uint32_t[]> pos_of_; // point index -> tree position
  std::unique_ptr<int[]> leaf_of_;          // tree position -> leaf node
  std::vector<Node> nodes_;
  std::map<std::size_t, std::size_t> count_memo_;
};

}  // namespace hpv::lccvd
