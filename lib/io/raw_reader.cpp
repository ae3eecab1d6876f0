// .raw / .raw.gz volumes (layout from --dims/--dtype/--endian or from the "<path>.json" sidecar
// that write_raw leaves), and the sample decoding every other reader uses.
#include "raw_reader.h"

#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <vector>

#include "core/error.h"
#include "io/atomic_file.h"
#include "io/volume_io.h"

namespace hpv {
namespace rawio {

std::size_t sample_size(Sample t) {
  switch (t) {
    case Sample::I8: case Sample::U8: return 1;
    case Sample::I16: case Sample::U16: return 2;
    case Sample::I32: case Sample::U32: case Sample::F32: return 4;
    case Sample::I64: case Sample::U64: case Sample::F64: return 8;
  }
  return 0;
}

const char* sample_name(Sample t) {
  switch (t) {
    case Sample::I8: return "i8";
    case Sample::U8: return "u8";
    case Sample::I16: return "i16";
    case Sample::U16: return "u16";
    case Sample::I32: return "i32";
    case Sample::U32: return "u32";
    case Sample::I64: return "i64";
    case Sample::U64: return "u64";
    case Sample::F32: return "f32";
    case Sample::F64: return "f64";
  }
  return "?";
}

bool host_big_endian() {
  const std::uint16_t one = 1;
  unsigned char first;
  std::memcpy(&first, &one, 1);
  return first == 0;
}

std::string layout_text(const Grid& g, Sample t) {
  return std::to_string(g.dims[0]) + "x" + std::to_string(g.dims[1]) + "x" + std::to_string(g.dims[2]) + " " +
         sample_name(t);
}

void check_allocation(std::uint64_t bytes, const std::string& where) {
  const double phys = double(sysconf(_SC_PHYS_PAGES)) * double(sysconf(_SC_PAGE_SIZE));
  if (phys > 0 && double(bytes) > phys)
    throw Error(where + ": out of memory: the volume needs " + std::to_string(bytes >> 20) +
                " MiB, more than this machine's " + std::to_string(std::uint64_t(phys) >> 20) + " MiB");
}

std::uint64_t file_size(const std::string& path, const std::string& where) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw InputError(where + ": cannot open: " + std::strerror(errno));
  require(!S_ISDIR(st.st_mode), where, "cannot open: is a directory");
  return std::uint64_t(st.st_size);
}

namespace {

void swap_bytes(unsigned char* p, std::size_t count, std::size_t size) {
  if (size == 1) return;
  for (std::size_t i = 0; i < count; ++i, p += size) std::reverse(p, p + size);
}

// Converts samples of type S (native order, possibly unaligned) to float.
template <class S>
void to_float(const unsigned char* src, float* dst, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    S s;
    std::memcpy(&s, src + i * sizeof(S), sizeof(S));
    dst[i] = float(s);
  }
}

// u8, u16, f32: the bytes land directly in the volume's storage.
template <class T>
AnyVolume decode_direct(const ByteSource& read, bool swap, const Grid& g, double scale, double offset,
                        const std::string& where) {
  Volume<T> v;
  v.grid = g;
  check_allocation(g.voxel_count() * sizeof(T), where);
  v.data.resize(g.voxel_count());
  read(reinterpret_cast<unsigned char*>(v.data.data()), v.data.size() * sizeof(T));
  if (swap) swap_bytes(reinterpret_cast<unsigned char*>(v.data.data()), v.data.size(), sizeof(T));
  v.value_scale = scale;
  v.value_offset = offset;
  return v;
}

// int16 keeps its two bytes: stored = raw + 32768, which in two's complement is a flip of the
// sign bit; the offset absorbs the shift so physical values are unchanged.
AnyVolume decode_i16(const ByteSource& read, bool swap, const Grid& g, double scale, double offset,
                     const std::string& where) {
  AnyVolume any = decode_direct<std::uint16_t>(read, swap, g, scale, offset - 32768.0 * scale, where);
  for (auto& x : std::get<Volume<std::uint16_t>>(any).data) x ^= 0x8000u;
  return any;
}

// Every other type is widened or narrowed to float through a temporary copy of the bytes.
AnyVolume decode_to_float(const ByteSource& read, Sample t, bool swap, const Grid& g, double scale,
                          double offset, const std::string& where) {
  const std::size_t n = g.voxel_count(), size = sample_size(t);
  check_allocation(n * (size + sizeof(float)), where);
  std::vector<unsigned char> bytes(n * size);
  read(bytes.data(), bytes.size());
  if (swap) swap_bytes(bytes.data(), n, size);
  Volume<float> v;
  v.grid = g;
  v.data.resize(n);
  switch (t) {
    case Sample::I8: to_float<std::int8_t>(bytes.data(), v.data.data(), n); break;
    case Sample::I32: to_float<std::int32_t>(bytes.data(), v.data.data(), n); break;
    case Sample::U32: to_float<std::uint32_t>(bytes.data(), v.data.data(), n); break;
    case Sample::I64: to_float<std::int64_t>(bytes.data(), v.data.data(), n); break;
    case Sample::U64: to_float<std::uint64_t>(bytes.data(), v.data.data(), n); break;
    case Sample::F64: {
      to_float<double>(bytes.data(), v.data.data(), n);
      // A finite double beyond the float range would become Inf and be reported as such; say why.
      std::size_t over = 0;
      for (std::size_t i = 0; i < n; ++i) {
        double d;
        std::memcpy(&d, bytes.data() + i * 8, 8);
        over += std::isfinite(d) && !std::isfinite(v.data[i]);
      }
      require(over == 0, where, std::to_string(over) + " double values exceed the float range");
      break;
    }
    default: throw Error(where + ": internal error: unexpected sample type");
  }
  v.value_scale = scale;
  v.value_offset = offset;
  return v;
}

}  // namespace

AnyVolume decode_samples(const ByteSource& read, Sample t, bool big_endian, const Grid& g, double scale,
                         double offset, const std::string& where) {
  g.validate(where);
  const bool swap = big_endian != host_big_endian();
  switch (t) {
    case Sample::U8: return decode_direct<std::uint8_t>(read, swap, g, scale, offset, where);
    case Sample::U16: return decode_direct<std::uint16_t>(read, swap, g, scale, offset, where);
    case Sample::F32: return decode_direct<float>(read, swap, g, scale, offset, where);
    case Sample::I16: return decode_i16(read, swap, g, scale, offset, where);
    default: return decode_to_float(read, t, swap, g, scale, offset, where);
  }
}

AnyVolume read_raw_samples(const std::string& path, std::uint64_t offset, Sample t, bool big_endian,
                           const Grid& g, const std::string& where, double scale, double offset_value) {
  g.validate(where);
  const std::uint64_t size = file_size(path, where);
  const std::uint64_t expected = std::uint64_t(g.voxel_count()) * sample_size(t);
  const std::uint64_t actual = size > offset ? size - offset : 0;
  if (actual != expected) {
    std::string what = offset == 0 ? "file is " + std::to_string(size) + " bytes"
                                   : "file holds " + std::to_string(actual) + " bytes of data after byte " +
                                         std::to_string(offset);
    throw InputError(where + ": " + what + ", expected " + std::to_string(expected) + " bytes (" +
                     layout_text(g, t) + ")");
  }
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "rb"), &std::fclose);
  if (!f) throw InputError(where + ": cannot open: " + std::strerror(errno));
  auto read = [&](unsigned char* dst, std::size_t n) {
    if (std::fseek(f.get(), long(offset), SEEK_SET) != 0 || std::fread(dst, 1, n, f.get()) != n)
      throw InputError(where + ": read failed: " + std::strerror(errno));
  };
  return decode_samples(read, t, big_endian, g, scale, offset_value, where);
}

namespace {

// A gzip stream read with inflate directly rather than gzread: gzread reports a stream whose
// trailer (CRC and length) is cut off as a clean end of file, and passes non-gzip bytes
// through unnoticed. Here the stream must be gzip, every member must end properly (CRC
// checked by inflate), and concatenated members are read as one stream, as gzip(1) does.
class GzipStream {
 public:
  GzipStream(const std::string& path, std::uint64_t offset, std::uint64_t expected, const std::string& where)
      : where_(where), expected_(expected), in_(1u << 18) {
    file_ = std::fopen(path.c_str(), "rb");
    if (!file_) throw InputError(where + ": cannot open: " + std::strerror(errno));
    if (std::fseek(file_, long(offset), SEEK_SET) != 0) {
      std::fclose(file_);
      throw InputError(where + ": cannot seek to the data: " + std::strerror(errno));
    }
    if (inflateInit2(&zs_, 15 + 16) != Z_OK) {
      std::fclose(file_);
      throw Error(where + ": out of memory starting zlib");
    }
  }
  ~GzipStream() {
    inflateEnd(&zs_);
    std::fclose(file_);
  }
  GzipStream(const GzipStream&) = delete;
  GzipStream& operator=(const GzipStream&) = delete;

  void expect_gzip_magic() {
    require(fill() && zs_.avail_in >= 2 && zs_.next_in[0] == 0x1f && zs_.next_in[1] == 0x8b, where_,
            "the data is not gzip-compressed");
  }

  // Fills n bytes; the stream ending first is an InputError saying how far it got.
  void read_exact(unsigned char* dst, std::uint64_t n) {
    std::uint64_t got = read(dst, n);
    if (got < n)
      throw InputError(where_ + ": truncated: the gzip data ends after " + std::to_string(total_) +
                       " bytes, expected " + std::to_string(expected_) + " bytes");
  }

  // True if the stream has ended properly with nothing after it.
  bool at_end() {
    unsigned char extra;
    return read(&extra, 1) == 0;
  }

 private:
  bool fill() {
    std::size_t n = std::fread(in_.data(), 1, in_.size(), file_);
    if (std::ferror(file_)) throw InputError(where_ + ": read failed: " + std::strerror(errno));
    zs_.next_in = in_.data();
    zs_.avail_in = unsigned(n);
    return n > 0;
  }

  // Up to n bytes; fewer only where the input ends cleanly after a complete member.
  std::uint64_t read(unsigned char* dst, std::uint64_t n) {
    std::uint64_t done = 0;
    while (done < n) {
      if (member_done_) {
        if (zs_.avail_in == 0 && !fill()) return done;
        require(zs_.next_in[0] == 0x1f, where_, "unexpected bytes after the end of the gzip data");
        inflateReset(&zs_);
        member_done_ = false;
      }
      if (zs_.avail_in == 0 && !fill()) {
        if (total_ >= expected_)
          throw InputError(where_ + ": truncated: the gzip stream ends before its trailer (CRC and length)");
        return done;
      }
      unsigned chunk = unsigned(std::min<std::uint64_t>(n - done, 1u << 30));
      zs_.next_out = dst + done;
      zs_.avail_out = chunk;
      int rc = inflate(&zs_, Z_NO_FLUSH);
      std::uint64_t produced = chunk - zs_.avail_out;
      done += produced;
      total_ += produced;
      if (rc == Z_STREAM_END) member_done_ = true;
      else if (rc != Z_OK && rc != Z_BUF_ERROR)
        throw InputError(where_ + ": corrupt gzip data (zlib: " + (zs_.msg ? zs_.msg : "error") + ")");
    }
    return done;
  }

  std::string where_;
  std::uint64_t expected_, total_ = 0;
  std::vector<unsigned char> in_;
  std::FILE* file_ = nullptr;
  z_stream zs_{};
  bool member_done_ = false;
};

}  // namespace

AnyVolume read_gzip_samples(const std::string& path, std::uint64_t offset, std::uint64_t skip, Sample t,
                            bool big_endian, const Grid& g, const std::string& where, double scale,
                            double offset_value) {
  g.validate(where);
  const std::uint64_t size = file_size(path, where);
  const std::uint64_t expected = skip + std::uint64_t(g.voxel_count()) * sample_size(t);
  // Deflate cannot compress better than ~1032:1: refuse impossible sizes before allocating.
  const std::uint64_t compressed = size > offset ? size - offset : 0;
  if (double(expected) > 1032.0 * double(compressed) + 65536.0)
    throw InputError(where + ": " + std::to_string(compressed) + " bytes of gzip data cannot hold the " +
                     std::to_string(expected) + " bytes expected (" + layout_text(g, t) + ")");
  GzipStream gz(path, offset, expected, where);
  gz.expect_gzip_magic();
  std::vector<unsigned char> scratch(std::min<std::uint64_t>(skip, 1u << 20));
  for (std::uint64_t done = 0; done < skip; done += scratch.size()) {
    scratch.resize(std::min<std::uint64_t>(skip - done, scratch.size()));
    gz.read_exact(scratch.data(), scratch.size());
  }
  auto read = [&](unsigned char* dst, std::size_t n) {
    gz.read_exact(dst, n);
    require(gz.at_end(), where, "decompressed data is larger than the expected " + std::to_string(expected) +
                                    " bytes (" + layout_text(g, t) + ")");
  };
  return decode_samples(read, t, big_endian, g, scale, offset_value, where);
}

}  // namespace rawio

// ------------------------------------------------------------------------------ .raw format
namespace {

using rawio::Sample;

struct RawLayout {
  Grid grid;
  Sample type = Sample::U8;
  bool big_endian = false;
  double scale = 1.0, offset = 0.0;
};

Sample raw_dtype(const std::string& s, const std::string& where) {
  if (s == "u8") return Sample::U8;
  if (s == "i16") return Sample::I16;
  if (s == "u16") return Sample::U16;
  if (s == "f32") return Sample::F32;
  throw InputError(where + ": unsupported dtype '" + s + "' (expected u8, i16, u16 or f32)");
}

bool raw_big_endian(const std::string& s, const std::string& where) {
  require(s == "little" || s == "big", where, "endian must be 'little' or 'big' (got '" + s + "')");
  return s == "big";
}

RawLayout layout_from_options(const std::string& path, const ReaderOptions& opt) {
  bool have_dims = opt.dims[0] > 0 && opt.dims[1] > 0 && opt.dims[2] > 0;
  require(have_dims && !opt.dtype.empty(), path,
          "raw volumes need --dims WxHxD and --dtype u8|i16|u16|f32 (or a '" + path + ".json' sidecar)");
  RawLayout l;
  l.grid.dims = opt.dims;
  l.type = raw_dtype(opt.dtype, path);
  l.big_endian = raw_big_endian(opt.endian, path);
  return l;
}

Vec3d json_vec3(const nlohmann::json& j, const char* key, const std::string& where) {
  require(j.is_array() && j.size() == 3, where, std::string("'") + key + "' must hold 3 numbers");
  return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()};
}

// The sidecar written by write_raw; see there for its fields.
RawLayout layout_from_sidecar(const std::string& path, const std::string& sidecar) {
  std::ifstream in(sidecar);
  require(bool(in), sidecar, "cannot open: " + std::string(std::strerror(errno)));
  RawLayout l;
  try {
    nlohmann::json j = nlohmann::json::parse(in);
    const std::string format = j.value("hpvkit_format", std::string(kVolumeFormat));
    require(format == kVolumeFormat, sidecar, "is a '" + format + "' sidecar, expected '" + kVolumeFormat + "'");
    const auto& dims = j.at("dims");
    require(dims.is_array() && dims.size() == 3, sidecar, "'dims' must hold 3 integers");
    l.grid.dims = dims.get<std::array<int, 3>>();
    l.type = raw_dtype(j.at("dtype").get<std::string>(), sidecar);
    l.big_endian = raw_big_endian(j.value("endian", std::string("little")), sidecar);
    if (j.contains("spacing")) l.grid.spacing = json_vec3(j["spacing"], "spacing", sidecar);
    if (j.contains("origin")) l.grid.origin = json_vec3(j["origin"], "origin", sidecar);
    l.scale = j.value("value_scale", 1.0);
    l.offset = j.value("value_offset", 0.0);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(sidecar + ": malformed sidecar of " + path + " (" + e.what() + ")");
  }
  return l;
}

}  // namespace

AnyVolume read_raw(const std::string& path, const ReaderOptions& opt) {
  const std::string sidecar = path + ".json";
  struct stat st {};
  const bool use_sidecar = opt.dims == std::array<int, 3>{0, 0, 0} && opt.dtype.empty() &&
                           ::stat(sidecar.c_str(), &st) == 0;
  RawLayout l = use_sidecar ? layout_from_sidecar(path, sidecar) : layout_from_options(path, opt);
  const bool gz = path_extension(path) == ".raw.gz";
  return gz ? rawio::read_gzip_samples(path, 0, 0, l.type, l.big_endian, l.grid, path, l.scale, l.offset)
            : rawio::read_raw_samples(path, 0, l.type, l.big_endian, l.grid, path, l.scale, l.offset);
}

// Stored samples in host byte order, plus "<path>.json":
//   {"hpvkit_format", "hpvkit_version", "tool", "parameters", "inputs", "created_utc",
//    "dims": [W,H,D], "dtype": "u8"|"u16"|"f32", "endian": "little"|"big",
//    "spacing": [x,y,z], "origin": [x,y,z], "value_scale", "value_offset"}
// Doubles are written with round-trip precision, so reading back gives the same volume.
void write_raw(const AnyVolume& v, const std::string& path, const ArtifactInfo& info) {
  const Grid& g = grid_of(v);
  nlohmann::json j;
  j["hpvkit_format"] = kVolumeFormat;
  j["hpvkit_version"] = HPV_VERSION;
  j["tool"] = info.tool;
  j["parameters"] = info.parameters;
  j["inputs"] = info.inputs;
  std::visit([&](const auto& x) {
    j["value_scale"] = x.value_scale;
    j["value_offset"] = x.value_offset;
  }, v);
  j["dims"] = g.dims;
  j["dtype"] = dtype_name(dtype_of(v));
  j["endian"] = rawio::host_big_endian() ? "big" : "little";
  j["spacing"] = {g.spacing.x, g.spacing.y, g.spacing.z};
  j["origin"] = {g.origin.x, g.origin.y, g.origin.z};
  j["created_utc"] = utc_timestamp();

  AtomicPath data(path), side(path + ".json");
  {
    std::ofstream out(side.temp());
    out << j.dump(2) << "\n";
    out.close();
    if (!out) throw Error(path + ".json: cannot write the sidecar");
  }
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(data.temp().c_str(), "wb"), &std::fclose);
  if (!f) throw Error(path + ": cannot open for writing: " + std::strerror(errno));
  std::visit([&](const auto& x) {
    std::size_t bytes = x.data.size() * sizeof(x.data[0]);
    if (std::fwrite(x.data.data(), 1, bytes, f.get()) != bytes) throw Error(path + ": write failed: " + std::strerror(errno));
  }, v);
  if (std::fclose(f.release()) != 0) throw Error(path + ": write failed: " + std::strerror(errno));
  // The sidecar first: whenever the new data is in place, its description is too.
  side.commit();
  data.commit();
}

}  // namespace hpv
