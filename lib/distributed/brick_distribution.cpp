#include "distributed/brick_distribution.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <deque>
#include <random>
#include <string>

#include "core/error.h"
#include "distributed/deterministic_random.h"

namespace hpv {
namespace {

const char* const kWhere = "brick distribution";

// The swap optimization stops after this many sweeps over all rank pairs even if a sweep still
// swapped. 64 ranks x 512 bricks converged in 8 to 66 sweeps (more with higher redundancy);
// every swap gains strictly, so the cap only bounds a pathological case.
constexpr int kMaxSweeps = 1000;

// Gains below this fraction of the potentials they are computed from are roundoff, not
// improvement: without the margin two near-equal swaps could undo each other sweep after sweep.
constexpr double kRelativeGainMargin = 1e-12;

// One term of Eq. 7.1: the square root of the Euclidean distance of two brick centres.
double pair_weight(const Vec3d& a, const Vec3d& b) { return std::sqrt(length(a - b)); }

// Who holds what while the distribution is built: a rank x brick matrix with the row and
// column counts kept alongside.
struct Holding {
  int ranks = 0, bricks = 0;
  std::vector<int> capacity;       // per rank, at most the brick count
  std::vector<int> load;           // per rank: bricks held
  std::vector<int> copies;         // per brick: ranks holding it
  std::vector<std::uint8_t> held;  // rank-major

  Holding(const std::vector<int>& cap, int brick_count)
      : ranks(int(cap.size())),
        bricks(brick_count),
        capacity(cap.size()),
        load(cap.size(), 0),
        copies(brick_count, 0),
        held(cap.size() * std::size_t(brick_count), 0) {
    for (int r = 0; r < ranks; ++r) capacity[r] = std::min(cap[r], brick_count);
  }
  bool holds(int r, int b) const { return held[std::size_t(r) * bricks + b] != 0; }
  bool full(int r) const { return load[r] == capacity[r]; }
  void add(int r, int b) {
    held[std::size_t(r) * bricks + b] = 1;
    ++load[r];
    ++copies[b];
  }
  void remove(int r, int b) {
    held[std::size_t(r) * bricks + b] = 0;
    --load[r];
    --copies[b];
  }
};

// Total capacity with each rank counted up to the brick count (a rank holds a brick once).
std::int64_t usable_capacity(const std::vector<int>& capacity, int brick_count) {
  std::int64_t total = 0;
  for (int c : capacity) total += std::min(c, brick_count);
  return total;
}

void validate(int brick_count, const DistributionParams& p) {
  const std::string B = std::to_string(brick_count);
  require(!p.capacity.empty(), kWhere, "no ranks");
  require(brick_count > 0, kWhere, "no bricks");
  for (std::size_t r = 0; r < p.capacity.size(); ++r)
    require(
        p.capacity[r] >= 0, kWhere,
        "rank " + std::to_string(r) + " has negative capacity " + std::to_string(p.capacity[r]));
  require(p.redundancy >= 0, kWhere, "negative redundancy " + std::to_string(p.redundancy));
  const int ranks = int(p.capacity.size());
  require(p.redundancy <= ranks, kWhere,
          "redundancy " + std::to_string(p.redundancy) + " exceeds the " + std::to_string(ranks) +
              " ranks");
  const std::int64_t usable = usable_capacity(p.capacity, brick_count);
  require(usable >= brick_count, kWhere,
          B + " bricks but the ranks hold only " + std::to_string(usable));
  const std::int64_t needed = std::int64_t(p.redundancy) * brick_count;
  require(needed <= usable, kWhere,
          "redundancy " + std::to_string(p.redundancy) + " needs " + std::to_string(needed) +
              " brick copies (" + B + " bricks x " + std::to_string(p.redundancy) +
              ") but the ranks hold only " + std::to_string(usable) +
              " (a rank holds each brick at most once)");
}

// Thesis: "in case of an index reaching the end of a list, the respective list is shuffled and
// the index is set to the beginning of that list".
void wrap(std::vector<int>& list, std::size_t& index, std::mt19937_64& rng) {
  if (index < list.size()) return;
  deterministic_shuffle(list, rng);
  index = 0;
}

bool held_by_all(const Holding& h, const std::vector<int>& devices, int brick) {
  return std::all_of(devices.begin(), devices.end(), [&](int d) { return h.holds(d, brick); });
}

// "Brick Distribution Initialization" as the thesis describes it: two shuffled lists walked
// with two indices. A brick that cannot be added stays and only the device index moves; a brick
// held by every remaining device is deleted; a full device is removed; a brick with K copies
// (redundancy K) is removed. Each walk through the brick list gives every listed brick one more
// copy, so copy counts stay within one of each other until bricks drop out.
void initialize(Holding& h, int redundancy, std::mt19937_64& rng) {
  std::vector<int> devices, bricks;
  for (int r = 0; r < h.ranks; ++r)
    if (h.capacity[r] > 0) devices.push_back(r);
  for (int b = 0; b < h.bricks; ++b) bricks.push_back(b);
  deterministic_shuffle(devices, rng);
  deterministic_shuffle(bricks, rng);
  std::size_t di = 0, bi = 0;
  while (!devices.empty() && !bricks.empty()) {
    const int d = devices[di], b = bricks[bi];
    if (!h.holds(d, b)) {
      h.add(d, b);
      if (redundancy > 0 && h.copies[b] == redundancy)
        bricks.erase(bricks.begin() + bi);
      else
        ++bi;
      if (h.full(d))
        devices.erase(devices.begin() + di);
      else
        ++di;
    } else if (held_by_all(h, devices, b)) {
      bricks.erase(bricks.begin() + bi);
    } else {
      ++di;
    }
    wrap(devices, di, rng);
    wrap(bricks, bi, rng);
  }
}

// Gives `brick` one more copy along a shortest augmenting path (breadth first, ranks and bricks
// in ascending order): a full rank that lacks the brick takes it and hands one of its own bricks
// on to another rank lacking that one, and so on until a rank with free capacity takes the last.
// Copy counts of all other bricks and loads of all but the last rank stay the same.
// Returns false when no such path exists.
bool augment(Holding& h, int brick) {
  std::vector<int> via_brick(h.ranks, -1);  // rank -> the brick it would take
  std::vector<int> via_rank(h.bricks, -1);  // brick -> the rank that would give it up
  std::vector<std::uint8_t> brick_seen(h.bricks, 0);
  std::deque<int> queue{brick};
  brick_seen[brick] = 1;
  int end = -1;
  while (!queue.empty() && end < 0) {
    const int u = queue.front();
    queue.pop_front();
    for (int r = 0; r < h.ranks; ++r) {
      if (via_brick[r] >= 0 || h.holds(r, u)) continue;
      via_brick[r] = u;
      if (!h.full(r)) {
        end = r;
        break;
      }
      for (int y = 0; y < h.bricks; ++y) {
        if (brick_seen[y] || !h.holds(r, y)) continue;
        brick_seen[y] = 1;
        via_rank[y] = r;
        queue.push_back(y);
      }
    }
  }
  if (end < 0) return false;
  for (int r = end;;) {
    const int u = via_brick[r];
    h.add(r, u);
    if (u == brick) break;
    r = via_rank[u];
    h.remove(r, u);
  }
  return true;
}

// With redundancy K the walk above can strand a brick below K copies: when the ranks that still
// have room all hold it already (e.g. one large rank and several small ones). validate() checked
// sum_r min(c_r, B) >= K * B, which is exactly the max-flow/min-cut (Gale-Ryser) condition for
// an assignment with K copies of every brick to exist, so an augmenting path always exists.
void complete_replication(Holding& h, int redundancy) {
  for (int b = 0; b < h.bricks; ++b)
    while (h.copies[b] < redundancy)
      if (!augment(h, b))
        throw Error(std::string(kWhere) + ": no augmenting path for brick " + std::to_string(b) +
                    " although the capacities suffice (internal error)");
}

// The walk keeps copy counts within one of each other only while no brick drops out: a brick
// that every device with room already holds is deleted with fewer copies than bricks that keep
// cycling (measured: 10 of 100 random equal-capacity cases ended with counts 2 apart).
// Thesis condition 2 asks for about equal counts, so auto redundancy evens them out: while the
// most copied brick `hi` has two copies more than the least copied `lo`, some rank holds `hi`
// but not `lo` (else lo would have at least as many copies) and replaces the one by the other.
// Loads stay, capacities stay filled, and the sum of squared counts drops, so it terminates.
void even_out_copies(Holding& h) {
  for (;;) {
    const auto [lo_it, hi_it] = std::minmax_element(h.copies.begin(), h.copies.end());
    if (*hi_it - *lo_it <= 1) return;
    const int lo = int(lo_it - h.copies.begin()), hi = int(hi_it - h.copies.begin());
    int r = 0;
    while (!h.holds(r, hi) || h.holds(r, lo)) ++r;
    h.remove(r, hi);
    h.add(r, lo);
  }
}

// pair_weight of every two bricks: a table while it takes at most 32 MiB (2048 bricks; the best
// swap search looks weights up far more often than there are pairs), computed otherwise.
class PairWeights {
 public:
  explicit PairWeights(const std::vector<Vec3d>& centers) : centers_(centers), n_(centers.size()) {
    if (n_ <= kMaxTableBricks) {
      table_.resize(n_ * n_);
      min_ = n_ > 1 ? pair_weight(centers[0], centers[1]) : 0;
      for (std::size_t a = 0; a < n_; ++a)
        for (std::size_t b = 0; b < n_; ++b) {
          table_[a * n_ + b] = pair_weight(centers[a], centers[b]);
          if (a != b) min_ = std::min(min_, table_[a * n_ + b]);
        }
      min_ *= 1 - 1e-12;
    }
    Vec3d lo = centers[0], hi = centers[0];
    for (const Vec3d& c : centers)
      for (int i = 0; i < 3; ++i) {
        lo[i] = std::min(lo[i], c[i]);
        hi[i] = std::max(hi[i], c[i]);
      }
    // The bounding box diagonal bounds every distance; the factors cover the roundoff.
    max_ = pair_weight(lo, hi) * (1 + 1e-12);
  }
  double operator()(int a, int b) const {
    return table_.empty() ? pair_weight(centers_[a], centers_[b]) : table_[std::size_t(a) * n_ + b];
  }
  // Bounds on the weight of two different bricks (the lower one is 0 without the table).
  double min() const { return min_; }
  double max() const { return max_; }

 private:
  static constexpr std::size_t kMaxTableBricks = 2048;
  const std::vector<Vec3d>& centers_;
  std::size_t n_;
  std::vector<double> table_;
  double min_ = 0, max_ = 0;
};

// For every rank r and brick x: P_r(x) = sum over the bricks s of r of pair_weight(x, s).
// Replacing brick o of rank r by brick n changes q_r by P_r(n) - pair_weight(n, o) - P_r(o),
// an O(1) lookup, and the update of P_r after the replacement is O(bricks).
using Potentials = std::vector<std::vector<double>>;

Potentials compute_potentials(const Holding& h, const PairWeights& w) {
  Potentials pot(h.ranks, std::vector<double>(h.bricks, 0.0));
  for (int r = 0; r < h.ranks; ++r)
    for (int s = 0; s < h.bricks; ++s)
      if (h.holds(r, s))
        for (int x = 0; x < h.bricks; ++x) pot[r][x] += w(x, s);
  return pot;
}

struct Swap {
  int give = -1, take = -1;  // r1 gives `give` to r2 and takes `take` from it
  double gain = 0;           // change of q_r1 + q_r2, sign-adjusted (clustered: its decrease)
};

// A brick that rank `from` holds and rank `to` does not, with sign * (P_to(b) - P_from(b)): its
// part of the gain when it moves from `from` to `to`.
struct Movable {
  int brick;
  double value;
};

std::vector<Movable> movable(const Holding& h, const Potentials& pot, int from, int to,
                             double sign) {
  std::vector<Movable> out;
  for (int b = 0; b < h.bricks; ++b)
    if (h.holds(from, b) && !h.holds(to, b)) out.push_back({b, sign * (pot[to][b] - pot[from][b])});
  return out;
}

void sort_by_value_descending(std::vector<Movable>& v) {
  std::sort(v.begin(), v.end(), [](const Movable& x, const Movable& y) {
    return x.value > y.value || (x.value == y.value && x.brick < y.brick);
  });
}

// The most beneficial exchange of a brick a held by r1 only with a brick b held by r2 only
// (ties: the lowest a, then the lowest b), or none (give < 0) if no exchange strictly improves.
// Exchanging bricks that only one of the two holds keeps every brick's copy count, every rank's
// load and the overlap of the two ranks. q_r1 changes by P1(b) - P1(a) - w(a,b) and q_r2 by
// P2(a) - P2(b) - w(a,b), so the gain is value(a) + value(b) - sign * 2 w(a,b), at most
// value(a) + value(b) + slack. With r2's list sorted, the search for an a stops where that bound
// falls below the best gain found: far fewer than |A| x |B| weight look-ups.
Swap best_swap(const Holding& h, const Potentials& pot, const PairWeights& w, int r1, int r2,
               double sign) {
  const std::vector<Movable> A = movable(h, pot, r1, r2, sign);
  std::vector<Movable> B = movable(h, pot, r2, r1, sign);
  if (B.empty()) return {};
  sort_by_value_descending(B);
  const double slack = sign > 0 ? -2.0 * w.min() : 2.0 * w.max();
  Swap best;
  for (const Movable& a : A) {
    for (const Movable& b : B) {
      if (a.value + b.value + slack < best.gain) break;
      const double gain = a.value + b.value - sign * 2.0 * w(a.brick, b.brick);
      const double margin = kRelativeGainMargin * (pot[r1][a.brick] + pot[r1][b.brick] +
                                                   pot[r2][a.brick] + pot[r2][b.brick]);
      if (gain <= margin) continue;
      const bool tie_but_lower = gain == best.gain && std::make_pair(a.brick, b.brick) <
                                                          std::make_pair(best.give, best.take);
      if (best.give < 0 || gain > best.gain || tie_but_lower) best = {a.brick, b.brick, gain};
    }
  }
  return best;
}

void apply_swap(Holding& h, Potentials& pot, const PairWeights& w, int r1, int r2, const Swap& s) {
  h.remove(r1, s.give);
  h.add(r1, s.take);
  h.remove(r2, s.take);
  h.add(r2, s.give);
  for (int x = 0; x < h.bricks; ++x) {
    const double d = w(x, s.take) - w(x, s.give);
    pot[r1][x] += d;
    pot[r2][x] -= d;
  }
}

// "Brick Distribution Optimization": sweeps over all rank pairs, each pair making its most
// beneficial swap if that strictly improves q_r1 + q_r2, until a sweep makes none. A pair found
// without a swap is skipped until one of its ranks changes (the search depends on nothing else).
// Measured (Release, one core of the shared 2-core dev machine; 64 ranks x 512 bricks of an 8^3
// grid, equal capacities 8 / 24 / 64 / 128 / 256, i.e. redundancy 1 / 3 / 8 / 16 / 32): the whole
// distribute_bricks takes 0.03 / 0.05-0.07 / 0.15-0.18 / 0.5 / 0.7-1.0 s, clustered 0.03 / 0.04 /
// 0.12 / 0.16 / 0.29 s; initialization alone is under 1 ms. The plain search (every pair of
// candidates, weights computed on the fly, no settled pairs) took 0.83 s at capacity 64, with the
// same swaps.
int optimize(Holding& h, const std::vector<Vec3d>& centers, bool clustered) {
  const double sign = clustered ? -1.0 : 1.0;
  const PairWeights w(centers);
  Potentials pot = compute_potentials(h, w);
  std::vector<std::uint64_t> version(h.ranks, 0);
  // Per pair (r1 < r2): the versions of r1 and r2 when the pair last had no improving swap.
  std::vector<std::pair<std::uint64_t, std::uint64_t>> settled(std::size_t(h.ranks) * h.ranks,
                                                               {UINT64_MAX, UINT64_MAX});
  int swaps = 0;
  for (int sweep = 0; sweep < kMaxSweeps; ++sweep) {
    const int swaps_before = swaps;
    for (int r1 = 0; r1 < h.ranks; ++r1)
      for (int r2 = r1 + 1; r2 < h.ranks; ++r2) {
        auto& pair_settled = settled[std::size_t(r1) * h.ranks + r2];
        if (pair_settled == std::make_pair(version[r1], version[r2])) continue;
        const Swap s = best_swap(h, pot, w, r1, r2, sign);
        if (s.give < 0) {
          pair_settled = {version[r1], version[r2]};
          continue;
        }
        apply_swap(h, pot, w, r1, r2, s);
        ++version[r1];
        ++version[r2];
        ++swaps;
      }
    if (swaps == swaps_before) break;
  }
  return swaps;
}

BrickDistribution to_distribution(const Holding& h, int swaps) {
  BrickDistribution d;
  d.bricks_of_rank.resize(h.ranks);
  d.ranks_of_brick.resize(h.bricks);
  for (int r = 0; r < h.ranks; ++r)
    for (int b = 0; b < h.bricks; ++b)
      if (h.holds(r, b)) {
        d.bricks_of_rank[r].push_back(b);
        d.ranks_of_brick[b].push_back(r);
      }
  d.swaps = swaps;
  return d;
}

}  // namespace

BrickDistribution distribute_bricks(const std::vector<Vec3d>& centers,
                                    const DistributionParams& p) {
  const int brick_count = int(centers.size());
  validate(brick_count, p);
  Holding h(p.capacity, brick_count);
  std::mt19937_64 rng(p.seed);
  initialize(h, p.redundancy, rng);
  if (p.redundancy > 0)
    complete_replication(h, p.redundancy);
  else
    even_out_copies(h);
  const int swaps = p.optimize ? optimize(h, centers, p.clustered) : 0;
  return to_distribution(h, swaps);
}

// Eq. 7.1. The thesis's text reads "sqrt  q_d = sum |b_i - b_j|" (the root sign lost its place
// in extraction); we take the sum of the square roots of the Euclidean distances, which rewards
// spread without letting one far pair dominate a rank's otherwise clumped bricks.
double distribution_quality(const std::vector<Vec3d>& centers, const std::vector<int>& bricks) {
  for (int b : bricks)
    if (b < 0 || b >= int(centers.size()))  // checked per brick: the message only on failure
      throw InputError("distribution quality: brick " + std::to_string(b) + " out of range [0, " +
                       std::to_string(centers.size()) + ")");
  double q = 0;
  for (std::size_t i = 0; i < bricks.size(); ++i)
    for (std::size_t j = i + 1; j < bricks.size(); ++j)
      q += pair_weight(centers[bricks[i]], centers[bricks[j]]);
  return q;
}

double distribution_redundancy(const BrickDistribution& d, int brick_count) {
  require(brick_count > 0, "distribution redundancy", "no bricks");
  std::int64_t copies = 0;
  for (const auto& bricks : d.bricks_of_rank) copies += std::int64_t(bricks.size());
  return double(copies) / brick_count;
}

}  // namespace hpv
