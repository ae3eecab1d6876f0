#include "vdi/vdi_io.h"

#include <climits>
#include <cmath>

#include "core/error.h"
#include "io/atomic_file.h"
#include "vdi/half.h"

namespace hpv {
namespace {

using h5::Id;

void check(bool ok, const std::string& path, const std::string& what) {
  if (!ok) throw Error(path + ": cannot write HDF5 " + what);
}

// IEEE binary16 as an HDF5 float type (h5py builds its float16 the same way).
Id half_type() {
  Id t(H5Tcopy(H5T_IEEE_F32LE));
  if (!t.valid() || H5Tset_fields(t.get(), 15, 10, 5, 0, 10) < 0 || H5Tset_size(t.get(), 2) < 0 ||
      H5Tset_ebias(t.get(), 15) < 0)
    throw Error("HDF5: cannot define the binary16 float type");
  return t;
}

bool is_half_type(hid_t t) {
  if (H5Tget_class(t) != H5T_FLOAT || H5Tget_size(t) != 2) return false;
  std::size_t spos = 0, epos = 0, esize = 0, mpos = 0, msize = 0;
  H5Tget_fields(t, &spos, &epos, &esize, &mpos, &msize);
  return spos == 15 && epos == 10 && esize == 5 && mpos == 0 && msize == 10 && H5Tget_ebias(t) == 15;
}

void write_int_array_attribute(hid_t obj, const char* name, const int* values, hsize_t n, const std::string& where) {
  if (h5::has_attribute(obj, name)) H5Adelete(obj, name);
  Id space(H5Screate_simple(1, &n, nullptr));
  Id attr(H5Acreate2(obj, name, H5T_STD_I32LE, space.get(), H5P_DEFAULT, H5P_DEFAULT));
  check(attr.valid() && H5Awrite(attr.get(), H5T_NATIVE_INT, values) >= 0, where,
        std::string("attribute '") + name + "'");
}

// A contiguous dataset of `rank` dims holding `data` (which may be empty).
void write_dataset(hid_t file, const char* name, hid_t file_type, hid_t mem_type, int rank, const hsize_t* dims,
                   const void* data, const std::string& path) {
  Id space(H5Screate_simple(rank, dims, nullptr));
  Id ds(space.valid() ? H5Dcreate2(file, name, file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT) : -1);
  check(ds.valid(), path, std::string("dataset '/") + name + "'");
  hsize_t n = 1;
  for (int r = 0; r < rank; ++r) n *= dims[r];
  if (n) check(H5Dwrite(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) >= 0, path,
               std::string("dataset '/") + name + "'");
}

std::vector<std::uint16_t> encode_rgba_half(const std::vector<Supersegment>& segs) {
  std::vector<std::uint16_t> out(segs.size() * 4);
  for (std::size_t i = 0; i < segs.size(); ++i) {
    out[4 * i + 0] = float_to_half(segs[i].r);
    out[4 * i + 1] = float_to_half(segs[i].g);
    out[4 * i + 2] = float_to_half(segs[i].b);
    out[4 * i + 3] = opacity_to_half(segs[i].a);
  }
  return out;
}

}  // namespace

std::uint16_t opacity_to_half(float a) {
  std::uint16_t h = float_to_half(a);
  return (a > 0 && h == 0) ? std::uint16_t(1) : h;
}

void write_vdi(const Vdi& v, const std::string& path, const ArtifactInfo& info) {
  validate_vdi(v, "VDI to write");
  h5::quiet();
  AtomicPath ap(path);
  {
    Id file(H5Fcreate(ap.temp().c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT));
    check(file.valid(), path, "file (cannot create it)");
    const hsize_t grid[2] = {hsize_t(v.camera.height), hsize_t(v.camera.width)};
    write_dataset(file.get(), "offsets", H5T_STD_U64LE, H5T_NATIVE_UINT64, 2, grid, v.offsets.data(), path);
    write_dataset(file.get(), "counts", H5T_STD_U32LE, H5T_NATIVE_UINT32, 2, grid, v.counts.data(), path);
    const hsize_t S = v.segments.size();
    std::vector<float> depth(S * 2), rgba(v.half ? 0 : S * 4);
    for (std::size_t i = 0; i < S; ++i) {
      const Supersegment& s = v.segments[i];
      depth[2 * i] = s.t_front;
      depth[2 * i + 1] = s.t_back;
      if (!v.half) {
        rgba[4 * i] = s.r;
        rgba[4 * i + 1] = s.g;
        rgba[4 * i + 2] = s.b;
        rgba[4 * i + 3] = s.a;
      }
    }
    const hsize_t ddims[2] = {S, 2}, cdims[2] = {S, 4};
    write_dataset(file.get(), "depth", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, 2, ddims, depth.data(), path);
    if (v.half) {
      const Id ht = half_type();
      const std::vector<std::uint16_t> bits = encode_rgba_half(v.segments);
      // Memory type = file type: HDF5 copies our bits unconverted.
      write_dataset(file.get(), "rgba", ht.get(), ht.get(), 2, cdims, bits.data(), path);
    } else {
      write_dataset(file.get(), "rgba", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, 2, cdims, rgba.data(), path);
    }

    ArtifactInfo a = info;
    a.format = kVdiFormat;
    if (!a.parameters.is_object()) a.parameters = nlohmann::json::object();
    for (auto it = v.parameters.begin(); it != v.parameters.end(); ++it)
      if (!a.parameters.contains(it.key())) a.parameters[it.key()] = it.value();
    write_artifact_attributes(file.get(), a);
    h5::write_string_attribute(file.get(), "camera", camera_to_json(v.camera), path);
    const int size[2] = {v.camera.width, v.camera.height};
    write_int_array_attribute(file.get(), "image_size", size, 2, path);
    const double bmin[3] = {v.box_min.x, v.box_min.y, v.box_min.z}, bmax[3] = {v.box_max.x, v.box_max.y, v.box_max.z};
    h5::write_double_attribute(file.get(), "box_min", bmin, 3, path);
    h5::write_double_attribute(file.get(), "box_max", bmax, 3, path);
    h5::write_string_attribute(file.get(), "rgba_encoding", v.half ? "binary16" : "float32", path);
    // Flush explicitly: closing through H5Idec_ref would hide a failed final write.
    check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL) >= 0, path, "file (flush failed)");
  }
  ap.commit();
}

namespace {

// Opens dataset `name`, checks its rank, returns its dims; InputError naming the dataset.
Id open_dataset(hid_t file, const char* name, int rank, hsize_t* dims, const std::string& path) {
  const std::string where = path + ": dataset '/" + name + "'";
  require(H5Lexists(file, name, H5P_DEFAULT) > 0, path, std::string("no dataset '/") + name + "'");
  Id ds(H5Dopen2(file, name, H5P_DEFAULT));
  require(ds.valid(), where, "cannot be opened");
  Id space(H5Dget_space(ds.get()));
  require(space.valid() && H5Sget_simple_extent_ndims(space.get()) == rank, where,
          "must be " + std::to_string(rank) + "-D");
  H5Sget_simple_extent_dims(space.get(), dims, nullptr);
  return ds;
}

void require_type(hid_t ds, H5T_class_t cls, std::size_t size, bool is_unsigned, const std::string& where,
                  const std::string& what) {
  Id t(H5Dget_type(ds));
  bool ok = t.valid() && H5Tget_class(t.get()) == cls && H5Tget_size(t.get()) == size;
  if (ok && cls == H5T_INTEGER) ok = (H5Tget_sign(t.get()) == H5T_SGN_NONE) == is_unsigned;
  require(ok, where, "must hold " + what);
}

void read_all(hid_t ds, hid_t mem_type, void* out, std::size_t n, const std::string& where) {
  if (n == 0) return;
  require(H5Dread(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out) >= 0, where,
          "cannot read the data (damaged or truncated file)");
}

}  // namespace

Vdi read_vdi(const std::string& path) {
  require_artifact_format(path, kVdiFormat);
  Id file = h5::open_readonly(path);
  const ArtifactInfo info = read_artifact_attributes(file.get(), path);
  Vdi v;
  v.parameters = info.parameters;

  auto cam_json = h5::read_string_attribute(file.get(), "camera", path);
  require(cam_json.has_value(), path, "missing attribute 'camera'");
  v.camera = parse_camera(*cam_json, path + ": attribute 'camera'");
  auto size = h5::read_double_attribute(file.get(), "image_size", 2, path);
  require(size.has_value(), path, "missing attribute 'image_size'");
  require((*size)[0] == v.camera.width && (*size)[1] == v.camera.height, path,
          "attribute 'image_size' disagrees with the camera's width and height");
  auto bmin = h5::read_double_attribute(file.get(), "box_min", 3, path);
  auto bmax = h5::read_double_attribute(file.get(), "box_max", 3, path);
  require(bmin.has_value() && bmax.has_value(), path, "missing attribute 'box_min' or 'box_max'");
  v.box_min = Vec3d((*bmin)[0], (*bmin)[1], (*bmin)[2]);
  v.box_max = Vec3d((*bmax)[0], (*bmax)[1], (*bmax)[2]);
  auto enc = h5::read_string_attribute(file.get(), "rgba_encoding", path);
  require(enc && (*enc == "float32" || *enc == "binary16"), path,
          "attribute 'rgba_encoding' must be \"float32\" or \"binary16\"");
  v.half = *enc == "binary16";

  const std::size_t H = std::size_t(v.camera.height), W = std::size_t(v.camera.width);
  hsize_t dims[2] = {0, 0};
  Id off = open_dataset(file.get(), "offsets", 2, dims, path);
  require(dims[0] == H && dims[1] == W, path + ": dataset '/offsets'", "must be [height][width] of the camera");
  require_type(off.get(), H5T_INTEGER, 8, true, path + ": dataset '/offsets'", "unsigned 64-bit integers");
  Id cnt = open_dataset(file.get(), "counts", 2, dims, path);
  require(dims[0] == H && dims[1] == W, path + ": dataset '/counts'", "must be [height][width] of the camera");
  require_type(cnt.get(), H5T_INTEGER, 4, true, path + ": dataset '/counts'", "unsigned 32-bit integers");
  Id dep = open_dataset(file.get(), "depth", 2, dims, path);
  const hsize_t S = dims[0];
  require(dims[1] == 2, path + ": dataset '/depth'", "must be [S][2] (front, back)");
  require_type(dep.get(), H5T_FLOAT, 4, false, path + ": dataset '/depth'", "32-bit floats");
  Id col = open_dataset(file.get(), "rgba", 2, dims, path);
  require(dims[0] == S && dims[1] == 4, path + ": dataset '/rgba'", "must be [S][4] with S as in '/depth'");
  {
    Id t(H5Dget_type(col.get()));
    const bool ok = v.half ? is_half_type(t.get())
                           : H5Tget_class(t.get()) == H5T_FLOAT && H5Tget_size(t.get()) == 4;
    require(ok, path + ": dataset '/rgba'", v.half ? "must hold IEEE binary16 floats" : "must hold 32-bit floats");
  }
  // A damaged header could claim absurd sizes: the arrays must fit in the file (uncompressed).
  hsize_t file_bytes = 0;
  require(H5Fget_filesize(file.get(), &file_bytes) >= 0, path, "cannot determine the file size");
  const double need = double(H) * double(W) * 12.0 + double(S) * (8.0 + (v.half ? 8.0 : 16.0));
  require(need <= double(file_bytes), path,
          "datasets claim " + std::to_string(std::uint64_t(need)) + " bytes but the file has only " +
              std::to_string(file_bytes) + " (truncated or damaged)");

  v.offsets.resize(H * W);
  v.counts.resize(H * W);
  read_all(off.get(), H5T_NATIVE_UINT64, v.offsets.data(), H * W, path + ": dataset '/offsets'");
  read_all(cnt.get(), H5T_NATIVE_UINT32, v.counts.data(), H * W, path + ": dataset '/counts'");
  std::vector<float> depth(S * 2);
  read_all(dep.get(), H5T_NATIVE_FLOAT, depth.data(), depth.size(), path + ": dataset '/depth'");
  v.segments.resize(S);
  if (v.half) {
    std::vector<std::uint16_t> bits(S * 4);
    const Id ht = half_type();
    read_all(col.get(), ht.get(), bits.data(), bits.size(), path + ": dataset '/rgba'");
    for (std::size_t i = 0; i < S; ++i) {
      v.segments[i].r = half_to_float(bits[4 * i]);
      v.segments[i].g = half_to_float(bits[4 * i + 1]);
      v.segments[i].b = half_to_float(bits[4 * i + 2]);
      v.segments[i].a = half_to_float(bits[4 * i + 3]);
    }
  } else {
    std::vector<float> rgba(S * 4);
    read_all(col.get(), H5T_NATIVE_FLOAT, rgba.data(), rgba.size(), path + ": dataset '/rgba'");
    for (std::size_t i = 0; i < S; ++i) {
      v.segments[i].r = rgba[4 * i];
      v.segments[i].g = rgba[4 * i + 1];
      v.segments[i].b = rgba[4 * i + 2];
      v.segments[i].a = rgba[4 * i + 3];
    }
  }
  for (std::size_t i = 0; i < S; ++i) {
    v.segments[i].t_front = depth[2 * i];
    v.segments[i].t_back = depth[2 * i + 1];
  }
  validate_vdi(v, path);
  return v;
}

}  // namespace hpv
