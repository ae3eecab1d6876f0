// Embedded particle generators, addressed as synthetic:NAME?key=value&... (the volume data sets'
// spec syntax and parser, synthetic::parse_query). Random numbers come from SplitMix64 at a
// counter (synthetic::splitmix64_at), so every data set is a pure function of its keys and the
// result does not depend on the thread count.
//   balzer-constant n seed periodic grid  constant density on [-1,1]^2 (Balzer et al. 2009); grid=1:
//                                    the cell centres of a regular rows x cols grid instead of
//                                    uniform random points, as Balzer et al.'s published code does
//                                    for constant density (n = rows * cols, cols <= 2 rows; seed unused)
//   balzer-rho      n seed periodic  rho = exp(-20x^2-20y^2) + 0.2 sin^2(pi x) sin^2(pi y) on [-1,1]^2,
//                                    by rejection sampling
//   abc             n seed frames t0 dt radius  ABC flow (A=sqrt3, B=sqrt2, C=1) particles: seeded in a
//                                    ball about the centre of the periodic box [0,2pi)^3, advected with
//                                    RK4 for |t0| (the thesis's T = -8 integrates backwards), then dt
//                                    per frame; the flow is volume preserving, so the structure comes
//                                    from the compact seeding being stretched into filaments
//   argon           n seed frames clusters  dense Gaussian clusters (90% of the atoms) in a sparse gas,
//                                    periodic unit box, clusters drift and atoms jitter per frame
//   droplets        n seed frames speed  two liquid droplets (95%) in vapour approaching along x and
//                                    splashing sideways after contact, periodic unit box
#include <cmath>
#include <functional>

#include "core/error.h"
#include "lccvd/particles.h"
#include "synthetic/synthetic.h"

namespace hpv::lccvd {

namespace {

using synthetic::Args;
using synthetic::Key;
constexpr double kPi = 3.14159265358979323846;

// Uniform in [0, 1) from stream `stream` of `seed` at counter `k` (53 random bits).
double uniform(std::uint64_t seed, std::uint64_t stream, std::uint64_t k) {
  return double(synthetic::splitmix64_at(seed * 0x9E3779B97F4A7C15ull + stream, k) >> 11) * 0x1.0p-53;
}
double gaussian(std::uint64_t seed, std::uint64_t stream, std::uint64_t k) {
  double u1 = uniform(seed, stream, 2 * k), u2 = uniform(seed, stream, 2 * k + 1);
  return std::sqrt(-2.0 * std::log(1.0 - u1)) * std::cos(2 * kPi * u2);
}

Key count_key(double def) { return {"n", def, true, 1, false, 1 << 28, "number of particles"}; }
Key seed_key() { return {"seed", 1, true, 0, false, 4294967295.0, "random seed"}; }
Key frames_key(double def) { return {"frames", def, true, 1, false, 100000, "number of frames"}; }
Key periodic_key() { return {"periodic", 0, true, 0, false, 1, "1: periodic (toroidal) domain"}; }

double balzer_rho(double x, double y) {
  const double s = std::sin(kPi * x) * std::sin(kPi * y);
  return std::exp(-20 * x * x - 20 * y * y) + 0.2 * s * s;
}

// n points on [-1,1]^2 accepted with probability density(x,y)/max; candidates are numbered, so
// blocks of them are tested in parallel and kept in candidate order.
std::vector<float> rejection_sample_2d(std::size_t n, std::uint64_t seed, double max_density,
                                       const std::function<double(double, double)>& density) {
  std::vector<float> out;
  out.reserve(n * 2);
  const std::uint64_t block = 1 << 16;
  std::uint64_t next_block = 0;
  while (out.size() < n * 2) {
    const int batch = 16;
    std::vector<std::vector<float>> got(batch);
#pragma omp parallel for schedule(dynamic, 1)
    for (int b = 0; b < batch; ++b) {
      const std::uint64_t base = (next_block + std::uint64_t(b)) * block;
      for (std::uint64_t k = base; k < base + block; ++k) {
        const double x = 2 * uniform(seed, 0, k) - 1, y = 2 * uniform(seed, 1, k) - 1;
        if (uniform(seed, 2, k) * max_density < density(x, y)) {
          got[b].push_back(float(x));
          got[b].push_back(float(y));
        }
      }
    }
    next_block += batch;
    for (auto& g : got)
      for (std::size_t k = 0; k < g.size() && out.size() < n * 2; ++k) out.push_back(g[k]);
  }
  return out;
}

// The cell centres of a rows x cols grid on [-1,1]^2, row by row: the squarest factorization
// n = rows * cols (rows <= cols), which must have cols <= 2 rows so that the cells stay close to
// squares (Table 3.2's point counts: 2^22 = 2048^2, 2^23 = 2048 x 4096, 36864000 = 6000 x 6144).
std::vector<float> regular_grid_2d(std::size_t n, const std::string& where) {
  std::size_t rows = std::size_t(std::sqrt(double(n)));
  while (rows > 1 && (rows * rows > n || n % rows != 0)) --rows;
  const std::size_t cols = rows > 0 ? n / rows : 0;
  require(n > 0 && rows * cols == n && cols <= 2 * rows, where,
          "grid=1 needs n = rows * cols with rows <= cols <= 2 rows (got n=" + std::to_string(n) + ")");
  std::vector<float> out(n * 2);
  for (std::size_t y = 0; y < rows; ++y)
    for (std::size_t x = 0; x < cols; ++x) {
      out[(y * cols + x) * 2] = float((double(x) + 0.5) / double(cols) * 2 - 1);
      out[(y * cols + x) * 2 + 1] = float((double(y) + 0.5) / double(rows) * 2 - 1);
    }
  return out;
}

Particles balzer(const Args& a, bool rho) {
  Particles p;
  p.dim = 2;
  p.box.known = true;
  p.box.lo = {-1, -1, 0};
  p.box.hi = {1, 1, 0};
  p.box.periodic = {a.at("periodic") != 0, a.at("periodic") != 0, false};
  const std::size_t n = std::size_t(a.at("n"));
  const std::uint64_t seed = std::uint64_t(a.at("seed"));
  Frame f;
  if (rho) f.pos = rejection_sample_2d(n, seed, 1.2, balzer_rho);  // max rho < 1.2 on [-1,1]^2
  else if (a.at("grid") != 0) f.pos = regular_grid_2d(n, "synthetic:balzer-constant");
  else f.pos = rejection_sample_2d(n, seed, 1.0, [](double, double) { return 1.0; });
  p.frames.push_back(std::move(f));
  return p;
}

void abc_velocity(const double x[3], double v[3]) {
  const double A = std::sqrt(3.0), B = std::sqrt(2.0), C = 1.0;
  v[0] = A * std::sin(x[2]) + C * std::cos(x[1]);
  v[1] = B * std::sin(x[0]) + A * std::cos(x[2]);
  v[2] = C * std::sin(x[1]) + B * std::cos(x[0]);
}

void rk4(double x[3], double h) {
  double k1[3], k2[3], k3[3], k4[3], y[3];
  abc_velocity(x, k1);
  for (int a = 0; a < 3; ++a) y[a] = x[a] + 0.5 * h * k1[a];
  abc_velocity(y, k2);
  for (int a = 0; a < 3; ++a) y[a] = x[a] + 0.5 * h * k2[a];
  abc_velocity(y, k3);
  for (int a = 0; a < 3; ++a) y[a] = x[a] + h * k3[a];
  abc_velocity(y, k4);
  for (int a = 0; a < 3; ++a) x[a] += h / 6 * (k1[a] + 2 * k2[a] + 2 * k3[a] + k4[a]);
}

void periodic_box(Particles& p, double L) {
  p.dim = 3;
  p.box.known = true;
  p.box.lo = {0, 0, 0};
  p.box.hi = {L, L, L};
  p.box.periodic = {true, true, true};
}

// The end of the frames --steps asks for of a generator with `frames` frames (checked).
int frame_range_end(const ReadOptions& opt, int frames, const std::string& where) {
  require(opt.first < frames, where, "--steps is outside the " + std::to_string(frames) + " frames");
  return opt.last < 0 ? frames : std::min(opt.last, frames);
}

Particles abc(const Args& a, const ReadOptions& opt) {
  Particles p;
  periodic_box(p, 2 * kPi);
  const std::size_t n = std::size_t(a.at("n"));
  const int frames = int(a.at("frames"));
  const std::uint64_t seed = std::uint64_t(a.at("seed"));
  const double t0 = a.at("t0"), dt = a.at("dt"), r = a.at("radius");
  const double h = 0.02;  // RK4 step: the flow's time scale is ~1, so 0.02 keeps the error tiny
  std::vector<double> x(n * 3);
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    // Uniform in the ball: direction from 3 Gaussians, radius r * u^(1/3).
    double g[3], len = 0;
    for (int k = 0; k < 3; ++k) { g[k] = gaussian(seed, 10 + k, i); len += g[k] * g[k]; }
    len = std::sqrt(len) + 1e-300;
    const double rad = r * std::cbrt(uniform(seed, 13, i));
    for (int k = 0; k < 3; ++k) x[i * 3 + k] = kPi + g[k] / len * rad;
    const int steps0 = int(std::ceil(std::fabs(t0) / h));
    const double h0 = steps0 ? t0 / steps0 : 0;
    for (int s = 0; s < steps0; ++s) rk4(&x[i * 3], h0);
  }
  const int last = frame_range_end(opt, frames, "synthetic:abc");
  for (int t = 0; t < last; ++t) {
    if (t > 0) {
      const int steps = std::max(1, int(std::ceil(std::fabs(dt) / h)));
#pragma omp parallel for schedule(static)
      for (std::size_t i = 0; i < n; ++i)
        for (int s = 0; s < steps; ++s) rk4(&x[i * 3], dt / steps);
    }
    if (t < opt.first) continue;
    Frame f;
    f.step = t;
    f.time = t0 + t * dt;
    f.pos.assign(x.begin(), x.end());  // finalize_particles wraps into the box
    p.frames.push_back(std::move(f));
  }
  return p;
}

Particles argon(const Args& a, const ReadOptions& opt) {
  Particles p;
  periodic_box(p, 1.0);
  const std::size_t n = std::size_t(a.at("n"));
  const int frames = int(a.at("frames")), clusters = int(a.at("clusters"));
  const std::uint64_t seed = std::uint64_t(a.at("seed"));
  const double dense = 0.9;
  const int last = frame_range_end(opt, frames, "synthetic:argon");
  for (int t = opt.first; t < last; ++t) {
    Frame f;
    f.step = t;
    f.time = t;
    f.pos.resize(n * 3);
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      const bool in_cluster = uniform(seed, 20, i) < dense;
      for (int k = 0; k < 3; ++k) {
        double x;
        if (in_cluster) {
          const std::uint64_t c = std::uint64_t(uniform(seed, 21, i) * clusters);
          const double centre = uniform(seed, 22 + k, c), vel = 0.004 * gaussian(seed, 25 + k, c);
          const double sigma = 0.015 + 0.02 * uniform(seed, 28, c);
          x = centre + vel * t + sigma * gaussian(seed, 30 + k, i) + 0.002 * gaussian(seed, 40 + k, i * 1000003 + t);
        } else {
          x = uniform(seed, 33 + k, i) + 0.01 * std::sqrt(double(t)) * gaussian(seed, 36 + k, i);
        }
        f.pos[i * 3 + k] = float(x);
      }
    }
    p.frames.push_back(std::move(f));
  }
  return p;
}

Particles droplets(const Args& a, const ReadOptions& opt) {
  Particles p;
  periodic_box(p, 1.0);
  const std::size_t n = std::size_t(a.at("n"));
  const int frames = int(a.at("frames"));
  const std::uint64_t seed = std::uint64_t(a.at("seed"));
  const double R = 0.12, speed = a.at("speed"), liquid = 0.95;
  const int last = frame_range_end(opt, frames, "synthetic:droplets");
  for (int t = opt.first; t < last; ++t) {
    Frame f;
    f.step = t;
    f.time = t;
    f.pos.resize(n * 3);
    // Centres approach until they touch (distance 2R at time t_c); afterwards the merged liquid
    // spreads sideways (yz) at the approach speed, as a flattening splash.
    const double gap0 = 0.5 - 2 * R, t_contact = gap0 / (2 * speed);
    const double tt = std::min(double(t), t_contact), after = std::max(0.0, t - t_contact);
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      double x[3];
      if (uniform(seed, 50, i) < liquid) {
        const int side = uniform(seed, 51, i) < 0.5 ? 0 : 1;
        double g[3], len = 0;
        for (int k = 0; k < 3; ++k) { g[k] = gaussian(seed, 52 + k, i); len += g[k] * g[k]; }
        len = std::sqrt(len) + 1e-300;
        const double rad = R * std::cbrt(uniform(seed, 55, i));
        const double cx = side == 0 ? 0.25 + speed * tt : 0.75 - speed * tt;
        x[0] = cx + g[0] / len * rad * (1.0 / (1.0 + 2 * speed * after / R));
        const double spread = 1.0 + speed * after / R;
        x[1] = 0.5 + g[1] / len * rad * spread;
        x[2] = 0.5 + g[2] / len * rad * spread;
      } else {
        for (int k = 0; k < 3; ++k) x[k] = uniform(seed, 56 + k, i) + 0.01 * gaussian(seed, 60 + k, i * 1000003 + t);
      }
      for (int k = 0; k < 3; ++k) f.pos[i * 3 + k] = float(x[k]);
    }
    p.frames.push_back(std::move(f));
  }
  return p;
}

struct Generator {
  std::string name, summary;
  std::vector<Key> keys;
  std::function<Particles(const Args&, const ReadOptions&)> make;
};

const std::vector<Generator>& generators() {
  static const std::vector<Generator> g = {
      {"balzer-constant", "constant density on [-1,1]^2",
       {count_key(1 << 20), seed_key(), periodic_key(),
        {"grid", 0, true, 0, false, 1, "1: a regular sqrt(n) x sqrt(n) grid of points"}},
       [](const Args& a, const ReadOptions&) { return balzer(a, false); }},
      {"balzer-rho", "exp(-20x^2-20y^2) + 0.2 sin^2(pi x) sin^2(pi y) on [-1,1]^2", {count_key(1 << 20), seed_key(), periodic_key()},
       [](const Args& a, const ReadOptions&) { return balzer(a, true); }},
      {"abc", "ABC-flow particles in the periodic box [0,2pi)^3",
       {count_key(1 << 18), seed_key(), frames_key(1), {"t0", -8, false, -1000, false, 1000, "advection time before frame 0"},
        {"dt", 0.05, false, -100, false, 100, "advection time per frame"}, {"radius", 1.0, false, 0, true, 3, "seed ball radius"}},
       abc},
      {"argon", "dense argon clusters in a sparse gas, periodic unit box",
       {count_key(1 << 18), seed_key(), frames_key(1), {"clusters", 24, true, 1, false, 100000, "number of clusters"}},
       argon},
      {"droplets", "two colliding droplets in vapour, periodic unit box",
       {count_key(81672), seed_key(), frames_key(1), {"speed", 0.01, false, 0, false, 0.1, "approach speed per frame"}},
       droplets},
  };
  return g;
}

}  // namespace

std::string synthetic_particles_help() {
  std::string s;
  for (const auto& g : generators()) {
    s += "  " + g.name + ":";
    for (const auto& k : g.keys) {
      char buf[64];
      std::snprintf(buf, sizeof buf, " %s[%g]", k.name.c_str(), k.default_value);
      s += buf;
    }
    s += "  " + g.summary + "\n";
  }
  return s;
}

Particles make_synthetic_particles(const std::string& spec, const ReadOptions& opt) {
  const std::string where = "synthetic:" + spec;
  const std::size_t q = spec.find('?');
  const std::string name = spec.substr(0, q), query = q == std::string::npos ? "" : spec.substr(q + 1);
  for (const auto& g : generators())
    if (g.name == name) {
      Args args = synthetic::parse_query(g.name, g.keys, query, where);
      if (name.rfind("balzer", 0) == 0) require(opt.first == 0 && opt.last <= 1, where, "--steps: a single frame");
      return g.make(args, opt);
    }
  std::string names;
  for (const auto& g : generators()) names += (names.empty() ? "" : ", ") + g.name;
  throw InputError(where + ": unknown particle generator '" + name + "' (valid: " + names + ")");
}

}  // namespace hpv::lccvd
