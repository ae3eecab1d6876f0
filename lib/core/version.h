// Version and compiled-in features, recorded in every artifact and printed by --version.
#pragma once
#include <string>

namespace hpv {
const char* version();
// e.g. "cuda openvdb openimageio nifti" — the optional libraries this build has.
std::string build_features();
}  // namespace hpv
