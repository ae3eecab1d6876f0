#include "image_io.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>

#include "core/error.h"
#include "io/atomic_file.h"

namespace hpv {

namespace {

void write_pfm(const Image& img, const std::string& path) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error(path + ": cannot open for writing");
  out << "PF\n" << img.width << " " << img.height << "\n-1.0\n";  // -1: little endian
  std::vector<float> row(std::size_t(img.width) * 3);
  for (int y = img.height - 1; y >= 0; --y) {  // PFM stores the bottom row first
    for (int x = 0; x < img.width; ++x)
      for (int c = 0; c < 3; ++c) row[std::size_t(x) * 3 + c] = img.pixel(x, y)[c];
    out.write(reinterpret_cast<const char*>(row.data()), std::streamsize(row.size() * sizeof(float)));
  }
  if (!out) throw Error(path + ": write failed");
}

void write_ppm(const Image& img, const std::string& path) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error(path + ": cannot open for writing");
  out << "P6\n" << img.width << " " << img.height << "\n255\n";
  const std::vector<std::uint8_t> px = image_rgb8(img);
  out.write(reinterpret_cast<const char*>(px.data()), std::streamsize(px.size()));
  if (!out) throw Error(path + ": write failed");
}

bool host_little_endian() {
  const std::uint16_t one = 1;
  std::uint8_t b;
  std::memcpy(&b, &one, 1);
  return b == 1;
}

}  // namespace

std::vector<std::uint8_t> image_rgb8(const Image& img) {
  std::vector<std::uint8_t> px(std::size_t(img.width) * img.height * 3);
  for (std::size_t i = 0, n = std::size_t(img.width) * img.height; i < n; ++i)
    for (int c = 0; c < 3; ++c) {
      const float v = img.rgba[i * 4 + c];
      px[i * 3 + c] = !(v > 0) ? 0 : (v >= 1 ? 255 : std::uint8_t(std::lround(v * 255.f)));
    }
  return px;
}

bool image_format_needs_oiio(const std::string& ext) {
  return ext == ".png" || ext == ".exr" || ext == ".tif" || ext == ".tiff" || ext == ".jpg" || ext == ".jpeg";
}

void write_image(const Image& img, const std::string& path) {
  const std::string ext = path_extension(path);
  if (ext != ".pfm" && ext != ".ppm" && !image_format_needs_oiio(ext))
    throw InputError(path + ": unsupported image format '" + ext +
                     "' (supported: .pfm, .ppm, and with OpenImageIO .png, .exr, .tif, .jpg)");
  AtomicPath ap(path);
  if (ext == ".pfm")
    write_pfm(img, ap.temp());
  else if (ext == ".ppm")
    write_ppm(img, ap.temp());
  else
    write_image_oiio(img, ap.temp(), ext, path);
  ap.commit();
}

Image read_pfm(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  require(bool(in), path, "cannot open image");
  std::string magic;
  int w = 0, h = 0;
  double scale = 0;
  in >> magic >> w >> h >> scale;
  require(bool(in) && (magic == "PF" || magic == "Pf"), path, "not a PFM file");
  require(w > 0 && h > 0 && w <= 65536 && h <= 65536 && scale != 0, path, "bad PFM header");
  in.get();  // the single whitespace after the scale
  const int ch = magic == "PF" ? 3 : 1;
  std::vector<float> data(std::size_t(w) * h * ch);
  in.read(reinterpret_cast<char*>(data.data()), std::streamsize(data.size() * sizeof(float)));
  require(in.gcount() == std::streamsize(data.size() * sizeof(float)), path, "truncated PFM data");
  const bool file_le = scale < 0;
  if (file_le != host_little_endian()) {
    for (float& f : data) {
      std::uint8_t b[4];
      std::memcpy(b, &f, 4);
      std::swap(b[0], b[3]);
      std::swap(b[1], b[2]);
      std::memcpy(&f, b, 4);
    }
  }
  Image img(w, h);
  for (int y = 0; y < h; ++y) {
    const float* src = &data[std::size_t(h - 1 - y) * w * ch];
    for (int x = 0; x < w; ++x) {
      float* p = img.pixel(x, y);
      for (int c = 0; c < 3; ++c) p[c] = src[std::size_t(x) * ch + (ch == 3 ? c : 0)];
      p[3] = 1.f;
    }
  }
  return img;
}

}  // namespace hpv
