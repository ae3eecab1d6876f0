// HDF5 volumes: a 3-D dataset with dims [D][H][W] (z slowest, so x is fastest as in memory),
// attributes spacing and origin (3 doubles, x,y,z) and value_scale / value_offset, looked up
// on the dataset and then on the root group. Files written by hpvkit also carry the artifact
// root attributes (artifact.h) with hpvkit_format "hpvkit.volume/1"; files from elsewhere
// without hpvkit_format are read as they are.
#include <algorithm>
#include <climits>
#include <vector>

#include "core/error.h"
#include "io/artifact.h"
#include "io/atomic_file.h"
#include "io/raw_reader.h"
#include "io/volume_io.h"

namespace hpv {
namespace {

using h5::Id;
using rawio::Sample;

// Another tool's artifact (e.g. a leap volume) is not a volume even if it holds a 3-D dataset.
void check_volume_format(hid_t file, const std::string& path) {
  if (auto format = h5::read_string_attribute(file, "hpvkit_format", path))
    require(*format == kVolumeFormat, path, "is a '" + *format + "' artifact, expected '" + kVolumeFormat + "'");
}

struct DatasetInfo {
  std::string name;
  int rank;
};

herr_t collect_dataset(hid_t group, const char* name, const H5L_info_t* info, void* out) {
  if (info->type != H5L_TYPE_HARD) return 0;  // do not follow soft/external links
  Id ds(H5Dopen2(group, name, H5P_DEFAULT));  // fails (quietly) for groups and types
  if (!ds.valid()) return 0;
  Id space(H5Dget_space(ds.get()));
  int rank = space.valid() ? H5Sget_simple_extent_ndims(space.get()) : -1;
  static_cast<std::vector<DatasetInfo>*>(out)->push_back({std::string("/") + name, rank});
  return 0;
}

std::vector<DatasetInfo> list_datasets(hid_t file) {
  std::vector<DatasetInfo> out;
  H5Lvisit(file, H5_INDEX_NAME, H5_ITER_NATIVE, collect_dataset, &out);
  return out;
}

std::string describe(const std::vector<DatasetInfo>& all) {
  std::string s;
  for (const auto& d : all) s += (s.empty() ? "" : ", ") + d.name + " (" + std::to_string(d.rank) + "-D)";
  return s.empty() ? "none" : s;
}

// "/volume" if present, else the only 3-D dataset.
std::string default_dataset(hid_t file, const std::string& path) {
  if (H5Lexists(file, "volume", H5P_DEFAULT) > 0) return "/volume";
  auto all = list_datasets(file);
  std::vector<std::string> three;
  for (const auto& d : all)
    if (d.rank == 3) three.push_back(d.name);
  require(!three.empty(), path, "no 3-D dataset in the file (datasets: " + describe(all) + ")");
  require(three.size() == 1, path,
          "several 3-D datasets (" + describe(all) + "); name one as " + path + ":/DATASET");
  return three[0];
}

// The file's sample type, and the native memory type HDF5 converts it to (byte order included).
std::pair<Sample, hid_t> sample_type(hid_t ds, const std::string& where) {
  Id type(H5Dget_type(ds));
  require(type.valid(), where, "cannot read the datatype");
  const std::size_t size = H5Tget_size(type.get());
  switch (H5Tget_class(type.get())) {
    case H5T_INTEGER: {
      const bool sign = H5Tget_sign(type.get()) == H5T_SGN_2;
      if (size == 1) return sign ? std::pair{Sample::I8, H5T_NATIVE_INT8} : std::pair{Sample::U8, H5T_NATIVE_UINT8};
      if (size == 2) return sign ? std::pair{Sample::I16, H5T_NATIVE_INT16} : std::pair{Sample::U16, H5T_NATIVE_UINT16};
      if (size == 4) return sign ? std::pair{Sample::I32, H5T_NATIVE_INT32} : std::pair{Sample::U32, H5T_NATIVE_UINT32};
      if (size == 8) return sign ? std::pair{Sample::I64, H5T_NATIVE_INT64} : std::pair{Sample::U64, H5T_NATIVE_UINT64};
      break;
    }
    case H5T_FLOAT:
      if (size == 4) return {Sample::F32, H5T_NATIVE_FLOAT};
      if (size == 8) return {Sample::F64, H5T_NATIVE_DOUBLE};
      break;
    default: break;
  }
  throw InputError(where + ": unsupported datatype of " + std::to_string(size) +
                   "-byte samples (supported: integers of 1-8 bytes, float, double)");
}

// The attribute on the dataset, else on the root group.
std::optional<std::vector<double>> numbers(hid_t ds, hid_t file, const char* name, std::size_t n,
                                           const std::string& where) {
  if (auto v = h5::read_double_attribute(ds, name, n, where)) return v;
  return h5::read_double_attribute(file, name, n, where);
}

Vec3d to_vec(const std::vector<double>& v) { return {v[0], v[1], v[2]}; }

}  // namespace

AnyVolume read_h5_volume(const std::string& path, const std::string& dataset) {
  Id file = h5::open_readonly(path);
  check_volume_format(file.get(), path);
  const std::string name = dataset.empty() ? default_dataset(file.get(), path) : dataset;
  const std::string where = path + ": dataset '" + name + "'";
  Id ds(H5Dopen2(file.get(), name.c_str(), H5P_DEFAULT));
  require(ds.valid(), path, "no dataset '" + name + "' (datasets: " + describe(list_datasets(file.get())) + ")");
  Id space(H5Dget_space(ds.get()));
  int rank = space.valid() ? H5Sget_simple_extent_ndims(space.get()) : -1;
  require(rank >= 0, where, "cannot read the dataspace");
  hsize_t dims[H5S_MAX_RANK] = {};
  H5Sget_simple_extent_dims(space.get(), dims, nullptr);
  if (rank != 3) {
    std::string shape;
    for (int a = 0; a < rank; ++a) shape += (a ? "x" : "") + std::to_string(dims[a]);
    throw InputError(where + ": is " + std::to_string(rank) + "-D (" + shape +
                     "), expected a 3-D dataset with dims [D][H][W]");
  }
  Grid g;
  for (int a = 0; a < 3; ++a) {
    require(dims[2 - a] >= 1 && dims[2 - a] <= hsize_t(INT_MAX), where, "dimensions out of range");
    g.dims[a] = int(dims[2 - a]);
  }
  if (auto s = numbers(ds.get(), file.get(), "spacing", 3, where)) g.spacing = to_vec(*s);
  if (auto o = numbers(ds.get(), file.get(), "origin", 3, where)) g.origin = to_vec(*o);
  double scale = 1.0, offset = 0.0;
  if (auto s = numbers(ds.get(), file.get(), "value_scale", 1, where)) scale = (*s)[0];
  if (auto o = numbers(ds.get(), file.get(), "value_offset", 1, where)) offset = (*o)[0];
  auto [sample, memtype] = sample_type(ds.get(), where);
  auto read = [&, memtype = memtype](unsigned char* dst, std::size_t) {
    require(H5Dread(ds.get(), memtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, dst) >= 0, where,
            "cannot read the data (damaged file or a compression filter this build lacks)");
  };
  // HDF5 converts to native order while reading, so no swapping afterwards.
  return rawio::decode_samples(read, sample, rawio::host_big_endian(), g, scale, offset, where);
}

namespace {

template <class T> hid_t file_type();
template <> hid_t file_type<std::uint8_t>() { return H5T_STD_U8LE; }
template <> hid_t file_type<std::uint16_t>() { return H5T_STD_U16LE; }
template <> hid_t file_type<float>() { return H5T_IEEE_F32LE; }
template <class T> hid_t memory_type();
template <> hid_t memory_type<std::uint8_t>() { return H5T_NATIVE_UINT8; }
template <> hid_t memory_type<std::uint16_t>() { return H5T_NATIVE_UINT16; }
template <> hid_t memory_type<float>() { return H5T_NATIVE_FLOAT; }

void check(bool ok, const std::string& path, const char* what) {
  if (!ok) throw Error(path + ": cannot write HDF5 " + what);
}

template <class T>
void write_dataset(hid_t file, const Volume<T>& v, const std::string& path) {
  const auto& d = v.grid.dims;
  const hsize_t dims[3] = {hsize_t(d[2]), hsize_t(d[1]), hsize_t(d[0])};
  // 64^3 chunks: small enough that reading a sub-block stays cheap, large enough to compress.
  const hsize_t chunk[3] = {std::min<hsize_t>(dims[0], 64), std::min<hsize_t>(dims[1], 64),
                            std::min<hsize_t>(dims[2], 64)};
  Id space(H5Screate_simple(3, dims, nullptr));
  Id dcpl(H5Pcreate(H5P_DATASET_CREATE));
  check(space.valid() && dcpl.valid() && H5Pset_chunk(dcpl.get(), 3, chunk) >= 0 &&
            (sizeof(T) == 1 || H5Pset_shuffle(dcpl.get()) >= 0) && H5Pset_deflate(dcpl.get(), 4) >= 0,
        path, "dataset layout");
  Id ds(H5Dcreate2(file, "volume", file_type<T>(), space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT));
  check(ds.valid() && H5Dwrite(ds.get(), memory_type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data.data()) >= 0,
        path, "dataset '/volume'");
  const Vec3d& s = v.grid.spacing;
  const Vec3d& o = v.grid.origin;
  const double spacing[3] = {s.x, s.y, s.z}, origin[3] = {o.x, o.y, o.z};
  h5::write_double_attribute(ds.get(), "spacing", spacing, 3, path);
  h5::write_double_attribute(ds.get(), "origin", origin, 3, path);
  h5::write_double_attribute(ds.get(), "value_scale", &v.value_scale, 1, path);
  h5::write_double_attribute(ds.get(), "value_offset", &v.value_offset, 1, path);
}

}  // namespace

void write_h5_volume(const AnyVolume& v, const std::string& path, const ArtifactInfo& info) {
  h5::quiet();
  AtomicPath ap(path);
  {
    Id file(H5Fcreate(ap.temp().c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT));
    check(file.valid(), path, "file (cannot create it)");
    std::visit([&](const auto& x) { write_dataset(file.get(), x, path); }, v);
    ArtifactInfo a = info;
    a.format = kVolumeFormat;
    write_artifact_attributes(file.get(), a);
    // Flush explicitly: closing through H5Idec_ref would hide a failed final write.
    check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL) >= 0, path, "file (flush failed)");
  }
  ap.commit();
}

}  // namespace hpv
