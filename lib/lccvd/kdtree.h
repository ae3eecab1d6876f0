// A static k-d tree over float points with removal, for the initialization (A): "each site takes
// its c_min nearest unassigned points" needs k-nearest queries among the points still alive,
// which nanoflann's static index cannot answer without re-querying ever larger k. Every node
// keeps the number of alive points below it, so dead subtrees are skipped in O(1).
// Distances are Euclidean (no periodic images): the initialization is a starting point only,
// the exchange works with toroidal distances.
#pragma once
#include <algorithm>
#include <cstdint>
#include <limits>
#include <numeric>
#include <queue>
#include <vector>

namespace hpv::lccvd {

template <int D>
class KdTree {
 public:
  // pts: n points of D floats (kept by pointer: the caller keeps them alive and unchanged).
  KdTree(const float* pts, std::size_t n, int leaf_size = 16) : pts_(pts), n_(n), leaf_size_(leaf_size) {
    order_.resize(n);
    std::iota(order_.begin(), order_.end(), 0u);
    leaf_of_.assign(n, 0);
    alive_.assign(n, 1);
    nodes_.reserve(2 * (n / std::max(1, leaf_size / 2)) + 2);
    if (n > 0) build(0, n, -1);
  }

  std::size_t alive_count() const { return n_ == 0 ? 0 : nodes_[0].alive; }
  bool alive(std::uint32_t i) const { return alive_[i] != 0; }

  void remove(std::uint32_t i) {
    if (!alive_[i]) return;
    alive_[i] = 0;
    for (int nd = int(leaf_of_[i]); nd >= 0; nd = nodes_[nd].parent) --nodes_[nd].alive;
  }

  // Up to k nearest alive points to q, nearest first (ties: lower index first).
  void nearest(const double* q, std::size_t k, std::vector<std::uint32_t>* out) const {
    out->clear();
    if (k == 0 || alive_count() == 0) return;
    using Item = std::pair<double, std::uint32_t>;  // (squared distance, index)
    std::priority_queue<Item> best;                  // max-heap of the k best so far
    std::priority_queue<std::pair<double, int>, std::vector<std::pair<double, int>>, std::greater<>> todo;
    todo.push({0.0, 0});
    while (!todo.empty()) {
      auto [bound, nd] = todo.top();
      todo.pop();
      if (best.size() == k && bound > best.top().first) break;
      const Node& node = nodes_[nd];
      if (node.alive == 0) continue;
      if (node.left < 0) {
        for (std::uint32_t s = node.begin; s < node.end; ++s) {
          const std::uint32_t i = order_[s];
          if (!alive_[i]) continue;
          double d2 = 0;
          for (int a = 0; a < D; ++a) {
            const double d = double(pts_[std::size_t(i) * D + a]) - q[a];
            d2 += d * d;
          }
          Item it{d2, i};
          if (best.size() < k) best.push(it);
          else if (it < best.top()) { best.pop(); best.push(it); }
        }
        continue;
      }
      for (int c : {node.left, node.right})
        if (nodes_[c].alive > 0) todo.push({box_distance(nodes_[c], q), c});
    }
    out->resize(best.size());
    for (std::size_t r = best.size(); r-- > 0;) { (*out)[r] = best.top().second; best.pop(); }
  }

 private:
  struct Node {
    float lo[D], hi[D];
    std::uint32_t begin, end, alive;
    int left = -1, right = -1, parent = -1;
  };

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

  int build(std::uint32_t b, std::uint32_t e, int parent) {
    const int id = int(nodes_.size());
    nodes_.push_back(Node{});
    Node nd;
    nd.begin = b;
    nd.end = e;
    nd.alive = e - b;
    nd.parent = parent;
    for (int a = 0; a < D; ++a) { nd.lo[a] = std::numeric_limits<float>::max(); nd.hi[a] = -nd.lo[a]; }
    for (std::uint32_t s = b; s < e; ++s)
      for (int a = 0; a < D; ++a) {
        const float x = pts_[std::size_t(order_[s]) * D + a];
        nd.lo[a] = std::min(nd.lo[a], x);
        nd.hi[a] = std::max(nd.hi[a], x);
      }
    if (e - b <= std::uint32_t(leaf_size_)) {
      for (std::uint32_t s = b; s < e; ++s) leaf_of_[order_[s]] = std::uint32_t(id);
      nodes_[id] = nd;
      return id;
    }
    int axis = 0;
    for (int a = 1; a < D; ++a)
      if (nd.hi[a] - nd.lo[a] > nd.hi[axis] - nd.lo[axis]) axis = a;
    const std::uint32_t mid = b + (e - b) / 2;
    std::nth_element(order_.begin() + b, order_.begin() + mid, order_.begin() + e, [&](std::uint32_t x, std::uint32_t y) {
      const float px = pts_[std::size_t(x) * D + axis], py = pts_[std::size_t(y) * D + axis];
      return px < py || (px == py && x < y);
    });
    nodes_[id] = nd;
    const int l = build(b, mid, id);
    const int r = build(mid, e, id);
    nodes_[id].left = l;
    nodes_[id].right = r;
    return id;
  }

  const float* pts_;
  std::size_t n_;
  int leaf_size_;
  std::vector<std::uint32_t> order_, leaf_of_;
  std::vector<std::uint8_t> alive_;
  std::vector<Node> nodes_;
};

}  // namespace hpv::lccvd
