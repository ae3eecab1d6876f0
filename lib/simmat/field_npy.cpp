// NumPy .npy fields, with a strict parser of the version 1.0/2.0/3.0 header: the dict must hold
// exactly 'descr', 'fortran_order' and 'shape', the dtype must be a plain numeric one, and the
// file size must match the shape. Shapes: [T][H][W], [T][D][H][W], or a 2-D snapshot matrix
// [S][T] (PyDMD's convention: one column per time step) laid out by --grid WxH (default W = S).
// NaN samples are missing values (masked signals).
#include <cstring>
#include <fstream>
#include <regex>

#include "simmat/field.h"

namespace hpv::simmat {

namespace {

struct NpyHeader {
  char kind = 0;      // 'f', 'i', 'u'
  int size = 0;       // bytes per sample
  bool big = false;
  bool fortran = false;
  std::vector<std::size_t> shape;
};

NpyHeader parse_npy_header(const std::string& h, const std::string& path) {
  NpyHeader out;
  std::smatch m;
  // The keys may come in any order; each must appear exactly once.
  static const std::regex descr(R"('descr'\s*:\s*'([<>|=])([fiu])([1248])')");
  static const std::regex fortran(R"('fortran_order'\s*:\s*(True|False))");
  static const std::regex shape(R"('shape'\s*:\s*\(([0-9,\s]*)\))");
  require(std::regex_search(h, m, descr), path, "npy header: unsupported or missing 'descr' (need <f4, <f8, <i2, ...): " + h);
  out.big = m[1] == ">";
  out.kind = m[2].str()[0];
  out.size = std::stoi(m[3]);
  require(!(out.kind == 'f' && out.size < 4), path, "npy header: float16 is not supported");
  require(std::regex_search(h, m, fortran), path, "npy header: missing 'fortran_order'");
  out.fortran = m[1] == "True";
  require(std::regex_search(h, m, shape), path, "npy header: missing 'shape'");
  std::string dims = m[1];
  std::size_t pos = 0;
  while (pos < dims.size()) {
    std::size_t comma = dims.find(',', pos);
    std::string part = dims.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    part.erase(0, part.find_first_not_of(" "));
    part.erase(part.find_last_not_of(" ") + 1);
    if (!part.empty()) out.shape.push_back(std::stoull(part));
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  int keys = 0;
  for (const char* k : {"'descr'", "'fortran_order'", "'shape'"}) keys += h.find(k) != std::string::npos;
  require(keys == 3 && std::count(h.begin(), h.end(), ':') == 3, path, "npy header: unexpected keys: " + h);
  return out;
}

double decode_sample(const unsigned char* p, const NpyHeader& h) {
  unsigned char b[8];
  std::memcpy(b, p, h.size);
  const bool host_big = false;  // Debian amd64/arm64: little endian
  if (h.big != host_big && h.size > 1) std::reverse(b, b + h.size);
  switch (h.kind) {
    case 'f': {
      if (h.size == 4) { float v; std::memcpy(&v, b, 4); return v; }
      double v; std::memcpy(&v, b, 8); return v;
    }
    case 'i': {
      if (h.size == 1) return double(std::int8_t(b[0]));
      if (h.size == 2) { std::int16_t v; std::memcpy(&v, b, 2); return v; }
      if (h.size == 4) { std::int32_t v; std::memcpy(&v, b, 4); return v; }
      std::int64_t v; std::memcpy(&v, b, 8); return double(v);
    }
    default: {
      if (h.size == 1) return b[0];
      if (h.size == 2) { std::uint16_t v; std::memcpy(&v, b, 2); return v; }
      if (h.size == 4) { std::uint32_t v; std::memcpy(&v, b, 4); return v; }
      std::uint64_t v; std::memcpy(&v, b, 8); return double(v);
    }
  }
}

}  // namespace

Field read_npy_field(const std::string& path, const FieldOptions& opt) {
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
  NpyHeader h = parse_npy_header(bytes.substr(hstart, hlen), path);
  std::size_t count = 1;
  for (auto d : h.shape) count *= d;
  const std::size_t data_start = hstart + hlen;
  require(bytes.size() - data_start == count * h.size, path,
          "data size " + std::to_string(bytes.size() - data_start) + " bytes does not match the shape (" +
              std::to_string(count * h.size) + " bytes expected)");
  const std::size_t rank = h.shape.size();
  require(rank >= 2 && rank <= 4, path, "expected a 2-D [S][T], 3-D [T][H][W] or 4-D [T][D][H][W] array (rank " +
                                            std::to_string(rank) + ")");
  require(count > 0, path, "empty array");
  // Row-major strides of the logical shape; Fortran order reverses which axis is fastest.
  std::vector<std::size_t> stride(rank);
  std::size_t acc = 1;
  for (std::size_t k = 0; k < rank; ++k) {
    std::size_t axis = h.fortran ? k : rank - 1 - k;
    stride[axis] = acc;
    acc *= h.shape[axis];
  }
  auto at = [&](const std::vector<std::size_t>& idx) {
    std::size_t off = 0;
    for (std::size_t k = 0; k < rank; ++k) off += idx[k] * stride[k];
    return decode_sample(reinterpret_cast<const unsigned char*>(bytes.data()) + data_start + off * h.size, h);
  };
  int T, D = 1, H, W;
  std::vector<double> tdhw(count);
  if (rank == 2) {
    const std::size_t S = h.shape[0];
    T = int(h.shape[1]);
    W = opt.grid[0] > 0 ? opt.grid[0] : int(S);
    H = opt.grid[0] > 0 ? opt.grid[1] : 1;
    require(std::size_t(W) * H == S, path, "--grid " + std::to_string(W) + "x" + std::to_string(H) +
                                               " does not hold the " + std::to_string(S) + " signals");
    for (std::size_t s = 0; s < S; ++s)
      for (int t = 0; t < T; ++t) tdhw[std::size_t(t) * S + s] = at({s, std::size_t(t)});
  } else {
    T = int(h.shape[0]);
    if (rank == 4) D = int(h.shape[1]);
    H = int(h.shape[rank - 2]);
    W = int(h.shape[rank - 1]);
    std::vector<std::size_t> idx(rank);
    for (std::size_t k = 0; k < count; ++k) {
      std::size_t r = k;
      for (std::size_t a = rank; a-- > 0;) { idx[a] = r % h.shape[a]; r /= h.shape[a]; }
      tdhw[k] = at(idx);
    }
  }
  Field f = field_from_tdhw(tdhw, T, D, H, W, [](double v) { return std::isnan(v); }, path);
  f.variable = "npy";
  return f;
}

}  // namespace hpv::simmat
