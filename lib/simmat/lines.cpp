#include "simmat/lines.h"

#include <emmintrin.h>  // SSE2: part of every x86-64 target

#include <algorithm>
#include <cmath>
#include <limits>

namespace hpv::simmat {

double Polyline::slope() const {
  const double di = pts.back()[0] - pts.front()[0], dj = pts.back()[1] - pts.front()[1];
  if (dj == 0) return di >= 0 ? std::numeric_limits<double>::infinity() : -std::numeric_limits<double>::infinity();
  return di / dj;
}

int state_count(int T, const LineParams& p) { return T - (p.embed_m - 1) * p.embed_tau; }

double state_distance(const float* a, const float* b, int i, int j, const LineParams& p) {
  double d = 0;
  for (int k = 0; k < p.embed_m; ++k) d = std::max(d, double(std::abs(a[i + k * p.embed_tau] - b[j + k * p.embed_tau])));
  return d;
}

bool passes_filters(const Polyline& line, const LineParams& p) {
  const double s = line.slope();
  return line.duration() >= p.min_length && s >= p.slope_min && s <= p.slope_max;
}

void add_coverage(const std::vector<Polyline>& lines, std::vector<std::uint16_t>& count) {
  const int T = int(count.size());
  for (const auto& l : lines) {
    int a0 = int(std::ceil(l.imin)), a1 = int(std::floor(l.imax));
    int b0 = int(std::ceil(l.jmin)), b1 = int(std::floor(l.jmax));
    if (a0 > b0) { std::swap(a0, b0); std::swap(a1, b1); }
    // the union of [a0, a1] and [b0, b1], each step once
    auto bump = [&](int lo, int hi) {
      for (int t = std::max(lo, 0); t <= std::min(hi, T - 1); ++t)
        if (count[t] < 65535) ++count[t];
    };
    if (b0 <= a1 + 1) bump(a0, std::max(a1, b1));
    else { bump(a0, a1); bump(b0, b1); }
  }
}

namespace {

// A segment end: an edge crossing (shared by the two cells of the edge) or a transition node
// (shared by its four cells). key = (node index << 2) | kind.
enum Kind : std::uint64_t { kEdgeH = 0, kEdgeV = 1, kNode = 2, kCellCentre = 3 };

struct End {
  std::uint64_t key;
  float i, j;
};
struct Segment {
  End e[2];
};

// The signs of g over whole rows of the state grid, as bits (bit j of row r: g(r, j) >= 0, i.e.
// a[r] >= b[j]; for finite floats a - b >= 0 exactly when a >= b), for a window of kRows
// consecutive rows. The scan and the transition rule, which looks up to two rows away, test
// signs many times per node: this computes each row once, four nodes per SSE2 compare.
class RowSigns {
 public:
  static constexpr int kRows = 8;  // > the 6 rows (i-2 .. i+3) that scanning row i reads
  RowSigns(const float* a, const float* b, int n)
      : a_(a), n_(n), words_((n + 63) / 64), bpad_(std::size_t(words_) * 64, std::numeric_limits<float>::infinity()),
        bits_(std::size_t(kRows) * words_, 0), eq_(std::size_t(kRows) * words_, 0), held_(kRows, -1) {
    std::copy(b, b + n, bpad_.begin());  // padding +inf: a >= inf is false, so no bit is set
  }
  int n() const { return n_; }
  int words() const { return words_; }
  // Makes row r available and returns its words.
  const std::uint64_t* load(int r) {
    const int slot = r % kRows;
    std::uint64_t* out = bits_.data() + std::size_t(slot) * words_;
    if (held_[slot] == r) return out;
    std::uint64_t* eq = eq_.data() + std::size_t(slot) * words_;
    const __m128 va = _mm_set1_ps(a_[r]);
    for (int w = 0; w < words_; ++w) {
      std::uint64_t word = 0, same = 0;
      const float* bw = bpad_.data() + std::size_t(w) * 64;
      for (int k = 0; k < 16; ++k) {
        const __m128 vb = _mm_loadu_ps(bw + 4 * k);
        word |= std::uint64_t(_mm_movemask_ps(_mm_cmpge_ps(va, vb))) << (4 * k);
        same |= std::uint64_t(_mm_movemask_ps(_mm_cmpeq_ps(va, vb))) << (4 * k);
      }
      out[w] = word;
      eq[w] = same;
    }
    held_[slot] = r;
    return out;
  }
  // Bits of g(r, j) == 0 (a[r] == b[j]); row r must be loaded.
  const std::uint64_t* zeros(int r) const { return eq_.data() + std::size_t(r % kRows) * words_; }
  const std::uint64_t* row(int r) const { return bits_.data() + std::size_t(r % kRows) * words_; }
  // Precondition: row r was loaded and not yet evicted.
  bool pos(int r, int j) const {
    return (bits_[std::size_t(r % kRows) * words_ + (j >> 6)] >> (j & 63)) & 1;
  }

 private:
  const float* a_;
  int n_, words_;
  std::vector<float> bpad_;
  std::vector<std::uint64_t> bits_, eq_;
  std::vector<int> held_;
};

// Word-parallel shifts of a row of bits: bit j of the result is bit j-1 (from_left) or j+1
// (from_right) of the row, 0 beyond its ends.
inline std::uint64_t from_left(const std::uint64_t* x, int w) { return (x[w] << 1) | (w > 0 ? x[w - 1] >> 63 : 0); }
inline std::uint64_t from_right(const std::uint64_t* x, int w, int words) {
  return (x[w] >> 1) | (w + 1 < words ? x[w + 1] << 63 : 0);
}

// The transition rule of PairGrid (candidates, zero saddles, transition nodes) for whole rows at
// once, from the row signs: the scan looks the rule up for every corner of every mixed cell, and
// the scalar rule reads some twenty signs per corner. Rows are computed once, in a window.
class TransitionRows {
 public:
  static constexpr int kRows = 6;
  TransitionRows(RowSigns& signs, bool enabled)
      : s_(signs), enabled_(enabled), words_(signs.words()), interior_(std::size_t(words_), 0),
        cand_(std::size_t(kRows) * words_), zero_(std::size_t(kRows) * words_), tr_(std::size_t(kRows) * words_),
        held_cz_(kRows, -1), held_t_(kRows, -1) {
    for (int j = 1; j + 1 < signs.n(); ++j) interior_[j >> 6] |= std::uint64_t(1) << (j & 63);
  }
  // Transition bits of row r; rows r-2 .. r+2 of the signs must be loaded.
  const std::uint64_t* transitions(int r) {
    std::uint64_t* t = tr_.data() + std::size_t(r % kRows) * words_;
    if (held_t_[r % kRows] == r) return t;
    held_t_[r % kRows] = r;
    if (!enabled_) { std::fill(t, t + words_, 0); return t; }
    const std::uint64_t *cu = cand(r - 1), *zu = zero(r - 1), *zd = zero(r + 1);
    const std::uint64_t *c = cand(r), *z = zero(r);
    for (int w = 0; w < words_; ++w) {
      const std::uint64_t zl = from_left(z, w), zr = from_right(z, w, words_), cl = from_left(c, w);
      // A zero saddle (z) or candidate (c) node is not a transition when a zero saddle lies above
      // or to its left, or (unless it is a zero saddle itself) to its right or below, or an
      // ordinary candidate lies above or to its left.
      const std::uint64_t blocked = zu[w] | zl | (~z[w] & (zr | zd[w])) | (~z[w] & ((~zu[w] & cu[w]) | (~zl & cl)));
      t[w] = (z[w] | c[w]) & ~blocked;
    }
    return t;
  }

 private:
  // Candidate and zero-saddle bits of row r (0 outside the grid).
  void compute(int r) {
    const int slot = r % kRows;
    std::uint64_t* c = cand_.data() + std::size_t(slot) * words_;
    std::uint64_t* z = zero_.data() + std::size_t(slot) * words_;
    held_cz_[slot] = r;
    const int n = s_.n();
    const std::uint64_t* x = s_.row(r);
    const bool inner = r > 0 && r + 1 < n;
    const std::uint64_t* up = inner ? s_.row(r - 1) : nullptr;
    const std::uint64_t* down = inner ? s_.row(r + 1) : nullptr;
    const std::uint64_t* eq = s_.zeros(r);
    for (int w = 0; w < words_; ++w) {
      const std::uint64_t l = from_left(x, w), rt = from_right(x, w, words_);
      std::uint64_t cw = (x[w] ^ l) & (x[w] ^ rt) & interior_[w];  // both horizontal neighbours differ
      std::uint64_t zw = 0;
      if (inner) {
        cw |= (x[w] ^ up[w]) & (x[w] ^ down[w]);  // both vertical neighbours differ
        // g = 0 here, the horizontal neighbours on one side (h = the left one's sign), the
        // vertical ones on the other.
        zw = eq[w] & interior_[w] & ~(l ^ rt) & (up[w] ^ l) & (down[w] ^ l);
      }
      c[w] = cw;
      z[w] = zw;
    }
  }
  const std::uint64_t* cand(int r) { return slot_cz(r, cand_); }
  const std::uint64_t* zero(int r) { return slot_cz(r, zero_); }
  const std::uint64_t* slot_cz(int r, const std::vector<std::uint64_t>& v) {
    if (r < 0 || r >= s_.n()) { none_.assign(std::size_t(words_), 0); return none_.data(); }
    if (held_cz_[r % kRows] != r) compute(r);
    return v.data() + std::size_t(r % kRows) * words_;
  }

  RowSigns& s_;
  bool enabled_;
  int words_;
  std::vector<std::uint64_t> interior_, cand_, zero_, tr_, none_;
  std::vector<int> held_cz_, held_t_;
};

// Evaluation of one pair: nodes (i, j) of the n x n state grid.
struct PairGrid {
  const float* a;
  const float* b;
  int n;
  bool self;
  const LineParams& p;
  const RowSigns& signs;  // rows i-2 .. i+3 of the row being scanned are loaded

  float g(int i, int j) const { return a[i] - b[j]; }
  bool pos(int i, int j) const { return signs.pos(i, j); }
  // A transition candidate: both horizontal (or both vertical) neighbours have the other sign.
  bool candidate(int i, int j) const {
    const bool s = pos(i, j);
    if (j > 0 && j + 1 < n && pos(i, j - 1) != s && pos(i, j + 1) != s) return true;
    if (i > 0 && i + 1 < n && pos(i - 1, j) != s && pos(i + 1, j) != s) return true;
    return false;
  }
  // A node exactly on the zero set whose horizontal neighbours lie on one side and vertical ones
  // on the other: the saddle where two lines cross. With the persistence normalization every
  // kept extremum is exactly 0 or 1, so the crossings of a(i) = b(j) sit on such nodes.
  bool zero_saddle(int i, int j) const {
    if (g(i, j) != 0.f || i == 0 || j == 0 || i + 1 >= n || j + 1 >= n) return false;
    const bool h = pos(i, j - 1);
    return pos(i, j + 1) == h && pos(i - 1, j) != h && pos(i + 1, j) != h;
  }
  // A transition node: a candidate with no adjacent transition node. Zero saddles win over
  // their neighbours; of two adjacent ordinary candidates the one earlier in raster order wins.
  // The rule only looks two nodes away, so it is the same whichever blocks are evaluated.
  bool transition(int i, int j) const {
    if (!p.transition_nodes) return false;
    const bool z = zero_saddle(i, j);
    if (!z && !candidate(i, j)) return false;
    const int ni[4] = {i - 1, i, i, i + 1}, nj[4] = {j, j - 1, j + 1, j};
    for (int k = 0; k < 4; ++k) {
      if (ni[k] < 0 || nj[k] < 0 || ni[k] >= n || nj[k] >= n) continue;
      const bool zk = zero_saddle(ni[k], nj[k]);
      if (zk && (!z || k < 2)) return false;
      if (!z && !zk && k < 2 && candidate(ni[k], nj[k])) return false;
    }
    return true;
  }
  std::uint64_t node(int i, int j) const { return std::uint64_t(i) * n + j; }
};

// The crossing of g = 0 on the edge from corner p to corner q (linear interpolation).
End crossing(const PairGrid& G, int pi, int pj, int qi, int qj) {
  const float gp = G.g(pi, pj), gq = G.g(qi, qj);
  const float t = gp / (gp - gq);
  End e;
  e.i = pi + t * (qi - pi);
  e.j = pj + t * (qj - pj);
  const int li = std::min(pi, qi), lj = std::min(pj, qj);
  e.key = (G.node(li, lj) << 2) | (pi == qi ? kEdgeH : kEdgeV);
  return e;
}

// The Marching Squares cases of cell (i, j) (corners c0=(i,j), c1=(i,j+1), c2=(i+1,j+1),
// c3=(i+1,j)), with the extra cases for transition corners: a transition node lies on the
// contour itself, so its edges carry no crossing and a segment ends in the node.
// tr_i and tr_i1: the transition bits of rows i and i + 1 (TransitionRows).
void cell_segments(const PairGrid& G, int i, int j, const std::uint64_t* tr_i, const std::uint64_t* tr_i1,
                   std::vector<Segment>& out) {
  const int ci[4] = {i, i, i + 1, i + 1}, cj[4] = {j, j + 1, j + 1, j};
  bool s[4], tr[4];
  bool any_tr = false;
  for (int k = 0; k < 4; ++k) {
    s[k] = G.pos(ci[k], cj[k]);
    const std::uint64_t* t = ci[k] == i ? tr_i : tr_i1;
    tr[k] = (t[cj[k] >> 6] >> (cj[k] & 63)) & 1;
    any_tr |= tr[k];
  }
  if (!any_tr) {
    const int mask = s[0] | (s[1] << 1) | (s[2] << 2) | (s[3] << 3);
    if (mask == 0 || mask == 15) return;
    auto edge = [&](int k) { return crossing(G, ci[k], cj[k], ci[(k + 1) % 4], cj[(k + 1) % 4]); };
    if ((mask == 5 || mask == 10) && G.p.transition_nodes) {
      // Saddle with transition handling: two lines cross inside the cell. All four crossings
      // meet in the cell centre, where tracing continues each line straight through, instead
      // of the two bounces of plain Marching Squares that turn crossings into islands.
      End c{(std::uint64_t(i) * G.n + j) << 2 | kCellCentre, 0.f, 0.f};
      End e4[4];
      for (int k = 0; k < 4; ++k) {
        e4[k] = edge(k);
        c.i += 0.25f * e4[k].i;
        c.j += 0.25f * e4[k].j;
      }
      for (int k = 0; k < 4; ++k) out.push_back({{e4[k], c}});
      return;
    }
    if (mask == 5 || mask == 10) {
      // Saddle: the sign of the centre decides which corners are joined.
      const float centre = 0.25f * (G.g(ci[0], cj[0]) + G.g(ci[1], cj[1]) + G.g(ci[2], cj[2]) + G.g(ci[3], cj[3]));
      const bool joined02 = (centre >= 0.f) == s[0];
      if (joined02) { out.push_back({{edge(0), edge(1)}}); out.push_back({{edge(2), edge(3)}}); }
      else { out.push_back({{edge(3), edge(0)}}); out.push_back({{edge(1), edge(2)}}); }
      return;
    }
    End found[2];
    int nf = 0;
    for (int k = 0; k < 4; ++k)
      if (s[k] != s[(k + 1) % 4]) found[nf++] = edge(k);
    out.push_back({{found[0], found[1]}});
    return;
  }
  // Transition corners are neutral: crossings only on edges between two ordinary corners.
  End found[4];
  int nf = 0;
  for (int k = 0; k < 4; ++k) {
    const int q = (k + 1) % 4;
    if (!tr[k] && !tr[q] && s[k] != s[q]) found[nf++] = crossing(G, ci[k], cj[k], ci[q], cj[q]);
  }
  int nodes[4], nn = 0;
  for (int k = 0; k < 4; ++k)
    if (tr[k]) nodes[nn++] = k;
  auto node_end = [&](int k) { return End{(G.node(ci[k], cj[k]) << 2) | kNode, float(ci[k]), float(cj[k])}; };
  if (nn == 1) {
    if (nf == 1) out.push_back({{node_end(nodes[0]), found[0]}});
    else if (nf == 2) out.push_back({{found[0], found[1]}});
  } else if (nn == 2) {
    // Two (diagonal) transition corners: the contour runs through both when the two ordinary
    // corners lie on different sides.
    const int o1 = (nodes[0] + 1) % 4, o2 = (nodes[0] + 3) % 4;
    if (s[o1] != s[o2]) out.push_back({{node_end(nodes[0]), node_end(nodes[1])}});
  }
}

// Per block of rows (or columns): the range of each embedding component over its nodes.
struct Bounds {
  std::vector<float> lo, hi;  // [block][m]
};
Bounds block_bounds(const float* v, int n, const LineParams& p, int nblocks) {
  Bounds b;
  b.lo.assign(std::size_t(nblocks) * p.embed_m, std::numeric_limits<float>::max());
  b.hi.assign(std::size_t(nblocks) * p.embed_m, std::numeric_limits<float>::lowest());
  for (int blk = 0; blk < nblocks; ++blk) {
    const int i0 = blk * p.block, i1 = std::min(i0 + p.block, n - 1);
    for (int k = 0; k < p.embed_m; ++k)
      for (int i = i0; i <= i1; ++i) {
        const float x = v[i + k * p.embed_tau];
        b.lo[blk * p.embed_m + k] = std::min(b.lo[blk * p.embed_m + k], x);
        b.hi[blk * p.embed_m + k] = std::max(b.hi[blk * p.embed_m + k], x);
      }
  }
  return b;
}

// A block may hold a line only if g changes sign in it (the value ranges of the first
// component overlap) and its lower bound on d, the largest gap between component ranges, is
// below epsilon.
bool block_may_hold_lines(const Bounds& A, int bi, const Bounds& B, int bj, const LineParams& p) {
  for (int k = 0; k < p.embed_m; ++k) {
    const float alo = A.lo[bi * p.embed_m + k], ahi = A.hi[bi * p.embed_m + k];
    const float blo = B.lo[bj * p.embed_m + k], bhi = B.hi[bj * p.embed_m + k];
    const float gap = std::max(alo - bhi, blo - ahi);
    if (k == 0 && gap > 0) return false;
    if (gap >= p.epsilon) return false;
  }
  return true;
}

bool cell_is_similar(const PairGrid& G, int i, int j) {
  double d = std::numeric_limits<double>::max();
  for (int di = 0; di <= 1; ++di)
    for (int dj = 0; dj <= 1; ++dj) d = std::min(d, state_distance(G.a, G.b, i + di, j + dj, G.p));
  return d < G.p.epsilon;
}

// Joins segment ends into polylines. An edge crossing joins at most two segments; at a
// transition node each arriving arm continues with the arm pointing most nearly the opposite
// way, so crossing lines pass straight through.
// Sorts (key, arm) pairs by key, then arm: a stable LSD radix sort over the key bits in use,
// started from arm order, gives the same order as std::sort on the pairs.
void sort_ends(std::vector<std::pair<std::uint64_t, std::uint32_t>>& ends,
               std::vector<std::pair<std::uint64_t, std::uint32_t>>& tmp) {
  std::uint64_t maxkey = 0;
  for (auto& e : ends) maxkey = std::max(maxkey, e.first);
  constexpr int kBits = 11, kRadix = 1 << kBits;
  tmp.resize(ends.size());
  std::uint32_t count[kRadix];
  for (int shift = 0; shift < 64 && (maxkey >> shift) != 0; shift += kBits) {
    std::fill(count, count + kRadix, 0u);
    for (auto& e : ends) ++count[(e.first >> shift) & (kRadix - 1)];
    std::uint32_t sum = 0;
    for (int r = 0; r < kRadix; ++r) { const std::uint32_t c = count[r]; count[r] = sum; sum += c; }
    for (auto& e : ends) tmp[count[(e.first >> shift) & (kRadix - 1)]++] = e;
    ends.swap(tmp);
  }
}

// The i and j ranges of a polyline's points (at least one point).
void set_bounds(Polyline& line) {
  line.imin = line.imax = line.pts[0][0];
  line.jmin = line.jmax = line.pts[0][1];
  for (auto& q : line.pts) {
    line.imin = std::min(line.imin, q[0]); line.imax = std::max(line.imax, q[0]);
    line.jmin = std::min(line.jmin, q[1]); line.jmax = std::max(line.jmax, q[1]);
  }
}

std::vector<Polyline> trace(const std::vector<Segment>& segs) {
  const std::size_t ns = segs.size();
  thread_local std::vector<std::pair<std::uint64_t, std::uint32_t>> ends, tmp;  // (key, seg*2+end)
  ends.clear();
  ends.reserve(2 * ns);
  for (std::size_t s = 0; s < ns; ++s)
    for (int e = 0; e < 2; ++e) ends.emplace_back(segs[s].e[e].key, std::uint32_t(2 * s + e));
  sort_ends(ends, tmp);
  std::vector<std::int64_t> partner(2 * ns, -1);
  for (std::size_t a = 0; a < ends.size();) {
    std::size_t b = a;
    while (b < ends.size() && ends[b].first == ends[a].first) ++b;
    const std::size_t narms = b - a;
    auto arm_at = [&](std::size_t x) { return ends[a + x].second; };
    if (narms == 2) {
      partner[arm_at(0)] = arm_at(1);
      partner[arm_at(1)] = arm_at(0);
    } else if (narms > 2) {
      // direction of each arm: from the shared point to the segment's other end
      auto dir = [&](std::uint32_t arm) {
        const Segment& s = segs[arm / 2];
        const End &here = s.e[arm % 2], &there = s.e[1 - arm % 2];
        double di = there.i - here.i, dj = there.j - here.j, len = std::hypot(di, dj);
        return std::array<double, 2>{di / (len + 1e-30), dj / (len + 1e-30)};
      };
      std::vector<char> used(narms, 0);
      for (int round = 0; round < 2; ++round) {
        double best = 2;
        int bx = -1, by = -1;
        for (std::size_t x = 0; x < narms; ++x)
          for (std::size_t y = x + 1; y < narms; ++y) {
            if (used[x] || used[y]) continue;
            auto u = dir(arm_at(x)), v = dir(arm_at(y));
            const double dot = u[0] * v[0] + u[1] * v[1];
            if (dot < best) { best = dot; bx = int(x); by = int(y); }
          }
        if (bx < 0) break;
        used[bx] = used[by] = 1;
        partner[arm_at(bx)] = arm_at(by);
        partner[arm_at(by)] = arm_at(bx);
      }
    }
    a = b;
  }
  std::vector<char> visited(ns, 0);
  std::vector<Polyline> out;
  auto walk = [&](std::uint32_t start_arm) {
    Polyline line;
    std::uint32_t arm = start_arm;
    const End& first = segs[arm / 2].e[arm % 2];
    line.pts.push_back({first.i, first.j});
    while (true) {
      const std::size_t s = arm / 2;
      if (visited[s]) break;
      visited[s] = 1;
      const End& other = segs[s].e[1 - arm % 2];
      line.pts.push_back({other.i, other.j});
      const std::int64_t next = partner[2 * s + (1 - arm % 2)];
      if (next < 0) break;
      arm = std::uint32_t(next);
    }
    set_bounds(line);
    out.push_back(std::move(line));
  };
  for (std::size_t s = 0; s < ns; ++s)  // open lines first, from their free ends
    for (int e = 0; e < 2; ++e)
      if (!visited[s] && partner[2 * s + e] < 0) walk(std::uint32_t(2 * s + e));
  for (std::size_t s = 0; s < ns; ++s)  // then closed loops
    if (!visited[s]) walk(std::uint32_t(2 * s));
  return out;
}

// Splits polylines where they turn sharply (more than 60 degrees between the directions over
// three segments before and after a point): a contour of g that leaves an oscillation into a
// constant stretch turns into a horizontal or vertical run, which is a different process and
// must not bend the slope of the similarity line it is attached to.
std::vector<Polyline> split_at_corners(std::vector<Polyline> lines) {
  constexpr int kWin = 3;
  const double cos_limit = std::cos(60.0 * M_PI / 180.0);
  std::vector<Polyline> out;
  auto finish = [&](Polyline& l) {
    if (l.pts.size() < 2) return;
    set_bounds(l);
    out.push_back(std::move(l));
  };
  for (auto& line : lines) {
    const auto& p = line.pts;
    Polyline cur;
    std::size_t start = 0;
    bool split = false;
    for (std::size_t q = kWin; q + kWin < p.size(); ++q) {
      if (q - start < std::size_t(kWin)) continue;
      const double ai = p[q][0] - p[q - kWin][0], aj = p[q][1] - p[q - kWin][1];
      const double bi = p[q + kWin][0] - p[q][0], bj = p[q + kWin][1] - p[q][1];
      const double dot = ai * bi + aj * bj;
      if (dot > 0) {
        // Fast accept, far from the limit (sqrt and hypot agree to a few ulp): no corner here.
        const double ra = std::sqrt(ai * ai + aj * aj), rb = std::sqrt(bi * bi + bj * bj);
        if (ra > 0 && rb > 0 && dot > (cos_limit + 1e-9) * (ra * rb)) continue;
      }
      const double na = std::hypot(ai, aj), nb = std::hypot(bi, bj);
      if (na == 0 || nb == 0 || (ai * bi + aj * bj) / (na * nb) >= cos_limit || q - start < std::size_t(kWin)) continue;
      cur.pts.assign(p.begin() + start, p.begin() + q + 1);
      finish(cur);
      cur = Polyline();
      start = q;
      split = true;
    }
    if (!split) {  // unchanged (its bounds are already those finish() would compute)
      if (p.size() >= 2) out.push_back(std::move(line));
      continue;
    }
    cur.pts.assign(p.begin() + start, p.end());
    finish(cur);
  }
  return out;
}

// The RQA filters. A contour of g that runs along a diagonal line and then into a stretch where
// one signal is (nearly) constant turns gradually into a vertical or horizontal run: the same
// contour, but a different process (a laminar state, not a recurrence), and the smoothing makes
// the turn too soft for split_at_corners. So each line is cut into the maximal runs whose local
// slope (over kWin points either side) lies in the accepted range, and a run is kept when it
// passes the filters as a whole.
std::vector<Polyline> apply_filters(std::vector<Polyline> lines, const LineParams& p) {
  constexpr int kWin = 3;
  std::vector<Polyline> out;
  auto keep = [&](const std::vector<std::array<float, 2>>& pts, std::size_t a, std::size_t b) {
    Polyline piece;
    piece.pts.assign(pts.begin() + a, pts.begin() + b + 1);
    set_bounds(piece);
    if (passes_filters(piece, p)) out.push_back(std::move(piece));
  };
  for (auto& line : lines) {
    if (line.duration() < p.min_length) continue;  // no piece of it can be long enough
    const auto& pts = line.pts;
    const std::size_t n = pts.size();
    auto local_ok = [&](std::size_t k) {  // segment k = (pts[k], pts[k+1])
      const std::size_t a = k >= std::size_t(kWin) ? k - kWin : 0, b = std::min(n - 1, k + 1 + kWin);
      const double di = pts[b][0] - pts[a][0], dj = pts[b][1] - pts[a][1];
      if (dj == 0) return false;
      const double s = di / dj;
      return s >= p.slope_min && s <= p.slope_max;
    };
    std::size_t start = 0;
    bool in_run = false;
    for (std::size_t k = 0; k + 1 < n; ++k) {
      const bool ok = local_ok(k);
      if (ok && !in_run) { start = k; in_run = true; }
      if (!ok && in_run) { keep(pts, start, k); in_run = false; }
    }
    if (in_run) keep(pts, start, n - 1);
  }
  return out;
}

}  // namespace

std::vector<Polyline> similarity_lines(const float* a, const float* b, int T, bool self, const LineParams& p,
                                       bool filter, PairStats* stats) {
  const int n = state_count(T, p);
  if (self) b = a;
  if (n < 2) return {};
  RowSigns signs(a, b, n);
  TransitionRows transitions(signs, p.transition_nodes);
  PairGrid G{a, b, n, self, p, signs};
  const int nb = (n - 1 + p.block - 1) / p.block;  // blocks of cells
  Bounds A = block_bounds(a, n, p, nb), B = self ? A : block_bounds(b, n, p, nb);
  const int words = signs.words();
  std::vector<std::uint64_t> allow(words);
  std::vector<Segment> segs;
  std::uint64_t computed = 0;
  for (int bi = 0; bi < nb; ++bi) {
    // The cells of this block row that lie in blocks which may hold lines, as bits.
    std::fill(allow.begin(), allow.end(), 0);
    bool any = false;
    for (int bj = 0; bj < (self ? bi + 1 : nb); ++bj) {
      if (!block_may_hold_lines(A, bi, B, bj, p)) continue;
      const int j0 = bj * p.block, j1 = std::min(j0 + p.block, n - 1);
      for (int j = j0; j < j1; ++j) allow[j >> 6] |= std::uint64_t(1) << (j & 63);
      any = true;
    }
    if (!any) continue;
    const int i0 = bi * p.block, i1 = std::min(i0 + p.block, n - 1);
    // A cell whose four corners have one sign yields no segment (with or without transition
    // corners), so only the cells where the sign of g changes are looked at, found by bit
    // operations on the row signs; cells are visited in raster order within the block row.
    for (int i = i0; i < i1; ++i) {
      const int jlim = self ? i - 1 - p.theiler : n - 1;  // cells j < jlim count
      if (jlim <= 0) continue;
      for (int r = std::max(0, i - 2); r <= std::min(n - 1, i + 3); ++r) signs.load(r);
      const std::uint64_t* r0 = signs.load(i);
      const std::uint64_t* r1 = signs.load(i + 1);
      const std::uint64_t* t0 = transitions.transitions(i);
      const std::uint64_t* t1 = transitions.transitions(i + 1);
      for (int w = 0; w <= (jlim - 1) >> 6; ++w) {
        std::uint64_t cells = allow[w];
        if (((jlim - 1) >> 6) == w && (jlim & 63)) cells &= (std::uint64_t(1) << (jlim & 63)) - 1;
        if (!cells) continue;
        computed += std::uint64_t(__builtin_popcountll(cells));
        // bit j of n0/n1: the sign at node j + 1
        const std::uint64_t n0 = (r0[w] >> 1) | (w + 1 < words ? r0[w + 1] << 63 : 0);
        const std::uint64_t n1 = (r1[w] >> 1) | (w + 1 < words ? r1[w + 1] << 63 : 0);
        const std::uint64_t allp = r0[w] & n0 & r1[w] & n1, alln = ~(r0[w] | n0 | r1[w] | n1);
        std::uint64_t mixed = ~(allp | alln) & cells;
        while (mixed) {
          const int j = w * 64 + __builtin_ctzll(mixed);
          mixed &= mixed - 1;
          const std::size_t before = segs.size();
          cell_segments(G, i, j, t0, t1, segs);
          if (segs.size() != before && !cell_is_similar(G, i, j)) segs.resize(before);
        }
      }
    }
  }
  std::vector<Polyline> lines = split_at_corners(trace(segs));
  if (stats) {
    const std::uint64_t m = std::uint64_t(n - 1);
    stats->cells_total += self ? (m > std::uint64_t(p.theiler + 1) ? (m - p.theiler - 1) * (m - p.theiler) / 2 : 0) : m * m;
    stats->cells_computed += computed;
    stats->lines_traced += lines.size();
  }
  if (filter) lines = apply_filters(std::move(lines), p);
  return lines;
}

int transition_rule_mismatches(const float* a, const float* b, int T, const LineParams& p) {
  const int n = state_count(T, p);
  if (n < 2) return 0;
  RowSigns signs(a, b, n);
  TransitionRows rows(signs, p.transition_nodes);
  PairGrid G{a, b, n, false, p, signs};
  int bad = 0;
  for (int i = 0; i < n; ++i) {
    for (int r = std::max(0, i - 2); r <= std::min(n - 1, i + 2); ++r) signs.load(r);
    const std::uint64_t* t = rows.transitions(i);
    for (int j = 0; j < n; ++j) bad += G.transition(i, j) != bool((t[j >> 6] >> (j & 63)) & 1);
  }
  return bad;
}

}  // namespace hpv::simmat
