// load_volume / save_volume: pick the format by extension, check the file is there and not
// empty (so every format gets the same messages for that), read, then finalize.
#include "volume_io.h"

#include <sys/stat.h>

#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "core/error.h"
#include "io/atomic_file.h"
#include "synthetic/synthetic.h"

namespace hpv {
namespace {

constexpr const char* kSupportedInputs =
    ".raw, .raw.gz, .nrrd, .nhdr, .nii, .nii.gz, .vdb, .h5, .hdf5, or synthetic:NAME";
constexpr const char* kSyntheticPrefix = "synthetic:";

std::string lower(std::string s) {
  for (auto& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// "scan.h5:/group/data" -> ("scan.h5", "/group/data"); other specs -> (spec, "").
std::pair<std::string, std::string> split_h5_spec(const std::string& spec) {
  const std::string l = lower(spec);
  for (const char* ext : {".h5:", ".hdf5:"}) {
    auto pos = l.rfind(ext);
    if (pos != std::string::npos) {
      auto colon = pos + std::strlen(ext) - 1;
      return {spec.substr(0, colon), spec.substr(colon + 1)};
    }
  }
  return {spec, ""};
}

// The same messages for every format: missing, unreadable, a directory, or empty.
void check_input_file(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw InputError(path + ": cannot open: " + std::strerror(errno));
  require(!S_ISDIR(st.st_mode), path, "cannot open: is a directory");
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw InputError(path + ": cannot open: " + std::strerror(errno));
  std::fclose(f);
  require(st.st_size > 0, path, "file is empty");
}

AnyVolume read_file(const std::string& spec, const ReaderOptions& opt) {
  auto [path, dataset] = split_h5_spec(spec);
  const std::string ext = path_extension(path);
  const bool h5 = ext == ".h5" || ext == ".hdf5" || ext == ".vdi.h5";
  const bool known = h5 || ext == ".raw" || ext == ".raw.gz" || ext == ".nrrd" || ext == ".nhdr" ||
                     ext == ".nii" || ext == ".nii.gz" || ext == ".vdb";
  if (!known)
    throw InputError(path + ": unknown volume format '" + ext + "' (supported: " + kSupportedInputs + ")");
  check_input_file(path);
  if (ext == ".raw" || ext == ".raw.gz") return read_raw(path, opt);
  if (ext == ".nrrd" || ext == ".nhdr") return read_nrrd(path);
  if (ext == ".nii" || ext == ".nii.gz") return read_nifti(path);
  if (ext == ".vdb") return read_vdb(path, opt.grid);
  return read_h5_volume(path, dataset);
}

}  // namespace

AnyVolume load_volume(const std::string& spec, const ReaderOptions& opt) {
  const bool synthetic = spec.rfind(kSyntheticPrefix, 0) == 0;
  AnyVolume v = synthetic ? make_synthetic(spec.substr(std::strlen(kSyntheticPrefix))) : read_file(spec, opt);
  if (opt.spacing) grid_of(v).spacing = *opt.spacing;
  finalize_volume(v, spec);
  return v;
}

void save_volume(const AnyVolume& v, const std::string& path, const ArtifactInfo& info) {
  const Grid& g = grid_of(v);
  g.validate(path);
  if (g.voxel_count() != stored_bytes(v) / dtype_size(dtype_of(v)))
    throw Error(path + ": volume data does not match its dimensions");
  const std::string ext = path_extension(path);
  if (ext == ".h5" || ext == ".hdf5") return write_h5_volume(v, path, info);
  if (ext == ".vdb") return write_vdb(v, path, info);
  if (ext == ".raw") return write_raw(v, path, info);
  throw InputError(path + ": cannot write '" + ext + "' volumes (supported: .h5, .hdf5, .vdb, .raw)");
}

std::optional<std::array<int, 3>> parse_dims(const std::string& s) {
  std::array<int, 3> d{};
  const char* p = s.c_str();
  for (int a = 0; a < 3; ++a) {
    if (a > 0) {
      if (*p != 'x' && *p != 'X') return std::nullopt;
      ++p;
    }
    if (!std::isdigit(static_cast<unsigned char>(*p))) return std::nullopt;
    char* end = nullptr;
    errno = 0;
    long long v = std::strtoll(p, &end, 10);
    if (errno != 0 || v < 1 || v > INT_MAX) return std::nullopt;
    d[a] = int(v);
    p = end;
  }
  if (*p != '\0') return std::nullopt;
  return d;
}

std::optional<Vec3d> parse_spacing(const std::string& s) {
  Vec3d v;
  const char* p = s.c_str();
  for (int a = 0; a < 3; ++a) {
    if (a > 0) {
      if (*p != ',') return std::nullopt;
      ++p;
    }
    char* end = nullptr;
    double x = std::strtod(p, &end);
    if (end == p || !std::isfinite(x) || x <= 0) return std::nullopt;
    v[a] = x;
    p = end;
  }
  if (*p != '\0') return std::nullopt;
  return v;
}

}  // namespace hpv
