#include "ldimesh/edge_faces.h"

#include "ldimesh/mesh.h"

namespace hpv::ldi {

void EdgeFaceTable::link(int id, const std::array<int, 4>& q) {
  const int n = corners(q);
  for (int c = 0; c < n; ++c) {
    EdgeFaces& e = rows_.at(q[c], q[(c + 1) % n]);
    if (e.n < 2) e.f[e.n] = id;
    ++e.n;
  }
}

void EdgeFaceTable::unlink(int id, const std::array<int, 4>& q) {
  const int n = corners(q);
  for (int c = 0; c < n; ++c) {
    const int a = q[c], b = q[(c + 1) % n];
    EdgeFaces& e = rows_.at(a, b);  // link() made it
    if (e.f[0] == id) {
      e.f[0] = e.f[1];
      e.f[1] = -1;
    } else if (e.f[1] == id) {
      e.f[1] = -1;
    }
    if (--e.n == 0) rows_.erase(a, b);
  }
}

}  // namespace hpv::ldi
