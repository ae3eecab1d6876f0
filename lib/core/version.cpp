#include "version.h"

namespace hpv {

const char* version() { return HPV_VERSION; }

std::string build_features() {
  std::string f;
  auto add = [&](const char* s) { f += (f.empty() ? "" : " ") + std::string(s); };
#ifdef HPV_HAVE_CUDA
  add("cuda");
#endif
#ifdef HPV_HAVE_OPENVDB
  add("openvdb");
#endif
#ifdef HPV_HAVE_OIIO
  add("openimageio");
#endif
#ifdef HPV_HAVE_NIFTI
  add("nifti");
#endif
  return f.empty() ? "none" : f;
}

}  // namespace hpv
