// HDF5 files of integrated leap volumes (hpvkit.leapvolume/1):
//   /leap   u16 dataset, dims [D][H][W] (x fastest as in memory), chunked (64^3), shuffle +
//           deflate; attributes spacing, origin (3 doubles, x,y,z), quant_scale, quant_offset,
//           min_value, max_value, leap_unit, range (doubles) and guard (int32)
//   root    the artifact attributes of artifact.h (hpvkit_format, hpvkit_version, tool,
//           parameters, inputs, created_utc) and "stats" (JSON string)
#include <omp.h>
#include <zlib.h>

#include <algorithm>
#include <chrono>
#include <climits>
#include <cmath>

#include "core/error.h"
#include "io/atomic_file.h"
#include "leap/leap_volume.h"

namespace hpv {
namespace {

using h5::Id;
constexpr const char* kDataset = "leap";

void check(bool ok, const std::string& path, const std::string& what) {
  if (!ok) throw Error(path + ": cannot write HDF5 " + what);
}

void write_int_attribute(hid_t obj, const char* name, int value, const std::string& where) {
  if (h5::has_attribute(obj, name)) H5Adelete(obj, name);
  Id space(H5Screate(H5S_SCALAR));
  Id attr(H5Acreate2(obj, name, H5T_STD_I32LE, space.get(), H5P_DEFAULT, H5P_DEFAULT));
  check(attr.valid() && H5Awrite(attr.get(), H5T_NATIVE_INT, &value) >= 0, where,
        std::string("attribute '") + name + "'");
}

void write_number(hid_t obj, const char* name, double x, const std::string& where) {
  h5::write_double_attribute(obj, name, &x, 1, where);
}

// Writes the dataset chunk by chunk with H5Dwrite_chunk, compressing in parallel: HDF5's own
// filter pipeline runs on one thread, and deflate is most of the writing time. Each chunk goes
// through the dataset's filters by hand, exactly as HDF5 would apply them: shuffle (the low bytes
// of all elements, then the high bytes; little-endian file order) and deflate (a zlib stream,
// compress2). Edge chunks are stored full-size, padded with zeros, as HDF5 stores them. Batches of
// chunks keep the extra memory small.
void write_chunks(hid_t ds, const LeapVolume& lv, const hsize_t chunk[3], const std::string& path) {
  const auto& d = lv.grid.dims;
  const int cz = int(chunk[0]), cy = int(chunk[1]), cx = int(chunk[2]);
  const int gz = (d[2] + cz - 1) / cz, gy = (d[1] + cy - 1) / cy, gx = (d[0] + cx - 1) / cx;
  const long nchunks = long(gz) * gy * gx;
  const std::size_t elems = std::size_t(cz) * cy * cx, bytes = 2 * elems;
  const int threads = omp_get_max_threads();
  const long batch = 4L * threads;
  struct Packed {
    std::vector<unsigned char> data;
    uLongf size = 0;
    int status = Z_OK;
  };
  std::vector<Packed> out(std::size_t(std::min(batch, nchunks)));
  for (long first = 0; first < nchunks; first += batch) {
    const long count = std::min(batch, nchunks - first);
#pragma omp parallel num_threads(threads)
    {
      std::vector<unsigned char> shuffled(bytes);
#pragma omp for schedule(dynamic, 1)
      for (long c = 0; c < count; ++c) {
        const long id = first + c;
        const int z0 = int(id / (long(gy) * gx)) * cz, y0 = int((id / gx) % gy) * cy, x0 = int(id % gx) * cx;
        std::fill(shuffled.begin(), shuffled.end(), 0);
        std::size_t runs = 0;  // x-neighbours with equal values
        for (int z = z0; z < std::min(z0 + cz, d[2]); ++z)
          for (int y = y0; y < std::min(y0 + cy, d[1]); ++y) {
            const std::uint16_t* src = lv.data.data() + (std::size_t(z) * d[1] + y) * d[0];
            const std::size_t e0 = (std::size_t(z - z0) * cy + (y - y0)) * cx;
            for (int x = x0; x < std::min(x0 + cx, d[0]); ++x) {
              const std::uint16_t v = src[x];
              runs += x > x0 && v == src[x - 1];
              shuffled[e0 + (x - x0)] = static_cast<unsigned char>(v & 0xFF);
              shuffled[elems + e0 + (x - x0)] = static_cast<unsigned char>(v >> 8);
            }
          }
        // Smooth chunks (leap and guard voxels: long runs and repeats) compress best with
        // ordinary deflate at level 1; noisy density chunks smaller and about twice as fast with
        // run-length matching only (Z_RLE). Both are plain zlib streams.
        const bool smooth = runs * 4 >= elems;
        Packed& p = out[std::size_t(c)];
        p.data.resize(compressBound(uLong(bytes)));
        z_stream zs{};
        p.status = deflateInit2(&zs, 1, Z_DEFLATED, 15, 8, smooth ? Z_DEFAULT_STRATEGY : Z_RLE);
        if (p.status == Z_OK) {
          zs.next_in = shuffled.data();
          zs.avail_in = uInt(bytes);
          zs.next_out = p.data.data();
          zs.avail_out = uInt(p.data.size());
          p.status = deflate(&zs, Z_FINISH) == Z_STREAM_END ? Z_OK : Z_BUF_ERROR;
          p.size = uLongf(zs.total_out);
          deflateEnd(&zs);
        }
      }
    }
    for (long c = 0; c < count; ++c) {
      const long id = first + c;
      const hsize_t offset[3] = {hsize_t(id / (long(gy) * gx)) * cz, hsize_t((id / gx) % gy) * cy,
                                 hsize_t(id % gx) * cx};
      const Packed& p = out[std::size_t(c)];
      check(p.status == Z_OK, path, "chunk (deflate failed)");
      check(H5Dwrite_chunk(ds, H5P_DEFAULT, 0, offset, std::size_t(p.size), p.data.data()) >= 0, path,
            "chunk of dataset '/leap'");
    }
  }
}

}  // namespace

void write_leap_volume(const LeapVolume& lv, const std::string& path, const ArtifactInfo& info) {
  lv.grid.validate(path);
  if (lv.data.size() != lv.grid.voxel_count())
    throw Error(path + ": leap volume holds " + std::to_string(lv.data.size()) + " voxels, its grid " +
                std::to_string(lv.grid.voxel_count()));
  const auto t0 = std::chrono::steady_clock::now();
  h5::quiet();
  AtomicPath ap(path);
  {
    Id file(H5Fcreate(ap.temp().c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT));
    check(file.valid(), path, "file (cannot create it)");
    const auto& d = lv.grid.dims;
    const hsize_t dims[3] = {hsize_t(d[2]), hsize_t(d[1]), hsize_t(d[0])};
    const hsize_t chunk[3] = {std::min<hsize_t>(dims[0], 64), std::min<hsize_t>(dims[1], 64),
                              std::min<hsize_t>(dims[2], 64)};
    Id space(H5Screate_simple(3, dims, nullptr));
    Id dcpl(H5Pcreate(H5P_DATASET_CREATE));
    check(space.valid() && dcpl.valid() && H5Pset_chunk(dcpl.get(), 3, chunk) >= 0 && H5Pset_shuffle(dcpl.get()) >= 0 &&
              H5Pset_deflate(dcpl.get(), 1) >= 0,
          path, "dataset layout");
    Id ds(H5Dcreate2(file.get(), kDataset, H5T_STD_U16LE, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT));
    check(ds.valid(), path, "dataset '/leap'");
    write_chunks(ds.get(), lv, chunk, path);
    const Vec3d& s = lv.grid.spacing;
    const Vec3d& o = lv.grid.origin;
    const double spacing[3] = {s.x, s.y, s.z}, origin[3] = {o.x, o.y, o.z};
    h5::write_double_attribute(ds.get(), "spacing", spacing, 3, path);
    h5::write_double_attribute(ds.get(), "origin", origin, 3, path);
    write_number(ds.get(), "quant_scale", lv.quant_scale, path);
    write_number(ds.get(), "quant_offset", lv.quant_offset, path);
    write_number(ds.get(), "min_value", lv.min_value, path);
    write_number(ds.get(), "max_value", lv.max_value, path);
    write_number(ds.get(), "leap_unit", lv.leap_unit, path);
    write_number(ds.get(), "range", lv.range, path);
    write_int_attribute(ds.get(), "guard", lv.guard, path);
    ArtifactInfo a = info;
    a.format = kLeapFormat;
    if (a.parameters.is_null() || a.parameters.empty()) a.parameters = lv.parameters;
    write_artifact_attributes(file.get(), a);
    nlohmann::json stats = lv.stats.is_object() ? lv.stats : nlohmann::json::object();
    stats["seconds"]["write"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    h5::write_string_attribute(file.get(), "stats", stats.dump(), path);
    // Flush explicitly: closing through H5Idec_ref would hide a failed final write.
    check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL) >= 0, path, "file (flush failed)");
  }
  ap.commit();
}

namespace {

double required_number(hid_t ds, const char* name, const std::string& where) {
  auto v = h5::read_double_attribute(ds, name, 1, where);
  require(v.has_value(), where, std::string("missing attribute '") + name + "'");
  require(std::isfinite((*v)[0]), where, std::string("attribute '") + name + "' is not finite");
  return (*v)[0];
}

Vec3d required_vec(hid_t ds, const char* name, const std::string& where) {
  auto v = h5::read_double_attribute(ds, name, 3, where);
  require(v.has_value(), where, std::string("missing attribute '") + name + "'");
  return {(*v)[0], (*v)[1], (*v)[2]};
}

}  // namespace

LeapVolume read_leap_volume(const std::string& path) {
  require_artifact_format(path, kLeapFormat);
  Id file = h5::open_readonly(path);
  const ArtifactInfo info = read_artifact_attributes(file.get(), path);
  const std::string where = path + ": dataset '/leap'";
  require(H5Lexists(file.get(), kDataset, H5P_DEFAULT) > 0, path, "no dataset '/leap'");
  Id ds(H5Dopen2(file.get(), kDataset, H5P_DEFAULT));
  require(ds.valid(), where, "cannot be opened");
  Id type(H5Dget_type(ds.get()));
  require(type.valid() && H5Tget_class(type.get()) == H5T_INTEGER && H5Tget_size(type.get()) == 2 &&
              H5Tget_sign(type.get()) == H5T_SGN_NONE,
          where, "must hold unsigned 16-bit integers");
  Id space(H5Dget_space(ds.get()));
  require(space.valid() && H5Sget_simple_extent_ndims(space.get()) == 3, where, "must be 3-D ([D][H][W])");
  hsize_t dims[3] = {};
  H5Sget_simple_extent_dims(space.get(), dims, nullptr);

  LeapVolume lv;
  for (int a = 0; a < 3; ++a) {
    require(dims[2 - a] >= 1 && dims[2 - a] <= hsize_t(INT_MAX), where, "dimensions out of range");
    lv.grid.dims[a] = int(dims[2 - a]);
  }
  lv.grid.spacing = required_vec(ds.get(), "spacing", where);
  lv.grid.origin = required_vec(ds.get(), "origin", where);
  lv.grid.validate(where);
  lv.quant_scale = required_number(ds.get(), "quant_scale", where);
  lv.quant_offset = required_number(ds.get(), "quant_offset", where);
  lv.min_value = required_number(ds.get(), "min_value", where);
  lv.max_value = required_number(ds.get(), "max_value", where);
  lv.leap_unit = required_number(ds.get(), "leap_unit", where);
  lv.range = required_number(ds.get(), "range", where);
  const double guard = required_number(ds.get(), "guard", where);
  require(lv.quant_scale > 0, where, "attribute 'quant_scale' must be > 0");
  require(lv.min_value <= lv.max_value, where, "attribute 'min_value' exceeds 'max_value'");
  require(lv.leap_unit > 0, where, "attribute 'leap_unit' must be > 0");
  require(lv.range >= 0 && lv.range <= 1, where, "attribute 'range' must be in [0, 1]");
  require(guard == std::floor(guard) && guard >= 1 && guard <= 64, where,
          "attribute 'guard' must be an integer in [1, 64]");
  lv.guard = int(guard);
  lv.parameters = info.parameters;
  if (auto st = h5::read_string_attribute(file.get(), "stats", path)) {
    try {
      lv.stats = nlohmann::json::parse(*st);
    } catch (const nlohmann::json::exception&) {
      throw InputError(path + ": attribute 'stats' is not valid JSON");
    }
  }
  lv.data.resize(lv.grid.voxel_count());
  require(H5Dread(ds.get(), H5T_NATIVE_UINT16, H5S_ALL, H5S_ALL, H5P_DEFAULT, lv.data.data()) >= 0, where,
          "cannot read the data (damaged file or a compression filter this build lacks)");
  return lv;
}

}  // namespace hpv
