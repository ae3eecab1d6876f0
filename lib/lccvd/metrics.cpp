#include "lccvd/metrics.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "core/error.h"
#include "lccvd/site_grid.h"

namespace hpv::lccvd {

namespace {

template <int D>
std::vector<std::array<double, D>> as_positions(const std::vector<double>& s) {
  std::vector<std::array<double, D>> out(s.size() / D);
  for (std::size_t i = 0; i < out.size(); ++i)
    for (int a = 0; a < D; ++a) out[i][a] = s[i * D + a];
  return out;
}

Geometry geometry_for(const Box& box, int dim) {
  Particles p;
  p.dim = dim;
  p.box = box;
  return Geometry::from(p);
}

// Domain size (area / volume): the box, else the points' bounding box.
double domain_measure(const Box& box, int dim, const std::vector<float>& points) {
  double m = 1;
  for (int a = 0; a < dim; ++a) {
    if (box.known) { m *= box.hi[a] - box.lo[a]; continue; }
    double lo = INFINITY, hi = -INFINITY;
    for (std::size_t k = a; k < points.size(); k += dim) { lo = std::min<double>(lo, points[k]); hi = std::max<double>(hi, points[k]); }
    m *= std::max(hi - lo, 0.0);
  }
  return m;
}

template <int D>
double min_distance(const std::vector<double>& sites, const Geometry& geo) {
  const auto pos = as_positions<D>(sites);
  if (pos.size() < 2) return 0;
  SiteGrid<D> grid(geo, pos);
  double best = INFINITY;
  for (std::uint32_t i = 0; i < pos.size(); ++i) best = std::min(best, grid.nearest(pos[i].data(), i).second);
  return std::sqrt(best);
}

template <int D>
double capacity_error_d(const std::vector<double>& sites, const Geometry& geo, const std::vector<float>& points, double* energy) {
  const auto pos = as_positions<D>(sites);
  SiteGrid<D> grid(geo, pos);
  const std::size_t N = points.size() / D, S = pos.size();
  std::vector<std::uint32_t> owner(N);
  std::vector<double> e(N);
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t k = 0; k < std::ptrdiff_t(N); ++k) {
    double q[D];
    for (int a = 0; a < D; ++a) q[a] = points[std::size_t(k) * D + a];
    const auto r = grid.nearest(q);
    owner[k] = r.first;
    e[k] = r.second;
  }
  std::vector<std::size_t> count(S, 0);
  double en = 0;
  for (std::size_t k = 0; k < N; ++k) { ++count[owner[k]]; en += e[k]; }
  if (energy) *energy = en;
  const double m = double(N) / double(S);
  double err = 0;
  for (std::size_t c : count) err += std::fabs(double(c) - m) / m;
  return err / double(S);
}

// Recursive median split of points idx[b,e) into `cells` cells; sites sid[sb,se) follow the
// same planes. Adds |points_c/N - sites_c/S| of every leaf.
double coverage_split(const std::vector<float>& pts, const std::vector<double>& sites, int dim, std::vector<std::uint32_t>& idx,
                      std::size_t b, std::size_t e, std::vector<std::uint32_t>& sid, std::size_t sb, std::size_t se,
                      std::size_t cells, double N, double S) {
  if (cells <= 1 || e - b <= 1) return std::fabs(double(e - b) / N - double(se - sb) / S) + (cells > 1 ? double(cells - 1) * 0.0 : 0.0);
  int axis = 0;
  double best = -1;
  for (int a = 0; a < dim; ++a) {
    double lo = INFINITY, hi = -INFINITY;
    for (std::size_t k = b; k < e; ++k) { lo = std::min<double>(lo, pts[std::size_t(idx[k]) * dim + a]); hi = std::max<double>(hi, pts[std::size_t(idx[k]) * dim + a]); }
    if (hi - lo > best) { best = hi - lo; axis = a; }
  }
  const std::size_t left_cells = cells / 2;
  const std::size_t mid = b + std::size_t(std::llround(double(e - b) * double(left_cells) / double(cells)));
  auto key = [&](std::uint32_t i) { return pts[std::size_t(i) * dim + axis]; };
  std::nth_element(idx.begin() + b, idx.begin() + mid, idx.begin() + e,
                   [&](std::uint32_t x, std::uint32_t y) { return key(x) < key(y) || (key(x) == key(y) && x < y); });
  const double split = mid < e ? double(key(idx[mid])) : INFINITY;
  const auto smid = std::partition(sid.begin() + sb, sid.begin() + se, [&](std::uint32_t s) { return sites[std::size_t(s) * dim + axis] < split; }) - sid.begin();
  return coverage_split(pts, sites, dim, idx, b, mid, sid, sb, std::size_t(smid), left_cells, N, S) +
         coverage_split(pts, sites, dim, idx, mid, e, sid, std::size_t(smid), se, cells - left_cells, N, S);
}

}  // namespace

double normalized_radius(const std::vector<double>& sites, int dim, const Box& box, const std::vector<float>& points,
                         double* d_min, double* d_ref, double* area) {
  const Geometry geo = geometry_for(box, dim);
  const double S = double(sites.size() / dim);
  const double A = domain_measure(box, dim, points);
  const double dm = dim == 2 ? min_distance<2>(sites, geo) : min_distance<3>(sites, geo);
  const double ref = dim == 2 ? std::sqrt(2 * A / (std::sqrt(3.0) * S)) : std::cbrt(std::sqrt(2.0) * A / S);
  if (d_min) *d_min = dm;
  if (d_ref) *d_ref = ref;
  if (area) *area = A;
  return ref > 0 ? dm / ref : 0;
}

double capacity_error(const std::vector<double>& sites, int dim, const Box& box, const std::vector<float>& points, double* energy) {
  const Geometry geo = geometry_for(box, dim);
  return dim == 2 ? capacity_error_d<2>(sites, geo, points, energy) : capacity_error_d<3>(sites, geo, points, energy);
}

double coverage_quality(const std::vector<double>& sites, int dim, const std::vector<float>& points) {
  const std::size_t N = points.size() / dim, S = sites.size() / dim;
  std::vector<std::uint32_t> idx(N), sid(S);
  std::iota(idx.begin(), idx.end(), 0u);
  std::iota(sid.begin(), sid.end(), 0u);
  return 1.0 - 0.5 * coverage_split(points, sites, dim, idx, 0, N, sid, 0, S, S, double(N), double(S));
}

Metrics compute_metrics(const std::vector<double>& sites, int dim, const Box& box, const std::vector<float>& points) {
  Metrics m;
  m.alpha = normalized_radius(sites, dim, box, points, &m.d_min, &m.d_ref, &m.area);
  m.delta_c = capacity_error(sites, dim, box, points, &m.energy);
  m.q = coverage_quality(sites, dim, points);
  return m;
}

nlohmann::json Metrics::to_json() const {
  return {{"alpha", alpha}, {"d_min", d_min}, {"d_ref", d_ref}, {"area", area},
          {"delta_c", delta_c}, {"q", q}, {"energy", energy}};
}

std::vector<double> random_sample_sites(const std::vector<float>& points, int dim, std::size_t S, std::uint64_t seed) {
  const std::size_t N = points.size() / dim;
  require(S >= 1 && S <= N, "random sampling", "needs 1 <= S <= N");
  std::vector<std::uint32_t> idx(N);
  std::iota(idx.begin(), idx.end(), 0u);
  std::mt19937_64 rng(seed);
  for (std::size_t k = 0; k < S; ++k) std::swap(idx[k], idx[std::uniform_int_distribution<std::size_t>(k, N - 1)(rng)]);
  std::vector<double> s(S * dim);
  for (std::size_t k = 0; k < S; ++k)
    for (int a = 0; a < dim; ++a) s[k * dim + a] = points[std::size_t(idx[k]) * dim + a];
  return s;
}

nlohmann::json capacity_histogram(const std::vector<std::uint32_t>& capacity) {
  if (capacity.empty()) return nlohmann::json::object();
  const auto [lo, hi] = std::minmax_element(capacity.begin(), capacity.end());
  std::vector<std::size_t> counts(*hi - *lo + 1, 0);
  for (auto c : capacity) ++counts[c - *lo];
  return {{"min", *lo}, {"max", *hi}, {"counts", counts}};
}

}  // namespace hpv::lccvd
