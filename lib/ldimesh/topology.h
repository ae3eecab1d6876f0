// Topology report of a mesh: boundary and non-manifold edges, components, Euler characteristic.
#pragma once
#include <cstddef>

#include <nlohmann/json.hpp>

#include "ldimesh/mesh.h"

namespace hpv::ldi {

struct Topology {
  std::size_t vertices = 0;  // vertices some face uses
  std::size_t edges = 0, faces = 0;
  std::size_t boundary_edges = 0;      // used by one face
  std::size_t non_manifold_edges = 0;  // used by three or more faces
  std::size_t components = 0;          // edge-connected face sets
  long euler = 0;                      // V - E + F
};

Topology topology(const Mesh& m);
nlohmann::json to_json(const Topology& t);

}  // namespace hpv::ldi
