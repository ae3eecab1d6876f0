#include <chrono>
#include <cstdio>
#include <random>
#include "lccvd/diagram.h"
#include "lccvd/groups.h"
using namespace hpv::lccvd;
int main(int argc, char** argv) {
  const int S = 24576, calls = argc > 1 ? atoi(argv[1]) : 400, moved = argc > 2 ? atoi(argv[2]) : 50;
  Diagram<2> g;
  g.geo.dim = 2;
  for (int a = 0; a < 2; ++a) { g.geo.lo[a] = -1; g.geo.len[a] = 2; g.geo.periodic[a] = true; }
  g.geo.any_periodic = true;
  g.resize(S);
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-1, 1), e(-1e-4, 1e-4);
  for (int s = 0; s < S; ++s) g.site[s] = {u(rng), u(rng)};
  SiteGroupsMemo<2> memo;
  site_groups(g, 128, 0, &memo);
  std::uniform_int_distribution<int> pick(0, S - 1);
  double t = 0;
  size_t ng = 0;
  for (int c = 1; c <= calls; ++c) {
    for (int k = 0; k < moved; ++k) { int s = pick(rng); g.site[s][0] += e(rng); g.site[s][1] += e(rng); }
    auto t0 = std::chrono::steady_clock::now();
    auto gr = site_groups(g, 128, c, &memo);
    t += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ng += gr.size();
  }
  std::printf("%.3f ms per call, %zu groups\n", 1e3 * t / calls, ng / calls);
}
