// HDF5 fields: a 3-D [T][H][W] or 4-D [T][D][H][W] numeric dataset ("file.h5:/name" or --var;
// default /volume, else the only dataset of rank 3 or 4). hpvkit's (x, y, t) volumes are such
// datasets. A _FillValue or missing_value attribute on the dataset marks missing samples; NaN is
// missing too.
#include "simmat/field.h"

namespace hpv::simmat {

namespace {

struct Candidate {
  std::string name;
  int rank;
};

herr_t collect(hid_t group, const char* name, const H5L_info_t*, void* out) {
  H5O_info_t info;
  if (H5Oget_info_by_name(group, name, &info, H5P_DEFAULT) < 0 || info.type != H5O_TYPE_DATASET) return 0;
  h5::Id ds(H5Dopen2(group, name, H5P_DEFAULT));
  h5::Id space(H5Dget_space(ds.get()));
  static_cast<std::vector<Candidate>*>(out)->push_back({std::string("/") + name, H5Sget_simple_extent_ndims(space.get())});
  return 0;
}

std::string pick_dataset(hid_t file, const std::string& path) {
  std::vector<Candidate> all;
  H5Lvisit(file, H5_INDEX_NAME, H5_ITER_NATIVE, collect, &all);
  std::vector<std::string> fits;
  std::string listing;
  for (auto& c : all) {
    if (c.name == "/volume") return c.name;
    if (c.rank == 3 || c.rank == 4) fits.push_back(c.name);
    listing += (listing.empty() ? "" : ", ") + c.name + "[" + std::to_string(c.rank) + "-D]";
  }
  require(fits.size() == 1, path, (fits.empty() ? "no 3-D or 4-D dataset" : "several 3-D/4-D datasets") +
                                      std::string(" (datasets: ") + listing + "); name one as " + path + ":/NAME or --var");
  return fits[0];
}

std::vector<double> numbers_attribute(hid_t ds, const char* name) {
  if (!h5::has_attribute(ds, name)) return {};
  h5::Id attr(H5Aopen(ds, name, H5P_DEFAULT));
  h5::Id type(H5Aget_type(attr.get()));
  if (H5Tget_class(type.get()) != H5T_INTEGER && H5Tget_class(type.get()) != H5T_FLOAT) return {};
  h5::Id space(H5Aget_space(attr.get()));
  std::vector<double> v(std::max<hssize_t>(1, H5Sget_simple_extent_npoints(space.get())));
  if (H5Aread(attr.get(), H5T_NATIVE_DOUBLE, v.data()) < 0) return {};
  return v;
}

}  // namespace

Field read_h5_field(const std::string& path, const std::string& dataset) {
  h5::quiet();
  h5::Id file = h5::open_readonly(path);
  const std::string name = dataset.empty() ? pick_dataset(file.get(), path)
                                           : (dataset[0] == '/' ? dataset : "/" + dataset);
  require(H5Lexists(file.get(), name.c_str(), H5P_DEFAULT) > 0, path, "no dataset '" + name + "'");
  h5::Id ds(H5Dopen2(file.get(), name.c_str(), H5P_DEFAULT));
  require(ds.valid(), path, "'" + name + "' is not a dataset");
  h5::Id type(H5Dget_type(ds.get()));
  const auto cls = H5Tget_class(type.get());
  require(cls == H5T_INTEGER || cls == H5T_FLOAT, path, "dataset '" + name + "' is not numeric");
  h5::Id space(H5Dget_space(ds.get()));
  const int rank = H5Sget_simple_extent_ndims(space.get());
  require(rank == 3 || rank == 4, path, "dataset '" + name + "' has rank " + std::to_string(rank) +
                                            ", expected [T][H][W] or [T][D][H][W]");
  hsize_t dims[4];
  H5Sget_simple_extent_dims(space.get(), dims, nullptr);
  std::size_t count = 1;
  for (int k = 0; k < rank; ++k) count *= dims[k];
  require(count > 0, path, "dataset '" + name + "' is empty");
  std::vector<double> values(count);
  require(H5Dread(ds.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()) >= 0, path,
          "cannot read dataset '" + name + "'");
  std::vector<double> missing = numbers_attribute(ds.get(), "_FillValue");
  for (double m : numbers_attribute(ds.get(), "missing_value")) missing.push_back(m);
  auto is_missing = [&](double v) {
    if (std::isnan(v)) return true;
    for (double m : missing)
      if (v == m) return true;
    return false;
  };
  const int T = int(dims[0]), D = rank == 4 ? int(dims[1]) : 1;
  Field f = field_from_tdhw(values, T, D, int(dims[rank - 2]), int(dims[rank - 1]), is_missing,
                            path + ": dataset '" + name + "'");
  f.variable = name;
  return f;
}

}  // namespace hpv::simmat
