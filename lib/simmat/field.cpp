// load_field: dispatch on the input spec, then the checks every field must pass.
#include "simmat/field.h"

#include "io/atomic_file.h"

namespace hpv::simmat {

namespace {

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// "f.h5:/data" -> ("f.h5", "/data").
std::pair<std::string, std::string> split_dataset(const std::string& spec) {
  for (const char* ext : {".h5:", ".hdf5:", ".nc:"}) {
    auto p = spec.find(ext);
    if (p != std::string::npos) {
      std::size_t cut = p + std::string(ext).size() - 1;
      return {spec.substr(0, cut), spec.substr(cut + 1)};
    }
  }
  return {spec, ""};
}

}  // namespace

Field load_field(const std::string& spec, const FieldOptions& opt) {
  Field f;
  if (spec.rfind("synthetic:", 0) == 0) {
    f = make_synthetic_field(spec.substr(10));
  } else {
    auto [path, dataset] = split_dataset(spec);
    if (dataset.empty()) dataset = opt.var;
    const std::string ext = path_extension(path);
    if (ext == ".h5" || ext == ".hdf5") f = read_h5_field(path, dataset);
    else if (ext == ".nc" || ext == ".nc4" || ext == ".cdf") f = read_netcdf_field(path, dataset);
    else if (ext == ".npy") f = read_npy_field(path, opt);
    else if (ext == ".raw" || ext == ".raw.gz" || ends_with(path, ".raw.gz")) f = read_raw_field(path, opt.raw);
    else
      throw InputError(path + ": unsupported field format '" + ext +
                       "' (use .h5[:/dataset], .nc, .npy, .raw[.gz] or synthetic:NAME)");
  }
  f.source = spec;
  require(f.T >= 2, spec, "needs at least 2 time steps (has " + std::to_string(f.T) + ")");
  return f;
}

}  // namespace hpv::simmat
