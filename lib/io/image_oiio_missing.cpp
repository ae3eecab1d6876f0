// Stand-in for image_oiio.cpp in builds without OpenImageIO.
#include "core/error.h"
#include "io/image_io.h"

namespace hpv {

void write_image_oiio(const Image&, const std::string&, const std::string& ext, const std::string& target) {
  throw InputError(target + ": writing " + ext +
                   " needs OpenImageIO, which this build lacks (use .pfm or .ppm, or rebuild with "
                   "libopenimageio-dev installed)");
}

}  // namespace hpv
