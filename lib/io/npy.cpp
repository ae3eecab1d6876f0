#include "io/npy.h"

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <regex>

#include "core/error.h"

namespace hpv {

namespace {

void parse_npy_header(const std::string& h, const std::string& path, NpyArray* out) {
  std::smatch m;
  // The keys may come in any order; each must appear exactly once.
  static const std::regex descr(R"('descr'\s*:\s*'([<>|=])([fiu])([1248])')");
  static const std::regex fortran(R"('fortran_order'\s*:\s*(True|False))");
  static const std::regex shape(R"('shape'\s*:\s*\(([0-9,\s]*)\))");
  require(std::regex_search(h, m, descr), path, "npy header: unsupported or missing 'descr' (need <f4, <f8, <i2, ...): " + h);
  out->big_endian = m[1] == ">";
  out->kind = m[2].str()[0];
  out->item_size = std::stoi(m[3]);
  require(!(out->kind == 'f' && out->item_size < 4), path, "npy header: float16 is not supported");
  require(std::regex_search(h, m, fortran), path, "npy header: missing 'fortran_order'");
  out->fortran_order = m[1] == "True";
  require(std::regex_search(h, m, shape), path, "npy header: missing 'shape'");
  std::string dims = m[1];
  std::size_t pos = 0;
  while (pos < dims.size()) {
    std::size_t comma = dims.find(',', pos);
    std::string part = dims.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    part.erase(0, part.find_first_not_of(" "));
    part.erase(part.find_last_not_of(" ") + 1);
    if (!part.empty()) out->shape.push_back(std::stoull(part));
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  int keys = 0;
  for (const char* k : {"'descr'", "'fortran_order'", "'shape'"}) keys += h.find(k) != std::string::npos;
  require(keys == 3 && std::count(h.begin(), h.end(), ':') == 3, path, "npy header: unexpected keys: " + h);
}

}  // namespace

std::size_t NpyArray::count() const {
  std::size_t c = 1;
  for (auto d : shape) c *= d;
  return c;
}

double NpyArray::raw(std::size_t k) const {
  unsigned char b[8];
  std::memcpy(b, bytes.data() + k * item_size, item_size);
  const bool host_big = false;  // Debian amd64/arm64: little endian
  if (big_endian != host_big && item_size > 1) std::reverse(b, b + item_size);
  switch (kind) {
    case 'f': {
      if (item_size == 4) { float v; std::memcpy(&v, b, 4); return v; }
      double v; std::memcpy(&v, b, 8); return v;
    }
    case 'i': {
      if (item_size == 1) return double(std::int8_t(b[0]));
      if (item_size == 2) { std::int16_t v; std::memcpy(&v, b, 2); return v; }
      if (item_size == 4) { std::int32_t v; std::memcpy(&v, b, 4); return v; }
      std::int64_t v; std::memcpy(&v, b, 8); return double(v);
    }
    default: {
      if (item_size == 1) return b[0];
      if (item_size == 2) { std::uint16_t v; std::memcpy(&v, b, 2); return v; }
      if (item_size == 4) { std::uint32_t v; std::memcpy(&v, b, 4); return v; }
      std::uint64_t v; std::memcpy(&v, b, 8); return double(v);
    }
  }
}

double NpyArray::at(const std::vector<std::size_t>& idx) const {
  // Row-major strides of the logical shape; Fortran order reverses which axis is fastest.
  const std::size_t rank = shape.size();
  std::size_t off = 0, acc = 1;
  for (std::size_t k = 0; k < rank; ++k) {
    std::size_t axis = fortran_order ? k : rank - 1 - k;
    off += idx[axis] * acc;
    acc *= shape[axis];
  }
  return raw(off);
}

NpyArray read_npy(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  require(bool(in), path, std::string("cannot open: ") + std::strerror(errno));
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  require(bytes.size() >= 10 && bytes.compare(0, 6, "\x93NUMPY") == 0, path, "not a .npy file (bad magic)");
  const int major = (unsigned char)bytes[6];
  require(major >= 1 && major <= 3, path, "unsupported .npy version " + std::to_string(major));
  std::size_t hlen, hstart;
  if (major == 1) { hlen = (unsigned char)bytes[8] | ((unsigned char)bytes[9] << 8); hstart = 10; }
  else {
    require(bytes.size() >= 12, path, "truncated .npy header");
    hlen = 0;
    for (int k = 3; k >= 0; --k) hlen = (hlen << 8) | (unsigned char)bytes[8 + k];
    hstart = 12;
  }
  require(hstart + hlen <= bytes.size(), path, "truncated .npy header");
  NpyArray a;
  parse_npy_header(bytes.substr(hstart, hlen), path, &a);
  const std::size_t data_start = hstart + hlen;
  require(bytes.size() - data_start == a.count() * a.item_size, path,
          "data size " + std::to_string(bytes.size() - data_start) + " bytes does not match the shape (" +
              std::to_string(a.count() * a.item_size) + " bytes expected)");
  a.bytes = bytes.substr(data_start);
  return a;
}

}  // namespace hpv
