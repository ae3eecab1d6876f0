// Image files. .pfm (float RGB, the format's own bottom-to-top row order and negative scale
// for little endian) and .ppm (8-bit RGB) are always available; .png/.exr/.tif/.tiff/.jpg
// need OpenImageIO. Values are written linearly (no gamma); 8-bit formats clamp to [0,1].
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "render/image.h"

namespace hpv {

// Writes atomically (temporary name + rename). Throws InputError for an unsupported extension
// or one whose library is missing, Error for I/O failures.
void write_image(const Image& img, const std::string& path);

// Reads .pfm (RGB or grey; alpha is set to 1) — used by golden-image tests and tools.
Image read_pfm(const std::string& path);

// RGB, 8 bits per channel, clamped to [0,1] and rounded (no gamma), rows from the top.
std::vector<std::uint8_t> image_rgb8(const Image& img);

bool image_format_needs_oiio(const std::string& ext);
// Implemented in image_oiio.cpp (or image_oiio_missing.cpp, which throws naming OpenImageIO).
void write_image_oiio(const Image& img, const std::string& temp_path, const std::string& ext,
                      const std::string& target);

}  // namespace hpv
