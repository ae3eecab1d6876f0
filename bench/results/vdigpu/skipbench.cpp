// One-off: CPU march of a VDI file with and without the skipping pyramid, per rotation.
// usage: skipbench file.vdi.h5 az0 el threads reps   (env ANGLE, SKIP: only that angle / setting)
// Built against a CPU build: g++ -O3 -DNDEBUG -fopenmp -std=c++17 -DHDF_NO_NAMESPACE -I lib
// -I/usr/include/hdf5/serial skipbench.cpp, then the libraries of build/tools/CMakeFiles/render.dir/link.txt.
// skip 0 is the march without the pyramid (every cell visited: the algorithm before VdiSkip).
#include <omp.h>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include "vdi/vdi.h"
#include "vdi/vdi_io.h"
#include "vdi/vdi_march.h"
using namespace hpv;
int main(int argc, char** argv) {
  const Vdi vdi = read_vdi(argv[1]);
  const double az0 = atof(argv[2]), el = atof(argv[3]);
  const int threads = atoi(argv[4]), reps = atoi(argv[5]);
  omp_set_num_threads(threads);
  const std::vector<float> sigma = vdi_extinction(vdi);
  const VdiSkipPyramid pyr = vdi_skip_pyramid(vdi);
  RenderOptions o; o.ert = 0.99;
  const RayParams p = vdi_ray_params(vdi, o);
  std::printf("%zu supersegments, %zu lists\n", vdi.segments.size(), vdi.nonempty_lists());
  for (int a : {0, 5, 10, 45, 90}) {
    if (getenv("ANGLE") && atoi(getenv("ANGLE")) != a) continue;
    const Camera cam = orbit_camera(vdi.box_min, vdi.box_max, az0 + a, el, 0, 512, 512);
    const RayGen<MarchReal> rg = make_raygen<MarchReal>(cam);
    for (int skip = 0; skip < 2; ++skip) {
      if (getenv("SKIP") && atoi(getenv("SKIP")) != skip) continue;
      VdiView<MarchReal> view;
      view.offsets = vdi.offsets.data(); view.counts = vdi.counts.data(); view.segs = vdi.segments.data();
      view.sigma = sigma.data(); view.gen = make_raygen<MarchReal>(vdi.camera);
      if (skip) view.skip = skip_view(pyr);
      double best = 1e9; VdiRayStats tot; double sum = 0;
      for (int r = 0; r < reps; ++r) {
        VdiRayStats st; double csum = 0;
        auto t0 = std::chrono::steady_clock::now();
#pragma omp parallel
        {
          VdiRayStats ls; double lsum = 0;
#pragma omp for schedule(dynamic, 4)
          for (int y = 0; y < 512; ++y)
            for (int x = 0; x < 512; ++x) {
              Vec3<MarchReal> ro, rd; rg.ray(x, y, &ro, &rd);
              Vec4<MarchReal> c = march_vdi_ray<MarchReal>(view, ro, rd, p, &ls);
              lsum += c.x + c.y + c.z + c.w;
            }
#pragma omp critical
          { st.steps += ls.steps; st.cells += ls.cells; st.composited += ls.composited; csum += lsum; }
        }
        double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (t < best) best = t;
        tot = st; sum = csum;
      }
      const double rays = 512.0 * 512.0;
      std::printf("angle %2d skip %d: %.4f s  steps/ray %7.2f cells/ray %7.2f composited/ray %6.2f checksum %.9g\n", a, skip,
                  best, tot.steps / rays, tot.cells / rays, tot.composited / rays, sum);
      std::fflush(stdout);
    }
  }
}
