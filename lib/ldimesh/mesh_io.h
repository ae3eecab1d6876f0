// Mesh files: PLY (binary little-endian by default, or ASCII) and Wavefront OBJ. Vertices are
// written as doubles in PLY (the LDI samples are exact to ~1e-15), faces as uchar-counted int
// lists. Comments record the tool, version and parameters.
#pragma once
#include <string>
#include <vector>

#include "ldimesh/mesh.h"

namespace hpv::ldi {

struct MeshWriteOptions {
  bool ascii = false;                 // PLY only
  std::vector<std::string> comments;  // one line each (no newlines)
};

// Format by extension (.ply or .obj); written atomically. InputError for another extension.
void write_mesh(const Mesh& m, const std::string& path, const MeshWriteOptions& o);
// Reads .ply (ASCII or binary little/big endian; vertex x,y,z of any numeric type, a face list
// "vertex_indices" or "vertex_index") and .obj (v and f lines; polygons beyond quads are fanned).
Mesh read_mesh(const std::string& path);

}  // namespace hpv::ldi
