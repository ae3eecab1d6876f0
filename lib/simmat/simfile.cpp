#include "simmat/simfile.h"

#include <map>

#include "core/error.h"
#include "io/atomic_file.h"

namespace hpv::simmat {

namespace {

template <class T> hid_t h5type();
template <> hid_t h5type<float>() { return H5T_NATIVE_FLOAT; }
template <> hid_t h5type<std::uint8_t>() { return H5T_NATIVE_UINT8; }
template <> hid_t h5type<std::uint16_t>() { return H5T_NATIVE_UINT16; }
template <> hid_t h5type<std::uint32_t>() { return H5T_NATIVE_UINT32; }

template <class T>
void write_dataset(hid_t file, const char* name, const std::vector<T>& v, std::vector<hsize_t> dims,
                   const std::string& path) {
  h5::Id space(H5Screate_simple(int(dims.size()), dims.data(), nullptr));
  h5::Id ds(H5Dcreate2(file, name, h5type<T>(), space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  if (!ds.valid() || H5Dwrite(ds.get(), h5type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0)
    throw Error(path + ": cannot write dataset " + name);
}

template <class T>
std::vector<T> read_dataset(hid_t file, const char* name, const std::vector<hsize_t>& dims, const std::string& path) {
  require(H5Lexists(file, name, H5P_DEFAULT) > 0, path, std::string("missing dataset ") + name + " (incomplete file?)");
  h5::Id ds(H5Dopen2(file, name, H5P_DEFAULT));
  h5::Id space(H5Dget_space(ds.get()));
  std::vector<hsize_t> got(H5Sget_simple_extent_ndims(space.get()));
  H5Sget_simple_extent_dims(space.get(), got.data(), nullptr);
  require(got == dims, path, std::string("dataset ") + name + " has the wrong size (truncated or not from this extraction)");
  std::size_t count = 1;
  for (auto x : dims) count *= x;
  std::vector<T> v(count);
  require(H5Dread(ds.get(), h5type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) >= 0, path,
          std::string("cannot read dataset ") + name + " (truncated?)");
  return v;
}

nlohmann::json field_json(const SimData& d, const SimHeader& h) {
  return {{"T", d.T}, {"D", d.D}, {"H", d.H}, {"W", d.W}, {"variable", h.variable}};
}

}  // namespace

void write_simdata(const std::string& path, const SimData& d, const SimHeader& h, bool part) {
  h5::quiet();
  AtomicPath out(path);
  {
    h5::Id file(H5Fcreate(out.temp().c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT));
    if (!file.valid()) throw Error(path + ": cannot create");
    ArtifactInfo info;
    info.format = part ? kPartsFormat : kSimilarityFormat;
    info.tool = "simmat";
    info.inputs = {h.source};
    info.parameters = {{"extract", params_json(h.params)}, {"field", field_json(d, h)}, {"signals", d.signals()}};
    if (part) {
      info.parameters["shard"] = {h.shard, h.shards};
      info.parameters["range"] = {d.s0, d.s1};
    }
    write_artifact_attributes(file.get(), info);
    const hsize_t n = d.s1 - d.s0, T = d.T;
    write_dataset(file.get(), "/normalized", d.normalized, {n, T}, path);
    write_dataset(file.get(), "/flags", d.flags, {n}, path);
    write_dataset(file.get(), "/self_count", d.self_count, {n, T}, path);
    write_dataset(file.get(), "/cross_count", d.cross_count, {n, hsize_t(d.ndir), T}, path);
    write_dataset(file.get(), "/self_lines", d.self_lines, {n}, path);
    write_dataset(file.get(), "/self_longest", d.self_longest, {n}, path);
    if (H5Fflush(file.get(), H5F_SCOPE_GLOBAL) < 0) throw Error(path + ": cannot write");
  }
  out.commit();
}

SimData read_simdata(const std::string& path, const std::string& format, SimHeader* h) {
  h5::quiet();
  require_artifact_format(path, format);
  h5::Id file = h5::open_readonly(path);
  ArtifactInfo info = read_artifact_attributes(file.get(), path);
  SimData d;
  try {
    const auto& p = info.parameters;
    h->params = params_from_json(p.at("extract"), path);
    d.T = p.at("field").at("T");
    d.D = p.at("field").at("D");
    d.H = p.at("field").at("H");
    d.W = p.at("field").at("W");
    h->variable = p.at("field").at("variable");
    h->source = info.inputs.empty() ? "" : info.inputs[0];
    d.ndir = d.D > 1 ? 3 : 2;
    if (format == kPartsFormat) {
      h->shard = p.at("shard").at(0);
      h->shards = p.at("shard").at(1);
      d.s0 = p.at("range").at(0);
      d.s1 = p.at("range").at(1);
    } else {
      d.s0 = 0;
      d.s1 = d.signals();
    }
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path + ": malformed parameters: " + e.what());
  }
  require(d.T >= 2 && d.s1 >= d.s0 && d.s1 <= d.signals(), path, "inconsistent header");
  const hsize_t n = d.s1 - d.s0, T = d.T;
  d.normalized = read_dataset<float>(file.get(), "/normalized", {n, T}, path);
  d.flags = read_dataset<std::uint8_t>(file.get(), "/flags", {n}, path);
  d.self_count = read_dataset<std::uint16_t>(file.get(), "/self_count", {n, T}, path);
  d.cross_count = read_dataset<std::uint16_t>(file.get(), "/cross_count", {n, hsize_t(d.ndir), T}, path);
  d.self_lines = read_dataset<std::uint32_t>(file.get(), "/self_lines", {n}, path);
  d.self_longest = read_dataset<float>(file.get(), "/self_longest", {n}, path);
  return d;
}

SimData merge_parts(const std::vector<std::string>& paths, SimHeader* h) {
  require(!paths.empty(), "merge", "no parts given");
  std::map<int, std::pair<std::string, SimData>> parts;
  SimHeader first;
  for (std::size_t k = 0; k < paths.size(); ++k) {
    SimHeader ph;
    SimData d = read_simdata(paths[k], kPartsFormat, &ph);
    if (k == 0) first = ph;
    require(ph.shards == first.shards && ph.source == first.source &&
                params_json(ph.params) == params_json(first.params),
            paths[k], "is a part of another extraction than " + paths[0] + " (field, parameters or shard count differ)");
    require(!parts.count(ph.shard), paths[k], "shard " + std::to_string(ph.shard) + " given twice (also " +
                                                  (parts.count(ph.shard) ? parts[ph.shard].first : "") + ")");
    std::uint64_t s0, s1;
    shard_range(d.signals(), ph.shard, ph.shards, &s0, &s1);
    require(d.s0 == s0 && d.s1 == s1, paths[k], "signal range does not match shard " + std::to_string(ph.shard) + "/" +
                                                    std::to_string(ph.shards));
    parts[ph.shard] = {paths[k], std::move(d)};
  }
  for (int i = 1; i <= first.shards; ++i)
    require(parts.count(i), "merge", "shard " + std::to_string(i) + "/" + std::to_string(first.shards) +
                                         " is missing (" + std::to_string(parts.size()) + " of " +
                                         std::to_string(first.shards) + " parts given)");
  SimData out = parts.begin()->second.second;
  out.s0 = 0;
  out.s1 = out.signals();
  for (auto* v : {&out.normalized}) v->clear();
  out.flags.clear(); out.self_count.clear(); out.cross_count.clear(); out.self_lines.clear(); out.self_longest.clear();
  for (auto& [i, pd] : parts) {
    const SimData& d = pd.second;
    require(d.T == out.T && d.W == out.W && d.H == out.H && d.D == out.D, pd.first, "field dimensions differ");
    out.normalized.insert(out.normalized.end(), d.normalized.begin(), d.normalized.end());
    out.flags.insert(out.flags.end(), d.flags.begin(), d.flags.end());
    out.self_count.insert(out.self_count.end(), d.self_count.begin(), d.self_count.end());
    out.cross_count.insert(out.cross_count.end(), d.cross_count.begin(), d.cross_count.end());
    out.self_lines.insert(out.self_lines.end(), d.self_lines.begin(), d.self_lines.end());
    out.self_longest.insert(out.self_longest.end(), d.self_longest.begin(), d.self_longest.end());
  }
  *h = first;
  h->shard = h->shards = 1;
  return out;
}

}  // namespace hpv::simmat
