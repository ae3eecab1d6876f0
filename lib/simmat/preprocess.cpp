#include "simmat/preprocess.h"

#include <algorithm>
#include <cmath>
#include <queue>
#include <tuple>

namespace hpv::simmat {

std::vector<double> triangular_smooth(const float* s, int T, int width) {
  std::vector<double> out(T);
  const int k = std::max(0, (width - 1) / 2);
  for (int t = 0; t < T; ++t) {
    double sum = 0, wsum = 0;
    for (int d = -k; d <= k; ++d) {
      const int u = t + d;
      if (u < 0 || u >= T) continue;
      const double w = k + 1 - std::abs(d);
      sum += w * s[u];
      wsum += w;
    }
    out[t] = sum / wsum;
  }
  return out;
}

namespace {

// Turning points of s: the endpoints and every strict local extremum after plateaus are
// collapsed to their first sample. Between two of them s is monotonic, so they alternate.
std::vector<int> turning_points(const std::vector<double>& s) {
  std::vector<int> out{0};
  int dir = 0;  // +1 rising, -1 falling since the last turning point
  for (int t = 1; t < int(s.size()); ++t) {
    const int d = s[t] > s[t - 1] ? 1 : s[t] < s[t - 1] ? -1 : 0;
    if (d == 0) continue;
    if (dir != 0 && d != dir) {
      // the extremum is the first sample of the plateau that ends at t-1
      int u = t - 1;
      while (u > 0 && s[u - 1] == s[u]) --u;
      out.push_back(u);
    }
    dir = d;
  }
  if (out.back() != int(s.size()) - 1) out.push_back(int(s.size()) - 1);
  return out;
}

}  // namespace

std::vector<int> persistent_extrema(const std::vector<double>& s, double fraction) {
  std::vector<int> pts = turning_points(s);
  const int n = int(pts.size());
  const auto [lo, hi] = std::minmax_element(s.begin(), s.end());
  const double threshold = fraction * (*hi - *lo);
  std::vector<int> prev(n), next(n);
  std::vector<char> alive(n, 1);
  for (int k = 0; k < n; ++k) { prev[k] = k - 1; next[k] = k + 1 < n ? k + 1 : -1; }
  // Min-heap of adjacent pairs by value difference, ties by position: deterministic.
  using Entry = std::tuple<double, int, int>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> heap;
  auto push = [&](int a) {
    if (a >= 0 && next[a] >= 0) heap.emplace(std::abs(s[pts[a]] - s[pts[next[a]]]), a, next[a]);
  };
  for (int k = 0; k + 1 < n; ++k) push(k);
  int count = n;
  while (!heap.empty() && count > 2) {
    auto [diff, a, b] = heap.top();
    heap.pop();
    if (!alive[a] || !alive[b] || next[a] != b) continue;  // stale entry
    if (diff >= threshold) break;
    if (prev[a] < 0 || next[b] < 0) {
      // A pair with an endpoint: the endpoint is no true extremum; drop it alone, which keeps
      // the sequence alternating.
      const int e = prev[a] < 0 ? a : b;
      alive[e] = 0;
      --count;
      if (prev[e] >= 0) next[prev[e]] = -1;
      if (next[e] >= 0) prev[next[e]] = -1;
      continue;
    }
    // The smallest interior difference is a persistence pair: cancel both.
    const int p = prev[a], q = next[b];
    alive[a] = alive[b] = 0;
    count -= 2;
    next[p] = q;
    prev[q] = p;
    push(p);
  }
  std::vector<int> kept;
  for (int k = 0; k < n; ++k)
    if (alive[k]) kept.push_back(pts[k]);
  return kept;
}

namespace {

// Linear interpolation through (idx[k], s[idx[k]]), constant beyond the first and last.
double envelope(const std::vector<int>& idx, const std::vector<double>& s, int t, std::size_t& cursor) {
  if (idx.size() == 1 || t <= idx.front()) return s[idx.front()];
  if (t >= idx.back()) return s[idx.back()];
  while (idx[cursor + 1] < t) ++cursor;
  const int a = idx[cursor], b = idx[cursor + 1];
  const double w = double(t - a) / double(b - a);
  return s[a] + w * (s[b] - s[a]);
}

}  // namespace

bool normalize_persistence(const std::vector<double>& s, double fraction, float* out) {
  const int T = int(s.size());
  const auto [lo, hi] = std::minmax_element(s.begin(), s.end());
  const double magnitude = std::max({1e-30, std::abs(*lo), std::abs(*hi)});
  if (!(*hi - *lo > 1e-9 * magnitude)) {
    std::fill(out, out + T, 0.f);
    return false;
  }
  std::vector<int> kept = persistent_extrema(s, fraction);
  // Split the alternating sequence into minima and maxima by comparing neighbours.
  std::vector<int> mins, maxs;
  for (std::size_t k = 0; k < kept.size(); ++k) {
    const double v = s[kept[k]];
    const double nb = s[kept[k + 1 < kept.size() ? k + 1 : k - 1]];
    (v < nb ? mins : maxs).push_back(kept[k]);
  }
  // The end samples are no true extrema: they anchor an envelope only when the signal has no
  // interior extremum of that kind (else the envelope would cut through the first oscillation).
  auto interior = [&](std::vector<int>& v) {
    std::vector<int> in;
    for (int t : v)
      if (t != 0 && t != T - 1) in.push_back(t);
    if (!in.empty()) v.swap(in);
  };
  interior(mins);
  interior(maxs);
  std::size_t cl = 0, cu = 0;
  for (int t = 0; t < T; ++t) {
    const double l = envelope(mins, s, t, cl), u = envelope(maxs, s, t, cu);
    const double span = u - l;
    double v = span > 1e-12 * magnitude ? (s[t] - l) / span : 0.5;
    out[t] = float(std::clamp(v, 0.0, 1.0));
  }
  return true;
}

}  // namespace hpv::simmat
