// Quality metrics of a site distribution (README "lccvd metrics"; ours where the thesis leaves
// them open):
//   alpha    normalized radius (Lagae & Dutre 2008): d_min / d_hex, d_min the smallest distance
//            between two sites (toroidal on periodic axes), d_hex = sqrt(2A / (sqrt3 S)) the
//            spacing of S sites in a hexagonal packing of the area A. 3-D (ours): d_fcc =
//            (sqrt2 V / S)^(1/3), the spacing of the face-centred cubic packing. A (V) is the box
//            if known, else the bounding box of the points.
//   delta_c  capacity error: the mean over sites of |V_i - m| / m, V_i the number of points whose
//            nearest site is i, m = N / S (how far the Voronoi cells are from the capacity).
//   q        coverage quality: the points are cut into S cells of (as nearly as possible) equal
//            count by a median-split k-d tree (longest extent first); q = 1 - 1/2 sum_cells
//            |points_c / N - sites_c / S|. Random sampling gives about 1 - 1/e = 0.632, a
//            perfect representation 1.
//   energy   sum over points of the squared distance to the nearest site (Voronoi energy).
#pragma once
#include <nlohmann/json.hpp>
#include <vector>

#include "lccvd/particles.h"

namespace hpv::lccvd {

struct Metrics {
  double alpha = 0, d_min = 0, d_ref = 0, delta_c = 0, q = 0, energy = 0, area = 0;
  nlohmann::json to_json() const;
};

// sites: S * dim; points: one frame of p (N * dim).
double normalized_radius(const std::vector<double>& sites, int dim, const Box& box, const std::vector<float>& points,
                         double* d_min = nullptr, double* d_ref = nullptr, double* area = nullptr);
double capacity_error(const std::vector<double>& sites, int dim, const Box& box, const std::vector<float>& points,
                      double* energy = nullptr);
double coverage_quality(const std::vector<double>& sites, int dim, const std::vector<float>& points);
Metrics compute_metrics(const std::vector<double>& sites, int dim, const Box& box, const std::vector<float>& points);

// Random sampling's sites: S distinct points of the frame (the thesis's comparison), seeded.
std::vector<double> random_sample_sites(const std::vector<float>& points, int dim, std::size_t S, std::uint64_t seed);

// Histogram of capacities: counts per value from min to max.
nlohmann::json capacity_histogram(const std::vector<std::uint32_t>& capacity);

}  // namespace hpv::lccvd
