// Built instead of vdb_mesh_vdb.cpp when OpenVDB is absent: --method vdb is refused by name.
#include "core/error.h"
#include "ldimesh/vdb_mesh.h"

namespace hpv::ldi {

bool vdb_mesh_available() { return false; }

Mesh vdb_volume_to_mesh(const ScalarSource&, double, const McParams&) {
  throw InputError("--method vdb: OpenVDB's volumeToMesh needs OpenVDB, which this build lacks "
                   "(rebuild with libopenvdb-dev installed, -DHPV_OPENVDB=AUTO or ON)");
}

}  // namespace hpv::ldi
