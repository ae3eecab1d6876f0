// HDF5 artifact conventions shared by every tool: the root group of an artifact carries
//   hpvkit_format   e.g. "hpvkit.volume/1" (what the file holds, and its layout version)
//   hpvkit_version  the hpvkit version that wrote it (HPV_VERSION)
//   tool            the tool that wrote it
//   parameters      the tool's parameters as a JSON object (string attribute)
//   inputs          the input paths/specs as a JSON array (string attribute)
//   created_utc     ISO 8601 time of writing, e.g. "2024-05-01T12:00:00Z"
// All are scalar variable-length UTF-8 strings (what h5py writes for a Python str); readers
// also accept fixed-length strings.
#pragma once
#include <hdf5.h>

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace hpv {

struct ArtifactInfo {
  std::string format;
  std::string tool;
  nlohmann::json parameters = nlohmann::json::object();
  std::vector<std::string> inputs;
  // Filled by read_artifact_attributes; writers ignore them and record the current values.
  std::string version;
  std::string created_utc;
};

// Writes the root attributes above on an open HDF5 file (replacing existing ones).
// Throws hpv::Error if HDF5 refuses.
void write_artifact_attributes(hid_t file_id, const ArtifactInfo& info);

// Reads them back. Throws InputError("<path>: ...") if the file cannot be opened, is not HDF5,
// lacks hpvkit_format, or holds malformed parameters/inputs JSON.
ArtifactInfo read_artifact_attributes(const std::string& path);
ArtifactInfo read_artifact_attributes(hid_t file_id, const std::string& path);

// Throws InputError("<path>: is a '<found>' artifact, expected '<expected>'") on a mismatch
// (and the errors of read_artifact_attributes).
void require_artifact_format(const std::string& path, const std::string& expected);

// The current time as "YYYY-MM-DDThh:mm:ssZ" (what created_utc holds).
std::string utc_timestamp();

// Small HDF5 C-API helpers used by the artifact and volume code.
namespace h5 {

// Turns off HDF5's automatic error-stack printing on this thread; every call's result is
// checked by us instead.
void quiet();

// Owns any HDF5 identifier (file, group, dataset, attribute, dataspace, type, property list)
// and releases it with H5Idec_ref, which works for every identifier kind.
class Id {
 public:
  Id() = default;
  explicit Id(hid_t id) : id_(id) {}
  ~Id() { reset(); }
  Id(Id&& o) noexcept : id_(o.id_) { o.id_ = -1; }
  Id& operator=(Id&& o) noexcept {
    if (this != &o) { reset(); id_ = o.id_; o.id_ = -1; }
    return *this;
  }
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  void reset();

 private:
  hid_t id_ = -1;
};

// Opens an existing file read-only; InputError "<path>: cannot open: <strerror>" if it does
// not exist or is unreadable, "<path>: not an HDF5 file" if it is something else.
Id open_readonly(const std::string& path);

bool has_attribute(hid_t obj, const char* name);
// nullopt if absent; InputError naming `where` if present but not a scalar string.
std::optional<std::string> read_string_attribute(hid_t obj, const char* name, const std::string& where);
// nullopt if absent; InputError naming `where` unless it holds exactly n numbers.
std::optional<std::vector<double>> read_double_attribute(hid_t obj, const char* name, std::size_t n,
                                                         const std::string& where);
// Create or replace; throw hpv::Error naming `where` on failure.
void write_string_attribute(hid_t obj, const char* name, const std::string& value, const std::string& where);
void write_double_attribute(hid_t obj, const char* name, const double* values, std::size_t n,
                            const std::string& where);

}  // namespace h5
}  // namespace hpv
