// H5MD and plain HDF5 particle files.
// H5MD (de Buyl et al. 2014): /particles/<group>/position/value [T,N,D] (or [N,D] when fixed),
// position/step and position/time [T]; the box in /particles/<group>/box: "dimension", "boundary"
// ("periodic" or "none" per axis; an attribute, some writers add a dataset) and "edges" (an
// attribute or a time-dependent group edges/value, a vector [D] or a diagonal matrix [D,D]);
// the box starts at "offset" (default the origin). Only orthogonal boxes are supported.
// Plain HDF5: "file.h5[:/dataset]" with [T,N,D] or [N,D]; optional dataset attributes box_lo,
// box_hi (D numbers) and periodic (D integers, 0 or 1).
#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/error.h"
#include "io/artifact.h"
#include "lccvd/particles.h"

namespace hpv::lccvd {

namespace {

using h5::Id;

bool link_exists(hid_t loc, const std::string& path) {
  // Check every component, as H5Lexists fails on a missing intermediate group.
  std::size_t pos = 0;
  while (true) {
    std::size_t slash = path.find('/', pos + 1);
    std::string part = path.substr(0, slash);
    if (!part.empty() && part != "/" && H5Lexists(loc, part.c_str(), H5P_DEFAULT) <= 0) return false;
    if (slash == std::string::npos) return true;
    pos = slash;
  }
}

std::vector<hsize_t> dims_of(hid_t dset) {
  Id space(H5Dget_space(dset));
  int rank = H5Sget_simple_extent_ndims(space.get());
  std::vector<hsize_t> d(std::max(rank, 0));
  if (rank > 0) H5Sget_simple_extent_dims(space.get(), d.data(), nullptr);
  return d;
}

// Strings of an attribute or dataset (fixed or variable length), e.g. box/boundary.
std::vector<std::string> read_strings(hid_t obj, bool is_attribute, const std::string& where) {
  Id type(is_attribute ? H5Aget_type(obj) : H5Dget_type(obj));
  Id space(is_attribute ? H5Aget_space(obj) : H5Dget_space(obj));
  require(H5Tget_class(type.get()) == H5T_STRING, where, "expected strings");
  hssize_t n = H5Sget_simple_extent_npoints(space.get());
  std::vector<std::string> out;
  Id mem(H5Tcopy(H5T_C_S1));
  H5Tset_cset(mem.get(), H5Tget_cset(type.get()));  // HDF5 does not convert between ASCII and UTF-8
  if (H5Tis_variable_str(type.get()) > 0) {
    H5Tset_size(mem.get(), H5T_VARIABLE);
    std::vector<char*> s(std::size_t(n), nullptr);
    herr_t rc = is_attribute ? H5Aread(obj, mem.get(), s.data()) : H5Dread(obj, mem.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, s.data());
    require(rc >= 0, where, "cannot read strings");
    for (char* c : s) {
      out.emplace_back(c ? c : "");
      H5free_memory(c);
    }
  } else {
    std::size_t len = H5Tget_size(type.get());
    H5Tset_size(mem.get(), len);
    std::vector<char> buf(std::size_t(n) * len);
    herr_t rc = is_attribute ? H5Aread(obj, mem.get(), buf.data()) : H5Dread(obj, mem.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data());
    require(rc >= 0, where, "cannot read strings");
    for (hssize_t k = 0; k < n; ++k) out.emplace_back(buf.data() + k * len, ::strnlen(buf.data() + k * len, len));
  }
  return out;
}

// Numbers of an attribute or a whole dataset, as double.
std::vector<double> read_numbers(hid_t obj, bool is_attribute, const std::string& where) {
  Id space(is_attribute ? H5Aget_space(obj) : H5Dget_space(obj));
  hssize_t n = H5Sget_simple_extent_npoints(space.get());
  std::vector<double> v(std::size_t(std::max<hssize_t>(n, 0)));
  herr_t rc = is_attribute ? H5Aread(obj, H5T_NATIVE_DOUBLE, v.data())
                           : H5Dread(obj, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  require(rc >= 0, where, "cannot read numbers");
  return v;
}

// A box property that H5MD writers store as an attribute or (some) as a dataset.
bool box_property(hid_t box, const char* name, bool* is_attribute, Id* out) {
  if (H5Aexists(box, name) > 0) {
    *is_attribute = true;
    *out = Id(H5Aopen(box, name, H5P_DEFAULT));
    return out->valid();
  }
  if (H5Lexists(box, name, H5P_DEFAULT) > 0 && H5Oexists_by_name(box, name, H5P_DEFAULT) > 0) {
    H5O_info_t info;
    if (H5Oget_info_by_name(box, name, &info, H5P_DEFAULT) < 0 || info.type != H5O_TYPE_DATASET) return false;
    *is_attribute = false;
    *out = Id(H5Dopen2(box, name, H5P_DEFAULT));
    return out->valid();
  }
  return false;
}

// Edges (per-axis lengths) of frame t from vectors [.., D] or diagonal matrices [.., D, D].
std::vector<double> edges_from(const std::vector<double>& v, std::size_t D, bool matrix, std::size_t t,
                               const std::string& where) {
  const std::size_t per = matrix ? D * D : D;
  require(v.size() % per == 0 && v.size() / per > t, where, "box edges: unexpected size");
  std::vector<double> e(D);
  const double* m = v.data() + t * per;
  for (std::size_t a = 0; a < D; ++a) {
    if (!matrix) { e[a] = m[a]; continue; }
    e[a] = m[a * D + a];
    for (std::size_t b = 0; b < D; ++b)
      require(a == b || m[a * D + b] == 0.0, where, "box edges: only orthogonal boxes are supported");
  }
  return e;
}

int rank_of(hid_t obj, bool is_attribute) {
  Id space(is_attribute ? H5Aget_space(obj) : H5Dget_space(obj));
  return H5Sget_simple_extent_ndims(space.get());
}

void read_h5md_box(hid_t group, std::size_t D, std::size_t t0, const std::string& where, Box* box) {
  if (H5Lexists(group, "box", H5P_DEFAULT) <= 0) return;
  Id b(H5Gopen2(group, "box", H5P_DEFAULT));
  if (!b.valid()) return;
  bool attr = false;
  Id obj;
  std::vector<std::string> boundary(D, "none");
  if (box_property(b.get(), "boundary", &attr, &obj)) {
    boundary = read_strings(obj.get(), attr, where + ": box/boundary");
    require(boundary.size() == D, where, "box/boundary must name " + std::to_string(D) + " axes");
  }
  std::vector<double> edges;
  if (H5Aexists(b.get(), "edges") > 0) {
    Id a(H5Aopen(b.get(), "edges", H5P_DEFAULT));
    edges = edges_from(read_numbers(a.get(), true, where), D, rank_of(a.get(), true) == 2, 0, where);
  } else if (link_exists(b.get(), "edges/value")) {
    Id d(H5Dopen2(b.get(), "edges/value", H5P_DEFAULT));
    edges = edges_from(read_numbers(d.get(), false, where), D, rank_of(d.get(), false) == 3, t0, where);
  }
  std::vector<double> offset(D, 0.0);
  if (box_property(b.get(), "offset", &attr, &obj)) {
    offset = read_numbers(obj.get(), attr, where);
    require(offset.size() == D, where, "box/offset must hold " + std::to_string(D) + " numbers");
  }
  if (edges.empty()) {
    for (const auto& s : boundary) require(s != "periodic", where, "periodic box without edges");
    return;
  }
  box->known = true;
  for (std::size_t a = 0; a < D; ++a) {
    require(std::isfinite(edges[a]) && edges[a] > 0, where, "box edges must be positive");
    box->lo[a] = offset[a];
    box->hi[a] = offset[a] + edges[a];
    box->periodic[a] = boundary[a] == "periodic";
  }
}

// A 1-D dataset of T numbers (position/step, position/time), or empty.
std::vector<double> optional_series(hid_t group, const char* name, std::size_t T) {
  if (H5Lexists(group, name, H5P_DEFAULT) <= 0) return {};
  Id d(H5Dopen2(group, name, H5P_DEFAULT));
  if (!d.valid()) return {};
  auto dims = dims_of(d.get());
  if (dims.size() != 1 || dims[0] != T) return {};
  return read_numbers(d.get(), false, name);
}

// Frames [first, last) of a [T,N,D] or [N,D] dataset, converted to float by HDF5.
void read_positions(hid_t dset, const ReadOptions& opt, const std::string& where, Particles* p,
                    std::size_t* first_out) {
  auto dims = dims_of(dset);
  require(dims.size() == 2 || dims.size() == 3, where, "positions must be [T,N,D] or [N,D] (rank " +
                                                            std::to_string(dims.size()) + ")");
  Id type(H5Dget_type(dset));
  const H5T_class_t cls = H5Tget_class(type.get());
  require(cls == H5T_FLOAT || cls == H5T_INTEGER, where, "positions must be numbers");
  const bool series = dims.size() == 3;
  const std::size_t T = series ? dims[0] : 1, N = dims[series ? 1 : 0], D = dims[series ? 2 : 1];
  require(D == 2 || D == 3, where, "positions must have 2 or 3 coordinates (got " + std::to_string(D) + ")");
  p->dim = int(D);
  const std::size_t first = std::size_t(opt.first);
  const std::size_t last = opt.last < 0 ? T : std::size_t(opt.last);
  require(first < T && last <= T, where,
          "--steps " + std::to_string(opt.first) + ":" + (opt.last < 0 ? "" : std::to_string(opt.last)) +
              " is outside the file's " + std::to_string(T) + " frames");
  *first_out = first;
  Id fspace(H5Dget_space(dset));
  for (std::size_t t = first; t < last; ++t) {
    Frame f;
    f.pos.resize(N * D);
    f.step = std::int64_t(t);
    f.time = double(t);
    if (N > 0) {
      hsize_t start[3] = {t, 0, 0}, count[3] = {1, N, D};
      hsize_t* s = series ? start : start + 1;
      hsize_t* c = series ? count : count + 1;
      require(H5Sselect_hyperslab(fspace.get(), H5S_SELECT_SET, s, nullptr, c, nullptr) >= 0, where, "bad selection");
      hsize_t mdims[1] = {N * D};
      Id mspace(H5Screate_simple(1, mdims, nullptr));
      require(H5Dread(dset, H5T_NATIVE_FLOAT, mspace.get(), fspace.get(), H5P_DEFAULT, f.pos.data()) >= 0, where,
              "cannot read frame " + std::to_string(t));
    }
    p->frames.push_back(std::move(f));
  }
}

std::vector<std::string> h5md_groups(hid_t particles) {
  std::vector<std::string> names;
  H5Literate(particles, H5_INDEX_NAME, H5_ITER_INC, nullptr,
              [](hid_t g, const char* name, const H5L_info_t*, void* data) -> herr_t {
                std::string pv = std::string(name) + "/position/value";
                if (link_exists(g, pv)) static_cast<std::vector<std::string>*>(data)->push_back(name);
                return 0;
              },
              &names);
  return names;
}

Particles read_h5md(hid_t file, const std::string& path, const ReadOptions& opt) {
  Id particles(H5Gopen2(file, "particles", H5P_DEFAULT));
  std::vector<std::string> groups = h5md_groups(particles.get());
  require(!groups.empty(), path, "H5MD: no /particles/<group>/position/value");
  std::string g = opt.group;
  if (g.empty()) {
    std::string list;
    for (auto& n : groups) list += (list.empty() ? "" : ", ") + n;
    require(groups.size() == 1, path, "H5MD: several particle groups (" + list + "): choose one with --group");
    g = groups[0];
  }
  require(std::find(groups.begin(), groups.end(), g) != groups.end(), path,
          "H5MD: no particle group '" + g + "' with position/value");
  const std::string where = path + ": /particles/" + g;
  Id group(H5Gopen2(particles.get(), g.c_str(), H5P_DEFAULT));
  Id dset(H5Dopen2(group.get(), "position/value", H5P_DEFAULT));
  Particles p;
  std::size_t first = 0;
  read_positions(dset.get(), opt, where + "/position/value", &p, &first);
  auto dims = dims_of(dset.get());
  if (dims.size() == 3) {
    Id pos(H5Gopen2(group.get(), "position", H5P_DEFAULT));
    auto steps = optional_series(pos.get(), "step", dims[0]);
    auto times = optional_series(pos.get(), "time", dims[0]);
    for (std::size_t k = 0; k < p.frames.size(); ++k) {
      if (!steps.empty()) p.frames[k].step = std::int64_t(steps[first + k]);
      if (!times.empty()) p.frames[k].time = times[first + k];
    }
  }
  read_h5md_box(group.get(), std::size_t(p.dim), first, where, &p.box);
  return p;
}

// The plain-HDF5 default dataset: the only root dataset of rank 2 or 3 with 2 or 3 columns.
std::string default_dataset(hid_t file, const std::string& path) {
  std::vector<std::string> names;
  H5Literate(file, H5_INDEX_NAME, H5_ITER_INC, nullptr,
              [](hid_t g, const char* name, const H5L_info_t*, void* data) -> herr_t {
                H5O_info_t info;
                if (H5Oget_info_by_name(g, name, &info, H5P_DEFAULT) < 0 || info.type != H5O_TYPE_DATASET)
                  return 0;
                Id d(H5Dopen2(g, name, H5P_DEFAULT));
                auto dims = dims_of(d.get());
                if ((dims.size() == 2 || dims.size() == 3) && (dims.back() == 2 || dims.back() == 3))
                  static_cast<std::vector<std::string>*>(data)->push_back(std::string("/") + name);
                return 0;
              },
              &names);
  require(names.size() == 1, path,
          names.empty() ? "no /particles group (H5MD) and no [T,N,D] or [N,D] dataset; name one as file.h5:/dataset"
                        : "several candidate datasets; name one as file.h5:/dataset");
  return names[0];
}

}  // namespace

Particles read_h5_particles(const std::string& path, const std::string& dataset, const ReadOptions& opt) {
  Id file = h5::open_readonly(path);
  if (dataset.empty() && H5Lexists(file.get(), "particles", H5P_DEFAULT) > 0) return read_h5md(file.get(), path, opt);
  const std::string name = dataset.empty() ? default_dataset(file.get(), path) : dataset;
  const std::string where = path + ":" + name;
  require(link_exists(file.get(), name), path, "no dataset '" + name + "'");
  Id dset(H5Dopen2(file.get(), name.c_str(), H5P_DEFAULT));
  require(dset.valid(), where, "not a dataset");
  Particles p;
  std::size_t first = 0;
  read_positions(dset.get(), opt, where, &p, &first);
  const std::size_t D = std::size_t(p.dim);
  auto lo = h5::read_double_attribute(dset.get(), "box_lo", D, where);
  auto hi = h5::read_double_attribute(dset.get(), "box_hi", D, where);
  auto per = h5::read_double_attribute(dset.get(), "periodic", D, where);
  require(lo.has_value() == hi.has_value(), where, "give both box_lo and box_hi");
  if (lo) {
    p.box.known = true;
    for (std::size_t a = 0; a < D; ++a) {
      p.box.lo[a] = (*lo)[a];
      p.box.hi[a] = (*hi)[a];
      p.box.periodic[a] = per && (*per)[a] != 0;
    }
  } else {
    require(!per, where, "attribute 'periodic' needs box_lo and box_hi");
  }
  return p;
}

}  // namespace hpv::lccvd
