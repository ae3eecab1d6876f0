#include "simmat/cluster.h"

#include <algorithm>
#include <map>
#include <numeric>

namespace hpv::simmat {

namespace {

struct UnionFind {
  std::vector<std::uint64_t> parent;
  explicit UnionFind(std::uint64_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  std::uint64_t find(std::uint64_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  }
  // The smaller root wins, so the result does not depend on the order of unions.
  void unite(std::uint64_t a, std::uint64_t b) {
    a = find(a);
    b = find(b);
    if (a == b) return;
    if (a < b) parent[b] = a; else parent[a] = b;
  }
};

}  // namespace

Clusters cluster(const SimData& d, const ExtractParams& ep, const ClusterParams& cp) {
  const std::uint64_t S = d.signals(), T = d.T, N = S * T;
  auto vox = [&](std::uint64_t s, std::uint64_t t) { return t * S + s; };
  auto self = [&](std::uint64_t s, std::uint64_t t) { return int(d.self_count[s * T + t]); };
  auto cross = [&](std::uint64_t s, int dir, std::uint64_t t) { return int(d.cross_count[(s * d.ndir + dir) * T + t]); };
  auto active = [&](std::uint64_t s, std::uint64_t t) { return !d.flags[s] && self(s, t) >= cp.min_lines; };
  // Task 5: region growing by union-find.
  UnionFind uf(N);
  for (std::uint64_t s = 0; s < S; ++s)
    for (std::uint64_t t = 0; t < T; ++t) {
      if (!active(s, t)) continue;
      if (t + 1 < T && active(s, t + 1)) uf.unite(vox(s, t), vox(s, t + 1));
      for (int dir = 0; dir < d.ndir; ++dir) {
        const std::int64_t nb = neighbour(d, s, dir);
        if (nb >= 0 && active(nb, t) && cross(s, dir, t) > 0) uf.unite(vox(s, t), vox(nb, t));
      }
    }
  std::vector<std::uint64_t> count(N, 0);
  for (std::uint64_t v = 0; v < N; ++v)
    if (active(v % S, v / S)) ++count[uf.find(v)];
  Clusters c;
  c.T = d.T; c.D = d.D; c.H = d.H; c.W = d.W;
  c.labels.assign(N, 0);
  std::map<std::uint64_t, std::uint32_t> label_of_root;
  for (std::uint64_t v = 0; v < N; ++v) {
    if (!active(v % S, v / S)) continue;
    const std::uint64_t r = uf.find(v);
    if (count[r] < std::uint64_t(cp.min_size)) continue;
    auto it = label_of_root.find(r);
    if (it == label_of_root.end()) {
      it = label_of_root.emplace(r, std::uint32_t(label_of_root.size() + 1)).first;
      c.size.push_back(count[r]);
    }
    c.labels[v] = it->second;
  }
  const std::size_t C = c.size.size();
  // Task 6: masters.
  std::vector<long> best(C, -1);
  c.masters.assign(C, {0, 0, 0, 0});
  for (std::uint64_t v = 0; v < N; ++v) {
    const std::uint32_t l = c.labels[v];
    if (!l) continue;
    const std::uint64_t s = v % S, t = v / S;
    long strength = 0;
    for (int dir = 0; dir < d.ndir; ++dir) {
      const std::int64_t nb = neighbour(d, s, dir);
      if (nb >= 0 && c.labels[vox(nb, t)] == l) strength += cross(s, dir, t);
      // the -axis neighbour: its +axis matrix is the one with s
      const std::uint64_t step = dir == 0 ? 1 : dir == 1 ? d.W : std::uint64_t(d.W) * d.H;
      if (s >= step && neighbour(d, s - step, dir) == std::int64_t(s) && c.labels[vox(s - step, t)] == l)
        strength += cross(s - step, dir, t);
    }
    if (t > 0 && c.labels[vox(s, t - 1)] == l) strength += std::min(self(s, t), self(s, t - 1));
    if (t + 1 < T && c.labels[vox(s, t + 1)] == l) strength += std::min(self(s, t), self(s, t + 1));
    if (strength > best[l - 1]) {
      best[l - 1] = strength;
      c.masters[l - 1] = {std::int32_t(s % d.W), std::int32_t((s / d.W) % d.H), std::int32_t(s / (std::uint64_t(d.W) * d.H)),
                          std::int32_t(t)};
    }
  }
  // Task 7: links between the masters' signals, among the link_clusters largest clusters (ties:
  // the lower label), in parallel over pairs; each pair's weight lands in its own slot, so the
  // result does not depend on the thread count.
  std::vector<std::uint32_t> linked(C);
  std::iota(linked.begin(), linked.end(), 0u);
  if (cp.link_clusters > 0 && C > std::size_t(cp.link_clusters)) {
    std::stable_sort(linked.begin(), linked.end(), [&](std::uint32_t x, std::uint32_t y) { return c.size[x] > c.size[y]; });
    linked.resize(std::size_t(cp.link_clusters));
    std::sort(linked.begin(), linked.end());
  }
  auto signal_of = [&](std::size_t k) {
    const auto& m = c.masters[k];
    return d.normalized.data() + ((std::uint64_t(m[2]) * d.H + m[1]) * d.W + m[0]) * T;
  };
  for (std::size_t x = 0; x < linked.size(); ++x)
    for (std::size_t y = x + 1; y < linked.size(); ++y) c.link_pairs.push_back({linked[x] + 1, linked[y] + 1});
  c.link_weight.assign(c.link_pairs.size(), 0.f);
#pragma omp parallel for schedule(dynamic, 4)
  for (std::int64_t k = 0; k < std::int64_t(c.link_pairs.size()); ++k) {
    const auto& pr = c.link_pairs[k];
    auto lines = similarity_lines(signal_of(pr[0] - 1), signal_of(pr[1] - 1), d.T, false, ep.lines, true);
    float w = 0;
    for (auto& l : lines) w = std::max(w, float(l.duration()));
    c.link_weight[k] = w;
  }
  return c;
}

double adjusted_rand_index(const std::vector<int>& a, const std::vector<int>& b) {
  std::map<std::pair<int, int>, double> nij;
  std::map<int, double> ai, bj;
  for (std::size_t k = 0; k < a.size(); ++k) {
    nij[{a[k], b[k]}] += 1;
    ai[a[k]] += 1;
    bj[b[k]] += 1;
  }
  auto c2 = [](double x) { return x * (x - 1) / 2; };
  double sum_ij = 0, sum_a = 0, sum_b = 0;
  for (auto& [k, v] : nij) sum_ij += c2(v);
  for (auto& [k, v] : ai) sum_a += c2(v);
  for (auto& [k, v] : bj) sum_b += c2(v);
  const double expected = sum_a * sum_b / c2(double(a.size()));
  const double max_index = 0.5 * (sum_a + sum_b);
  return max_index == expected ? 1.0 : (sum_ij - expected) / (max_index - expected);
}

}  // namespace hpv::simmat
