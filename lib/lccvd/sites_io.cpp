#include "lccvd/sites_io.h"

#include <hdf5.h>

#include "core/error.h"
#include "io/atomic_file.h"

namespace hpv::lccvd {

namespace {

using h5::Id;

Id make_group(hid_t parent, const char* name) {
  Id g(H5Gcreate2(parent, name, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  if (!g.valid()) throw Error(std::string("cannot create HDF5 group ") + name);
  return g;
}

Id make_dataset(hid_t parent, const char* name, hid_t type, const std::vector<hsize_t>& dims) {
  Id space(H5Screate_simple(int(dims.size()), dims.data(), nullptr));
  Id plist(H5Pcreate(H5P_DATASET_CREATE));
  // Chunk by frame so that frames are written (and read) one at a time.
  std::vector<hsize_t> chunk = dims;
  chunk[0] = 1;
  bool any_zero = false;
  for (auto& c : chunk) any_zero |= c == 0;
  if (!any_zero) {
    H5Pset_chunk(plist.get(), int(chunk.size()), chunk.data());
    H5Pset_deflate(plist.get(), 1);
  }
  Id d(H5Dcreate2(parent, name, type, space.get(), H5P_DEFAULT, plist.get(), H5P_DEFAULT));
  if (!d.valid()) throw Error(std::string("cannot create HDF5 dataset ") + name);
  return d;
}

void write_row(hid_t dset, hid_t memtype, std::size_t t, std::size_t row_len, std::size_t cols, const void* data) {
  Id fspace(H5Dget_space(dset));
  std::vector<hsize_t> start{t, 0, 0}, count{1, row_len, cols};
  int rank = H5Sget_simple_extent_ndims(fspace.get());
  start.resize(rank);
  count.resize(rank);
  if (rank >= 2) count[1] = row_len;
  if (rank == 3) count[2] = cols;
  H5Sselect_hyperslab(fspace.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr);
  hsize_t n = 1;
  for (auto c : count) n *= c;
  Id mspace(H5Screate_simple(1, &n, nullptr));
  if (H5Dwrite(dset, memtype, mspace.get(), fspace.get(), H5P_DEFAULT, data) < 0) throw Error("cannot write HDF5 data");
}

void write_string_array(hid_t obj, const char* name, const std::vector<std::string>& v) {
  Id type(H5Tcopy(H5T_C_S1));
  H5Tset_size(type.get(), H5T_VARIABLE);
  hsize_t n = v.size();
  Id space(H5Screate_simple(1, &n, nullptr));
  Id attr(H5Acreate2(obj, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT));
  std::vector<const char*> p;
  for (auto& s : v) p.push_back(s.c_str());
  if (!attr.valid() || H5Awrite(attr.get(), type.get(), p.data()) < 0) throw Error(std::string("cannot write attribute ") + name);
}

void write_int_attribute(hid_t obj, const char* name, const std::vector<long long>& v, bool scalar) {
  hsize_t n = v.size();
  Id space(scalar ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr));
  Id attr(H5Acreate2(obj, name, H5T_STD_I64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT));
  if (!attr.valid() || H5Awrite(attr.get(), H5T_NATIVE_LLONG, v.data()) < 0) throw Error(std::string("cannot write attribute ") + name);
}

// A time-dependent H5MD element: group with value [T, ...], step [T], time [T].
struct Element {
  Id group, value, step, time;
  Element(hid_t parent, const char* name, hid_t type, std::vector<hsize_t> dims) {
    group = make_group(parent, name);
    value = make_dataset(group.get(), "value", type, dims);
    step = make_dataset(group.get(), "step", H5T_STD_I64LE, {dims[0]});
    time = make_dataset(group.get(), "time", H5T_IEEE_F64LE, {dims[0]});
  }
  void stamp(std::size_t t, const Frame& f) {
    long long s = f.step;
    write_row(step.get(), H5T_NATIVE_LLONG, t, 1, 1, &s);
    write_row(time.get(), H5T_NATIVE_DOUBLE, t, 1, 1, &f.time);
  }
};

// Run times are left out of the artifact (they are in --stats): the same inputs, parameters and
// seed must give the same file, bit for bit, for golden tests and for cluster reruns.
const char* kObservables[] = {"energy", "energy_initial", "iterations", "exchanged", "pairs_checked", "relax_rounds",
                              "bad_sites"};

}  // namespace

struct SitesWriter::Impl {
  AtomicPath path;
  ArtifactInfo info;
  Id file, particles, sites, observables;
  std::unique_ptr<Element> position, capacity, assignment;
  std::vector<std::unique_ptr<Element>> obs;
  nlohmann::json frame_stats = nlohmann::json::array();
  int dim;
  explicit Impl(const std::string& p) : path(p) {}
};

SitesWriter::SitesWriter(const std::string& path, const ArtifactInfo& info, const Box& box, int dim, std::size_t T,
                         std::size_t S, std::size_t N, bool with_assignment)
    : impl_(new Impl(path)) {
  h5::quiet();
  Impl& m = *impl_;
  m.info = info;
  m.dim = dim;
  m.file = Id(H5Fcreate(m.path.temp().c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT));
  if (!m.file.valid()) throw Error(path + ": cannot create the output file");
  {
    Id h5md = make_group(m.file.get(), "h5md");
    write_int_attribute(h5md.get(), "version", {1, 1}, false);
    Id author = make_group(h5md.get(), "author");
    h5::write_string_attribute(author.get(), "name", "hpvkit", path);
    Id creator = make_group(h5md.get(), "creator");
    h5::write_string_attribute(creator.get(), "name", "hpvkit lccvd", path);
    h5::write_string_attribute(creator.get(), "version", HPV_VERSION, path);
  }
  m.particles = make_group(m.file.get(), "particles");
  m.sites = make_group(m.particles.get(), "sites");
  {
    Id b = make_group(m.sites.get(), "box");
    write_int_attribute(b.get(), "dimension", {dim}, true);
    std::vector<std::string> boundary;
    for (int a = 0; a < dim; ++a) boundary.push_back(box.periodic[a] ? "periodic" : "none");
    write_string_array(b.get(), "boundary", boundary);
    if (box.known) {
      std::vector<double> edges, offset;
      for (int a = 0; a < dim; ++a) { edges.push_back(box.hi[a] - box.lo[a]); offset.push_back(box.lo[a]); }
      h5::write_double_attribute(b.get(), "edges", edges.data(), edges.size(), path);
      h5::write_double_attribute(b.get(), "offset", offset.data(), offset.size(), path);
    }
  }
  m.position = std::make_unique<Element>(m.sites.get(), "position", H5T_IEEE_F64LE, std::vector<hsize_t>{T, S, hsize_t(dim)});
  m.capacity = std::make_unique<Element>(m.sites.get(), "capacity", H5T_STD_U32LE, std::vector<hsize_t>{T, S});
  if (with_assignment)
    m.assignment = std::make_unique<Element>(m.sites.get(), "assignment", H5T_STD_U32LE, std::vector<hsize_t>{T, N});
  m.observables = make_group(m.file.get(), "observables");
  Id lccvd = make_group(m.observables.get(), "lccvd");
  for (const char* name : kObservables)
    m.obs.push_back(std::make_unique<Element>(lccvd.get(), name, H5T_IEEE_F64LE, std::vector<hsize_t>{T}));
}

SitesWriter::~SitesWriter() = default;

void SitesWriter::write_frame(std::size_t t, const Frame& frame, const StepResult& r) {
  Impl& m = *impl_;
  const std::size_t S = r.capacity.size();
  write_row(m.position->value.get(), H5T_NATIVE_DOUBLE, t, S, std::size_t(m.dim), r.sites.data());
  m.position->stamp(t, frame);
  write_row(m.capacity->value.get(), H5T_NATIVE_UINT32, t, S, 1, r.capacity.data());
  m.capacity->stamp(t, frame);
  if (m.assignment) {
    write_row(m.assignment->value.get(), H5T_NATIVE_UINT32, t, r.assignment.size(), 1, r.assignment.data());
    m.assignment->stamp(t, frame);
  }
  const StepStats& s = r.stats;
  const double values[] = {s.energy, s.energy_initial, double(s.iterations), double(s.exchanged), double(s.pairs_checked),
                           double(s.relax_rounds), double(s.bad_sites)};
  for (std::size_t k = 0; k < m.obs.size(); ++k) {
    write_row(m.obs[k]->value.get(), H5T_NATIVE_DOUBLE, t, 1, 1, &values[k]);
    m.obs[k]->stamp(t, frame);
  }
  nlohmann::json j = s.to_json();
  j.erase("seconds");
  j["frame"] = t;
  j["step"] = frame.step;
  m.frame_stats.push_back(j);
}

void SitesWriter::commit() {
  Impl& m = *impl_;
  write_artifact_attributes(m.file.get(), m.info);
  h5::write_string_attribute(m.file.get(), "frame_stats", m.frame_stats.dump(), m.path.target());
  m.position.reset();
  m.capacity.reset();
  m.assignment.reset();
  m.obs.clear();
  m.sites.reset();
  m.particles.reset();
  m.observables.reset();
  if (H5Fflush(m.file.get(), H5F_SCOPE_GLOBAL) < 0) throw Error(m.path.target() + ": cannot write the output file");
  m.file.reset();  // the last reference: closes the file
  m.path.commit();
}

SitesFile read_sites(const std::string& path) {
  SitesFile out;
  Id file = h5::open_readonly(path);
  out.info = read_artifact_attributes(file.get(), path);
  require(out.info.format == kSitesFormat, path, "is a '" + out.info.format + "' artifact, expected '" + kSitesFormat + "'");
  Id dset(H5Dopen2(file.get(), "/particles/sites/position/value", H5P_DEFAULT));
  require(dset.valid(), path, "no /particles/sites/position/value");
  Id space(H5Dget_space(dset.get()));
  hsize_t dims[3] = {0, 0, 0};
  require(H5Sget_simple_extent_ndims(space.get()) == 3, path, "position/value must be [T,S,D]");
  H5Sget_simple_extent_dims(space.get(), dims, nullptr);
  out.frames = dims[0];
  out.sites = dims[1];
  out.dim = int(dims[2]);
  std::vector<double> all(dims[0] * dims[1] * dims[2]);
  require(H5Dread(dset.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, all.data()) >= 0, path, "cannot read positions");
  for (std::size_t t = 0; t < out.frames; ++t)
    out.position.emplace_back(all.begin() + t * dims[1] * dims[2], all.begin() + (t + 1) * dims[1] * dims[2]);
  Id cap(H5Dopen2(file.get(), "/particles/sites/capacity/value", H5P_DEFAULT));
  require(cap.valid(), path, "no /particles/sites/capacity/value");
  std::vector<std::uint32_t> c(dims[0] * dims[1]);
  require(H5Dread(cap.get(), H5T_NATIVE_UINT32, H5S_ALL, H5S_ALL, H5P_DEFAULT, c.data()) >= 0, path, "cannot read capacities");
  for (std::size_t t = 0; t < out.frames; ++t) out.capacity.emplace_back(c.begin() + t * dims[1], c.begin() + (t + 1) * dims[1]);
  Id step(H5Dopen2(file.get(), "/particles/sites/position/step", H5P_DEFAULT));
  out.step.resize(out.frames);
  if (step.valid()) H5Dread(step.get(), H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.step.data());
  Id box(H5Gopen2(file.get(), "/particles/sites/box", H5P_DEFAULT));
  if (box.valid()) {
    auto edges = h5::read_double_attribute(box.get(), "edges", std::size_t(out.dim), path);
    auto offset = h5::read_double_attribute(box.get(), "offset", std::size_t(out.dim), path);
    if (edges && offset) {
      out.box.known = true;
      for (int a = 0; a < out.dim; ++a) { out.box.lo[a] = (*offset)[a]; out.box.hi[a] = (*offset)[a] + (*edges)[a]; }
    }
    // boundary: variable-length string array
    if (H5Aexists(box.get(), "boundary") > 0) {
      Id attr(H5Aopen(box.get(), "boundary", H5P_DEFAULT));
      Id type(H5Tcopy(H5T_C_S1));
      H5Tset_size(type.get(), H5T_VARIABLE);
      std::vector<char*> s(std::size_t(out.dim), nullptr);
      if (H5Aread(attr.get(), type.get(), s.data()) >= 0)
        for (int a = 0; a < out.dim; ++a) {
          out.box.periodic[a] = s[a] && std::string(s[a]) == "periodic";
          H5free_memory(s[a]);
        }
    }
  }
  return out;
}

}  // namespace hpv::lccvd
