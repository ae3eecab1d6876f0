// PNG/EXR/TIFF/JPEG through OpenImageIO. Float formats (EXR, TIFF) keep float RGBA; 8-bit
// formats get RGB clamped to [0,1] (colour is linear, no gamma, by the project's convention).
#include <OpenImageIO/imageio.h>


#include "core/error.h"
#include "io/image_io.h"

namespace hpv {

void write_image_oiio(const Image& img, const std::string& temp_path, const std::string& ext,
                      const std::string& target) {
  const bool is_float = ext == ".exr" || ext == ".tif" || ext == ".tiff";
  const int channels = is_float ? 4 : 3;
  OIIO::ImageSpec spec(img.width, img.height, channels, is_float ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT8);
  // The temporary name has no image extension, so name the format explicitly.
  std::string fmt = ext.substr(1);
  if (fmt == "jpg") fmt = "jpeg";
  if (fmt == "tif") fmt = "tiff";
  auto out = OIIO::ImageOutput::create(fmt);
  if (!out) throw Error(target + ": OpenImageIO cannot create a " + fmt + " writer: " + OIIO::geterror());
  if (!out->open(temp_path, spec)) throw Error(target + ": " + out->geterror());
  bool ok;
  if (is_float) {
    ok = out->write_image(OIIO::TypeDesc::FLOAT, img.rgba.data());
  } else {
    const std::vector<std::uint8_t> px = image_rgb8(img);
    ok = out->write_image(OIIO::TypeDesc::UINT8, px.data());
  }
  if (!ok || !out->close()) throw Error(target + ": " + out->geterror());
}

}  // namespace hpv
