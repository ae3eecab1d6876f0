#include "artifact.h"

#include <sys/stat.h>

#include <cerrno>
#include <cstring>
#include <ctime>

#include "core/error.h"

namespace hpv {
namespace h5 {

void quiet() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

void Id::reset() {
  if (id_ >= 0) H5Idec_ref(id_);
  id_ = -1;
}

Id open_readonly(const std::string& path) {
  quiet();
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw InputError(path + ": cannot open: " + std::strerror(errno));
  // H5Fis_hdf5 answers < 0 for unreadable files and 0 for anything without an HDF5 superblock.
  if (H5Fis_hdf5(path.c_str()) <= 0) throw InputError(path + ": not an HDF5 file");
  Id file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT));
  if (!file.valid()) throw InputError(path + ": cannot open as HDF5 (damaged or locked file)");
  return file;
}

bool has_attribute(hid_t obj, const char* name) { return H5Aexists(obj, name) > 0; }

std::optional<std::string> read_string_attribute(hid_t obj, const char* name, const std::string& where) {
  if (!has_attribute(obj, name)) return std::nullopt;
  const std::string bad = std::string("attribute '") + name + "' ";
  Id attr(H5Aopen(obj, name, H5P_DEFAULT));
  Id type(attr.valid() ? H5Aget_type(attr.get()) : -1);
  Id space(attr.valid() ? H5Aget_space(attr.get()) : -1);
  require(type.valid() && space.valid(), where, bad + "cannot be read");
  require(H5Tget_class(type.get()) == H5T_STRING, where, bad + "is not a string");
  require(H5Sget_simple_extent_npoints(space.get()) == 1, where, bad + "is not a single string");
  Id mem(H5Tcopy(H5T_C_S1));
  H5Tset_cset(mem.get(), H5Tget_cset(type.get()));
  if (H5Tis_variable_str(type.get()) > 0) {
    H5Tset_size(mem.get(), H5T_VARIABLE);
    char* s = nullptr;
    require(H5Aread(attr.get(), mem.get(), &s) >= 0, where, bad + "cannot be read");
    std::string out = s ? s : "";
    H5free_memory(s);
    return out;
  }
  std::size_t n = H5Tget_size(type.get());
  std::vector<char> buf(n + 1, '\0');
  H5Tset_size(mem.get(), n);
  require(H5Aread(attr.get(), mem.get(), buf.data()) >= 0, where, bad + "cannot be read");
  return std::string(buf.data(), ::strnlen(buf.data(), n));
}

std::optional<std::vector<double>> read_double_attribute(hid_t obj, const char* name, std::size_t n,
                                                         const std::string& where) {
  if (!has_attribute(obj, name)) return std::nullopt;
  const std::string bad = std::string("attribute '") + name + "' ";
  Id attr(H5Aopen(obj, name, H5P_DEFAULT));
  Id type(attr.valid() ? H5Aget_type(attr.get()) : -1);
  Id space(attr.valid() ? H5Aget_space(attr.get()) : -1);
  require(type.valid() && space.valid(), where, bad + "cannot be read");
  H5T_class_t cls = H5Tget_class(type.get());
  require(cls == H5T_INTEGER || cls == H5T_FLOAT, where, bad + "is not numeric");
  require(H5Sget_simple_extent_npoints(space.get()) == hssize_t(n), where,
          bad + "must hold " + std::to_string(n) + (n == 1 ? " number" : " numbers"));
  std::vector<double> v(n);
  require(H5Aread(attr.get(), H5T_NATIVE_DOUBLE, v.data()) >= 0, where, bad + "cannot be read");
  return v;
}

namespace {
// Removes an existing attribute so that writing replaces it (H5Acreate fails on a duplicate).
void drop_attribute(hid_t obj, const char* name) {
  if (has_attribute(obj, name)) H5Adelete(obj, name);
}
void check_write(bool ok, const std::string& where, const char* name) {
  if (!ok) throw Error(where + ": cannot write HDF5 attribute '" + name + "'");
}
}  // namespace

void write_string_attribute(hid_t obj, const char* name, const std::string& value, const std::string& where) {
  drop_attribute(obj, name);
  Id type(H5Tcopy(H5T_C_S1));
  check_write(type.valid() && H5Tset_size(type.get(), H5T_VARIABLE) >= 0 &&
                  H5Tset_cset(type.get(), H5T_CSET_UTF8) >= 0,
              where, name);
  Id space(H5Screate(H5S_SCALAR));
  Id attr(H5Acreate2(obj, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT));
  const char* p = value.c_str();
  check_write(attr.valid() && H5Awrite(attr.get(), type.get(), &p) >= 0, where, name);
}

void write_double_attribute(hid_t obj, const char* name, const double* values, std::size_t n,
                            const std::string& where) {
  drop_attribute(obj, name);
  hsize_t len = n;
  Id space(n == 1 ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &len, nullptr));
  Id attr(H5Acreate2(obj, name, H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT));
  check_write(attr.valid() && H5Awrite(attr.get(), H5T_NATIVE_DOUBLE, values) >= 0, where, name);
}

}  // namespace h5

std::string utc_timestamp() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

namespace {

// The name HDF5 gives an open file, for error messages.
std::string file_name(hid_t file_id) {
  ssize_t n = H5Fget_name(file_id, nullptr, 0);
  if (n <= 0) return "HDF5 file";
  std::string s(std::size_t(n) + 1, '\0');
  H5Fget_name(file_id, s.data(), s.size());
  s.resize(std::size_t(n));
  return s;
}

nlohmann::json parse_json_attribute(const std::string& text, const char* name, const std::string& path) {
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception&) {
    throw InputError(path + ": attribute '" + name + "' is not valid JSON");
  }
}

}  // namespace

void write_artifact_attributes(hid_t file_id, const ArtifactInfo& info) {
  const std::string where = file_name(file_id);
  nlohmann::json inputs = info.inputs;
  h5::write_string_attribute(file_id, "hpvkit_format", info.format, where);
  h5::write_string_attribute(file_id, "hpvkit_version", HPV_VERSION, where);
  h5::write_string_attribute(file_id, "tool", info.tool, where);
  h5::write_string_attribute(file_id, "parameters", info.parameters.dump(), where);
  h5::write_string_attribute(file_id, "inputs", inputs.dump(), where);
  h5::write_string_attribute(file_id, "created_utc", utc_timestamp(), where);
}

ArtifactInfo read_artifact_attributes(hid_t file_id, const std::string& path) {
  ArtifactInfo info;
  auto format = h5::read_string_attribute(file_id, "hpvkit_format", path);
  require(format.has_value(), path, "not an hpvkit artifact (no 'hpvkit_format' attribute)");
  info.format = *format;
  info.version = h5::read_string_attribute(file_id, "hpvkit_version", path).value_or("");
  info.tool = h5::read_string_attribute(file_id, "tool", path).value_or("");
  info.created_utc = h5::read_string_attribute(file_id, "created_utc", path).value_or("");
  if (auto p = h5::read_string_attribute(file_id, "parameters", path))
    info.parameters = parse_json_attribute(*p, "parameters", path);
  if (auto in = h5::read_string_attribute(file_id, "inputs", path)) {
    nlohmann::json j = parse_json_attribute(*in, "inputs", path);
    require(j.is_array(), path, "attribute 'inputs' is not a JSON array");
    for (const auto& e : j) {
      require(e.is_string(), path, "attribute 'inputs' must list strings");
      info.inputs.push_back(e.get<std::string>());
    }
  }
  return info;
}

ArtifactInfo read_artifact_attributes(const std::string& path) {
  h5::Id file = h5::open_readonly(path);
  return read_artifact_attributes(file.get(), path);
}

void require_artifact_format(const std::string& path, const std::string& expected) {
  ArtifactInfo info = read_artifact_attributes(path);
  require(info.format == expected, path, "is a '" + info.format + "' artifact, expected '" + expected + "'");
}

}  // namespace hpv
