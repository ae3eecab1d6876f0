// Built instead of volume_vdb.cpp when OpenVDB is absent: .vdb files are refused by name.
#include "core/error.h"
#include "io/volume_io.h"

namespace hpv {

AnyVolume read_vdb(const std::string& path, const std::string&) {
  throw InputError(path + ": reading .vdb files needs OpenVDB, which this build lacks "
                          "(rebuild with libopenvdb-dev installed)");
}

void write_vdb(const AnyVolume&, const std::string& path, const ArtifactInfo&) {
  throw InputError(path + ": writing .vdb files needs OpenVDB, which this build lacks "
                          "(rebuild with libopenvdb-dev installed)");
}

}  // namespace hpv
