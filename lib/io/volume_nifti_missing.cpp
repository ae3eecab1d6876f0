// Built instead of volume_nifti.cpp when nifticlib is absent: .nii files are refused by name.
#include "core/error.h"
#include "io/volume_io.h"

namespace hpv {

AnyVolume read_nifti(const std::string& path) {
  throw InputError(path + ": reading .nii files needs nifticlib, which this build lacks "
                          "(rebuild with libnifti-dev installed)");
}

}  // namespace hpv
