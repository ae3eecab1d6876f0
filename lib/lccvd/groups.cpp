#include "lccvd/groups.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>

namespace hpv::lccvd {

int displacement_cycle(int dim) { return dim == 2 ? 5 : 8; }

namespace {

// Partitions of fewer sites run on one thread (the CPU target's 1024 sites among them: there a
// team wake-up per iteration costs more than the partition); subtrees above kSpawnSites are
// built as tasks.
constexpr std::ptrdiff_t kParallelSites = 2048;
constexpr std::size_t kSpawnSites = 512;

// Unit direction number k of the cycle (k = 0: no displacement).
template <int D>
std::array<double, D> direction(int k) {
  std::array<double, D> d{};
  if (k == 0) return d;
  if (k <= D) {
    d[k - 1] = 1;
    return d;
  }
  // Diagonals: 2-D (1,1), (1,-1); 3-D (1,1,1), (1,1,-1), (1,-1,1), (-1,1,1).
  const int j = k - D - 1;
  for (int a = 0; a < D; ++a) d[a] = 1;
  if (D == 2 && j == 1) d[1] = -1;
  if (D == 3 && j > 0) d[3 - j] = -1;
  const double s = 1.0 / std::sqrt(double(D));
  for (int a = 0; a < D; ++a) d[a] *= s;
  return d;
}

}  // namespace

// The median-split tree of site_groups, kept between calls in a SiteGroupsMemo: each node's
// sites are items[b, e), and it records their bounding box and, when split, the site at the
// split, so that the next call can tell which nodes the sites that moved since leave as they were.
template <int D>
struct SiteTree {
  using Pos = std::array<double, D>;
  struct Node {
    int axis = -1;  // -1: leaf
    double split = 0;
    int child[2] = {-1, -1};      // below, at or above the split
    std::uint32_t b = 0, e = 0;   // its items
    std::uint32_t median = 0;     // split nodes: the site at the split (the least of the upper half)
    Pos lo{}, hi{};               // the bounding box of its sites
  };
  // A site's position wrapped into periodic boxes (once: the selection compares positions many
  // times, and wrapping costs a division and a floor) with its index, so that the median
  // selection moves contiguous records instead of chasing indices into the positions.
  struct Item {
    Pos at;
    std::uint32_t site;
  };
  int group_size = 0;
  std::vector<Node> nodes;
  std::vector<int> leaf_of_site;
  std::vector<Item> items;   // each node's sites in its range, in the order the builds left them
  std::vector<Pos> wrapped;  // per site, the positions the tree is of

  // Nodes of a subtree of m sites: preorder numbering from the sizes alone lets the halves be
  // built in parallel with the ids of the sequential recursion.
  static std::size_t node_count(std::size_t m, int group_size) {
    if (m <= std::size_t(group_size)) return 1;
    return 1 + node_count(m / 2, group_size) + node_count(m - m / 2, group_size);
  }

  // The order of the selections: by the coordinate, ties by site index (a strict total order,
  // so the element of each rank, hence the partition, does not depend on the input order).
  static bool less(const Item& x, const Item& y, int axis) {
    const double kx = x.at[axis], ky = y.at[axis];
    return kx < ky || (kx == ky && x.site < y.site);
  }

  // std::nth_element's result on items[b, e) at mid. The items come in the order the previous
  // build left them, and sites move little between iterations, so [mid, e) still holds nearly
  // the upper half: its least item is close to the median. One predictable pass partitions
  // around that item, and only the few items that crossed over are then selected among, with a
  // heap (partial_sort). nth_element on such input still made several mispredicting passes.
  // Far from the median (the first build, a changed split axis) it falls back to nth_element.
  void select_median(std::size_t b, std::size_t mid, std::size_t e, int axis) {
    const auto cmp = [axis](const Item& x, const Item& y) { return less(x, y, axis); };
    const auto first = items.begin() + std::ptrdiff_t(b), last = items.begin() + std::ptrdiff_t(e),
               middle = items.begin() + std::ptrdiff_t(mid);
    const Item pivot = *std::min_element(middle, last, cmp);
    // The pivot's rank: at most mid, since the e - mid items of [mid, e) are not below it.
    std::size_t q = b;
    for (auto it = first; it != last; ++it) q += less(*it, pivot, axis);  // branch-free
    if (mid - q > std::max<std::size_t>(16, (e - b) / 16)) {
      std::nth_element(first, middle, last, cmp);
      return;
    }
    // [b, q) below the pivot, [q, e) the pivot and above; the median is the (mid - q)-th least
    // of [q, e): the least mid - q + 1 of them sorted in place.
    std::partition(first, last, [&](const Item& x) { return less(x, pivot, axis); });
    std::partial_sort(items.begin() + std::ptrdiff_t(q), middle + 1, last, cmp);
  }

  void bounding_box(Node& nd) const {
    nd.lo.fill(std::numeric_limits<double>::max());
    nd.hi.fill(-std::numeric_limits<double>::max());
    for (std::size_t k = nd.b; k < nd.e; ++k)
      for (int a = 0; a < D; ++a) {
        const double x = items[k].at[a];
        nd.lo[a] = std::min(nd.lo[a], x);
        nd.hi[a] = std::max(nd.hi[a], x);
      }
  }

  // The split axis: the box's longest side, the first of equal ones.
  static int longest_axis(const Node& nd) {
    int axis = 0;
    for (int a = 1; a < D; ++a)
      if (nd.hi[a] - nd.lo[a] > nd.hi[axis] - nd.lo[axis]) axis = a;
    return axis;
  }

  // A leaf's extent: what its sites are displaced by.
  Pos extent(int leaf) const {
    const Node& nd = nodes[leaf];
    Pos x{};
    for (int a = 0; a < D; ++a) x[a] = nd.e > nd.b ? nd.hi[a] - nd.lo[a] : 0;
    return x;
  }

  // Node `id` over items[b, e); its children are id + 1 and id + 1 + (nodes of the left half).
  void build(int id, std::size_t b, std::size_t e) {
    Node& nd = nodes[id];
    nd.b = std::uint32_t(b);
    nd.e = std::uint32_t(e);
    bounding_box(nd);
    if (e - b <= std::size_t(group_size)) {
      nd.axis = -1;
      for (std::size_t k = b; k < e; ++k) leaf_of_site[items[k].site] = id;
      return;
    }
    const int axis = longest_axis(nd);
    const std::size_t mid = b + (e - b) / 2;
    select_median(b, mid, e, axis);
    nd.axis = axis;
    nd.split = items[mid].at[axis];
    nd.median = items[mid].site;
    nd.child[0] = id + 1;
    nd.child[1] = id + 1 + int(node_count(mid - b, group_size));
    const int l = nd.child[0], r = nd.child[1];
    const bool spawn = e - b > kSpawnSites;
#pragma omp task if (spawn)
    build(l, b, mid);
#pragma omp task if (spawn)
    build(r, mid, e);
#pragma omp taskwait
  }

  // Brings node `id` from the positions `wrapped` to the items' current ones; [mv, mv_end) are
  // the positions (increasing) of its items whose site moved, moved_site flags those sites.
  // A node without one stays as it is. Otherwise its box follows the moved sites (a pass over
  // its items only where one of them was on the box), and it is built again (as a task) if its
  // axis changes, its split site moved, or a moved site crossed the split; else its halves are
  // revised. Either way the node is what a build from scratch makes, since an unmoved split
  // site keeps its rank when no site crossed it; the time follows the moved sites.
  void revise(int id, const std::uint32_t* mv, const std::uint32_t* mv_end, const std::vector<std::uint8_t>& moved_site) {
    if (mv == mv_end) return;
    Node& nd = nodes[id];
    bool on_box = false;
    for (const std::uint32_t* k = mv; k != mv_end && !on_box; ++k) {
      const Pos& was = wrapped[items[*k].site];
      for (int a = 0; a < D; ++a) on_box = on_box || was[a] == nd.lo[a] || was[a] == nd.hi[a];
    }
    if (on_box) {
      bounding_box(nd);
    } else {
      for (const std::uint32_t* k = mv; k != mv_end; ++k)
        for (int a = 0; a < D; ++a) {
          nd.lo[a] = std::min(nd.lo[a], items[*k].at[a]);
          nd.hi[a] = std::max(nd.hi[a], items[*k].at[a]);
        }
    }
    if (nd.axis < 0) return;  // a leaf: the same sites, its box brought up to date
    const std::size_t mid = nd.b + (nd.e - nd.b) / 2;
    bool same = longest_axis(nd) == nd.axis && !moved_site[nd.median];
    const Item m{wrapped[nd.median], nd.median};  // where it is now when `same`
    const std::uint32_t* upper = mv;              // the first moved item of the upper half
    for (const std::uint32_t* k = mv; k != mv_end && same; ++k) {
      same = (*k < mid) == less(items[*k], m, nd.axis);
      if (*k < mid) upper = k + 1;
    }
    if (!same) {
      const std::size_t b = nd.b, e = nd.e;
#pragma omp task if (e - b > kSpawnSites)
      build(id, b, e);
      return;
    }
    revise(nd.child[0], mv, upper, moved_site);
    revise(nd.child[1], upper, mv_end, moved_site);
  }

  // The splits in the form the descent reads: a leaf leads to itself (axis 0, split +inf), so
  // that every descent takes `depth` steps without a test for the leaf.
  struct Step {
    double split;
    int axis;
    int child[2];
  };
  std::vector<Step> steps;
  int depth = 0;

  void flatten() {
    steps.resize(nodes.size());
    std::vector<int> level(nodes.size(), 0);
    depth = 0;
    for (std::size_t k = 0; k < nodes.size(); ++k) {  // preorder: a parent before its children
      const Node& nd = nodes[k];
      Step& st = steps[k];
      if (nd.axis < 0) {
        st = Step{std::numeric_limits<double>::infinity(), 0, {int(k), int(k)}};
        depth = std::max(depth, level[k]);
        continue;
      }
      st = Step{nd.split, nd.axis, {nd.child[0], nd.child[1]}};
      level[std::size_t(nd.child[0])] = level[std::size_t(nd.child[1])] = level[k] + 1;
    }
  }

  // The leaves of kLanes points (after flatten), descended side by side: each descent is a chain
  // of dependent loads and comparisons, and one at a time it was most of the partition's time;
  // kLanes independent chains overlap. The child is taken as an index, not a branch (the
  // comparisons are random).
  static constexpr int kLanes = 16;
  void descend_lanes(const Pos* p, int* leaf) const {
    int n[kLanes] = {};
    for (int d = 0; d < depth; ++d)
      for (int l = 0; l < kLanes; ++l) {
        const Step& st = steps[std::size_t(n[l])];
        n[l] = st.child[!(p[l][st.axis] < st.split)];
      }
    for (int l = 0; l < kLanes; ++l) leaf[l] = n[l];
  }
};

template <int D>
SiteGroupsMemo<D>::SiteGroupsMemo() : tree_(std::make_unique<SiteTree<D>>()) {}

template <int D>
SiteGroupsMemo<D>::~SiteGroupsMemo() = default;

template <int D>
std::vector<std::vector<std::uint32_t>> site_groups(const Diagram<D>& g, int group_size, int it,
                                                    SiteGroupsMemo<D>* memo) {
  using Pos = typename SiteTree<D>::Pos;
  const std::size_t n = g.sites();
  const std::ptrdiff_t S = std::ptrdiff_t(n);
  SiteTree<D> local;
  SiteTree<D>& tree = memo ? memo->tree() : local;
  // No tree yet, or one of other sizes: built from scratch, from the index order.
  const bool fresh = tree.items.size() != n || tree.group_size != group_size;
  if (fresh) {
    tree.group_size = group_size;
    tree.nodes.assign(n > 0 ? SiteTree<D>::node_count(n, group_size) : 0, typename SiteTree<D>::Node{});
    tree.leaf_of_site.assign(n, 0);
    tree.items.resize(n);
    for (std::size_t s = 0; s < n; ++s) tree.items[s].site = std::uint32_t(s);
    tree.wrapped.assign(n, Pos{});
  }
  std::vector<Pos> now(n);
  std::vector<std::uint8_t> moved_site(n), moved_item(n);
  std::vector<std::uint32_t> moved;  // item positions
  const auto dir = direction<D>(it % displacement_cycle(D));
  std::vector<int> leaf(n);
  // One team for the whole partition (a team wake-up per phase cost more than the phases).
#pragma omp parallel if (S >= kParallelSites)
  {
#pragma omp for schedule(static)
    for (std::ptrdiff_t s = 0; s < S; ++s) {
      for (int a = 0; a < D; ++a) now[s][a] = g.geo.wrap(a, g.site[s][a]);
      moved_site[s] = std::memcmp(&now[s], &tree.wrapped[s], sizeof(Pos)) != 0;  // bits: exact
    }
#pragma omp for schedule(static)
    for (std::ptrdiff_t k = 0; k < S; ++k) {
      const std::uint32_t s = tree.items[k].site;
      tree.items[k].at = now[s];
      moved_item[k] = moved_site[s];
    }
#pragma omp single
    if (n > 0) {
      if (fresh) {
        tree.build(0, 0, n);
      } else {
        for (std::size_t k = 0; k < n; ++k)
          if (moved_item[k]) moved.push_back(std::uint32_t(k));
        tree.revise(0, moved.data(), moved.data() + moved.size(), moved_site);
      }
    }  // the builds' tasks end at the barrier
#pragma omp single
    tree.flatten();
    // Sites in blocks of kLanes for descend_lanes (the last block padded with the origin).
    const std::ptrdiff_t blocks = (S + SiteTree<D>::kLanes - 1) / SiteTree<D>::kLanes;
#pragma omp for schedule(static)
    for (std::ptrdiff_t blk = 0; blk < blocks; ++blk) {
      Pos p[SiteTree<D>::kLanes] = {};
      int got[SiteTree<D>::kLanes];
      const std::ptrdiff_t s0 = blk * SiteTree<D>::kLanes, lanes = std::min<std::ptrdiff_t>(SiteTree<D>::kLanes, S - s0);
      for (std::ptrdiff_t l = 0; l < lanes; ++l) {
        const std::ptrdiff_t s = s0 + l;
        const Pos ext = tree.extent(tree.leaf_of_site[s]);
        // An axis without displacement keeps the wrapped position (wrap(x + 0) is wrap(x)).
        for (int a = 0; a < D; ++a)
          p[l][a] = dir[a] == 0 ? now[s][a] : g.geo.wrap(a, g.site[s][a] + 0.5 * ext[a] * dir[a]);
      }
      tree.descend_lanes(p, got);
      for (std::ptrdiff_t l = 0; l < lanes; ++l) leaf[s0 + l] = got[l];
    }
  }
  tree.wrapped.swap(now);
  // Leaves in node order; empty leaves (every site displaced away) drop out.
  std::vector<int> rank(tree.nodes.size(), -1);
  int count = 0;
  for (std::size_t k = 0; k < tree.nodes.size(); ++k)
    if (tree.nodes[k].axis < 0) rank[k] = count++;
  std::vector<std::vector<std::uint32_t>> groups(count);
  std::vector<std::uint32_t> size(std::size_t(count), 0);
  for (std::ptrdiff_t s = 0; s < S; ++s) ++size[std::size_t(rank[leaf[s]])];
  for (int k = 0; k < count; ++k) groups[k].reserve(size[k]);
  for (std::ptrdiff_t s = 0; s < S; ++s) groups[rank[leaf[s]]].push_back(std::uint32_t(s));
  groups.erase(std::remove_if(groups.begin(), groups.end(), [](const auto& v) { return v.empty(); }), groups.end());
  return groups;
}

std::vector<std::vector<SitePair>> swap_network(const std::vector<SitePair>& pairs) {
  // Pass p takes, in order, each pair the passes before it left whose sites no pair it took
  // already names; so each pair, in order, joins the first pass in which no earlier pair names
  // one of its sites. That pass is found from a bit per pass and site instead of a scan of the
  // pairs left for every pass (which was most of swap_network's time at a thousand pairs and
  // tens of passes). Greedy colouring needs fewer than twice the largest degree of passes.
  std::vector<std::vector<SitePair>> passes;
  if (pairs.empty()) return passes;
  std::uint32_t max_site = 0;
  for (const auto& p : pairs) max_site = std::max({max_site, p.first, p.second});
  const std::size_t sites = std::size_t(max_site) + 1;
  std::vector<std::uint32_t> degree(sites, 0);
  for (const auto& p : pairs) ++degree[p.first], ++degree[p.second];
  const std::size_t words = (2 * std::size_t(*std::max_element(degree.begin(), degree.end())) + 63) / 64;
  std::vector<std::uint64_t> used(sites * words, 0);  // bit k of site s: s is in pass k
  for (const auto& p : pairs) {
    std::uint64_t* a = &used[std::size_t(p.first) * words];
    std::uint64_t* b = &used[std::size_t(p.second) * words];
    std::size_t w = 0;
    while (~(a[w] | b[w]) == 0) ++w;  // a free bit exists: a and b are in at most 2 (degree - 1) passes
    const int bit = __builtin_ctzll(~(a[w] | b[w]));
    a[w] |= std::uint64_t(1) << bit;
    b[w] |= std::uint64_t(1) << bit;
    const std::size_t k = w * 64 + std::size_t(bit);
    if (k >= passes.size()) passes.resize(k + 1);
    passes[k].push_back(p);
  }
  return passes;
}

template class SiteGroupsMemo<2>;
template class SiteGroupsMemo<3>;
template std::vector<std::vector<std::uint32_t>> site_groups<2>(const Diagram<2>&, int, int, SiteGroupsMemo<2>*);
template std::vector<std::vector<std::uint32_t>> site_groups<3>(const Diagram<3>&, int, int, SiteGroupsMemo<3>*);

}  // namespace hpv::lccvd
