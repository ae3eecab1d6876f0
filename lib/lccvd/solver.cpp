// Frame driver: capacities, (A) or carry-over, (B), (C) rounds with an exchange after each,
// and the per-frame result (sites, capacities, assignment, statistics).
#include <omp.h>

#include <chrono>
#include <cmath>
#include <variant>

#include "core/error.h"
#include "lccvd/diagram.h"
#include "lccvd/exchange_slots.h"
#include "lccvd/trace.h"

namespace hpv::lccvd {

Capacity capacity_for(std::size_t n, const Params& p) {
  Capacity c;
  require(n > 0, "lccvd", "no points");
  c.sites = std::uint32_t(std::max<std::size_t>(1, n / p.points_per_site));
  const double m = double(n) / double(c.sites);
  if (p.mode == Mode::kKmeans) {
    c.cmin = 1;
    c.cmax = std::uint32_t(n);
    return c;
  }
  // floor/ceil keep S*c_min <= N <= S*c_max when m is not an integer; the small epsilon keeps
  // m(1 -/+ L) that is an integer up to rounding (e.g. 1024 * 0.8) from slipping by one.
  c.cmin = std::uint32_t(std::max(1.0, std::floor(m * (1 - p.looseness) + 1e-9)));
  c.cmax = std::uint32_t(std::max(1.0, std::ceil(m * (1 + p.looseness) - 1e-9)));
  c.cmin = std::min<std::uint32_t>(c.cmin, std::uint32_t(std::floor(m)));
  c.cmax = std::max<std::uint32_t>(c.cmax, std::uint32_t(std::ceil(m)));
  return c;
}

void validate_params(const Params& p) {
  require(p.points_per_site >= 1, "--points-per-site", "must be >= 1");
  require(std::isfinite(p.looseness) && p.looseness >= 0 && p.looseness <= 1000, "--looseness", "must be in [0, 1000]");
  require(p.relax_z > 0 && p.relax_z < 1, "--relax-z", "must be in (0, 1)");
  require(p.relax_rounds >= 1 && p.relax_rounds <= 100, "--relax-rounds", "must be in [1, 100]");
  require(p.group_size >= 2 && p.group_size <= 4096, "--group-size", "must be in [2, 4096]");
  require(p.max_iterations >= 0, "--max-iterations", "must be >= 0");
  require(p.time_limit >= 0 && std::isfinite(p.time_limit), "--time-limit", "must be >= 0 seconds");
  require(p.tolerance >= 0 && p.tolerance < 1, "--tolerance", "must be in [0, 1)");
  require(p.threads >= 0 && p.threads <= 4096, "--threads", "must be in [1, 4096]");
}

nlohmann::json params_json(const Params& p) {
  return {{"points_per_site", p.points_per_site}, {"looseness", p.looseness},
          {"mode", p.mode == Mode::kKmeans ? "kmeans" : "lccvd"},
          {"init", p.init == Init::kBalzer ? "balzer" : "thesis"},
          {"device", p.device == Device::kCuda ? "cuda" : p.device == Device::kHostSlots ? "host-slots" : "cpu"},
          {"relax", p.relax},
          {"relax_z", p.relax_z}, {"relax_rounds", p.relax_rounds}, {"seed", p.seed},
          {"group_size", p.group_size}, {"max_iterations", p.max_iterations},
          {"time_limit", p.time_limit}, {"tolerance", p.tolerance}};
}

nlohmann::json StepStats::to_json() const {
  return {{"iterations", iterations}, {"exchanged", exchanged}, {"pairs_checked", pairs_checked},
          {"pairs_pruned", pairs_pruned}, {"pairs_stable", pairs_stable}, {"relax_rounds", relax_rounds},
          {"bad_sites", bad_sites}, {"stop_reason", stop_reason}, {"energy_initial", energy_initial},
          {"energy", energy}, {"device_bytes", device_bytes}, {"lockstep_steps", lockstep_steps},
          {"plans_reused", plans_reused},
          {"seconds",
           {{"init", seconds_init}, {"exchange", seconds_exchange}, {"exchange_store", seconds_store},
            {"exchange_plan", seconds_plan}, {"exchange_kernel", seconds_kernel},
            {"relax", seconds_relax}}}};
}

struct Solver::Impl {
  const Particles& particles;
  Params params;
  Geometry geo;
  Capacity cap;
  std::variant<Diagram<2>, Diagram<3>> diagram;
  bool started = false;

  Impl(const Particles& p, const Params& prm) : particles(p), params(prm), geo(Geometry::from(p)) {
    cap = capacity_for(p.count(0), prm);
    if (p.dim == 2) diagram = Diagram<2>{};
    else diagram = Diagram<3>{};
  }

  template <int D>
  void run_exchange(Diagram<D>& g, StepStats* st) {
    if (params.device == Device::kCuda) {
      exchange_gpu(g, params, st);
    } else if (params.device == Device::kHostSlots) {
      auto store = make_host_slot_store<D>(std::uint32_t(g.sites()), g.cmax, g.cmin, g.cmax, g.geo);
      exchange_slots(g, params, st, *store);
    } else {
      exchange(g, params, st);
    }
  }

  template <int D>
  StepResult run(Diagram<D>& g, std::size_t frame) {
    using Clock = std::chrono::steady_clock;
    auto secs = [](Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); };
    const Frame& f = particles.frames.at(frame);
    const std::size_t n = f.pos.size() / D;
    StepResult r;
    auto t0 = Clock::now();
    if (!started) {
      g.geo = geo;
      g.cmin = cap.cmin;
      g.cmax = cap.cmax;
      g.resize(cap.sites);
      if (params.init == Init::kBalzer) initialize_balzer(g, f.pos.data(), n, params.seed);
      else initialize(g, f.pos.data(), n, params.seed);
      started = true;
    } else {
      carry_over(g, f.pos.data(), n);
    }
    r.stats.energy_initial = refresh_sites(g);
    r.stats.seconds_init = secs(t0);
    t0 = Clock::now();
    run_exchange(g, &r.stats);
    r.stats.seconds_exchange = secs(t0);
    if (params.relax) {
      for (int round = 0; round < params.relax_rounds; ++round) {
        auto t1 = Clock::now();
        const std::uint32_t bad = relax_round(g, params.relax_z);
        r.stats.seconds_relax += secs(t1);
        ++r.stats.relax_rounds;
        r.stats.bad_sites += bad;
        if (bad == 0) break;
        r.stats.energy_history.push_back(refresh_sites(g));  // the relaxation may raise the energy
        t1 = Clock::now();
        run_exchange(g, &r.stats);
        r.stats.seconds_exchange += secs(t1);
      }
    }
    r.stats.energy = refresh_sites(g);
    PhaseTrace phase("result");
    const std::ptrdiff_t S = std::ptrdiff_t(g.sites());
    r.sites.resize(std::size_t(S) * D);
    r.capacity.resize(std::size_t(S));
    r.assignment.assign(n, 0);
    // Every point is in exactly one site: the sites write disjoint entries of the assignment.
#pragma omp parallel for schedule(static)
    for (std::ptrdiff_t s = 0; s < S; ++s) {
      for (int a = 0; a < D; ++a) r.sites[std::size_t(s) * D + a] = geo.wrap(a, g.site[s][a]);
      r.capacity[s] = std::uint32_t(g.pts[s].size());
      for (const auto& x : g.pts[s]) r.assignment[x.id] = std::uint32_t(s);
    }
    return r;
  }
};

Solver::Solver(const Particles& particles, const Params& params) : impl_(new Impl(particles, params)) {
  validate_params(params);
  if (params.threads > 0) omp_set_num_threads(params.threads);
}

Solver::~Solver() = default;

Capacity Solver::capacity() const { return impl_->cap; }

StepResult Solver::step(std::size_t frame) {
  const std::size_t n = impl_->particles.count(frame);
  require(n == impl_->particles.count(0), "lccvd", "every frame must hold the same particles");
  return std::visit([&](auto& g) { return impl_->run(g, frame); }, impl_->diagram);
}

}  // namespace hpv::lccvd
