// netCDF fields (classic and netCDF-4) through Debian's libnetcdf (libnetcdf-dev).
//
// The library is loaded at run time with dlopen: the hpv library's link line is shared by every
// tool, and a machine without libnetcdf (the lean GPU bundle) still runs simmat on every other
// format; a .nc input there fails with an error naming the library.
//
// Missing samples: values equal to _FillValue, to any of missing_value, or (without _FillValue)
// to netCDF's default fill of the variable's type. A signal with any missing sample is masked.
// scale_factor/add_offset are applied to the rest.
#include <dlfcn.h>
#include <netcdf.h>

#include <cstring>
#include <functional>
#include <memory>
#include <type_traits>

#include "simmat/field.h"

namespace hpv::simmat {

namespace {

// The few libnetcdf entry points simmat uses, resolved once.
struct NetcdfApi {
  int (*open)(const char*, int, int*);
  int (*close)(int);
  int (*inq_nvars)(int, int*);
  int (*inq_varid)(int, const char*, int*);
  int (*inq_var)(int, int, char*, nc_type*, int*, int*, int*);
  int (*inq_dimlen)(int, int, size_t*);
  int (*inq_dimname)(int, int, char*);
  int (*get_var_double)(int, int, double*);
  int (*inq_att)(int, int, const char*, nc_type*, size_t*);
  int (*get_att_double)(int, int, const char*, double*);
  const char* (*strerror)(int);
};

const NetcdfApi& netcdf_api(const std::string& path) {
  static NetcdfApi api{};
  static std::string load_error;
  static bool loaded = [] {
    void* h = dlopen("libnetcdf.so.19", RTLD_NOW | RTLD_LOCAL);
    if (!h) h = dlopen("libnetcdf.so", RTLD_NOW | RTLD_LOCAL);
    if (!h) { load_error = dlerror(); return false; }
    auto sym = [&](auto& fn, const char* name) {
      fn = reinterpret_cast<std::remove_reference_t<decltype(fn)>>(dlsym(h, name));
      if (!fn) load_error += std::string(" missing symbol ") + name;
    };
    sym(api.open, "nc_open"); sym(api.close, "nc_close"); sym(api.inq_nvars, "nc_inq_nvars");
    sym(api.inq_varid, "nc_inq_varid"); sym(api.inq_var, "nc_inq_var"); sym(api.inq_dimlen, "nc_inq_dimlen");
    sym(api.inq_dimname, "nc_inq_dimname"); sym(api.get_var_double, "nc_get_var_double");
    sym(api.inq_att, "nc_inq_att"); sym(api.get_att_double, "nc_get_att_double"); sym(api.strerror, "nc_strerror");
    return load_error.empty();
  }();
  if (!loaded)
    throw InputError(path + ": reading netCDF needs libnetcdf (Debian: apt-get install libnetcdf-dev): " + load_error);
  return api;
}

// Attribute values as doubles; empty if absent.
std::vector<double> attribute(const NetcdfApi& nc, int id, int var, const char* name) {
  nc_type type;
  size_t len = 0;
  if (nc.inq_att(id, var, name, &type, &len) != NC_NOERR || len == 0 || type == NC_CHAR || type == NC_STRING) return {};
  std::vector<double> v(len);
  if (nc.get_att_double(id, var, name, v.data()) != NC_NOERR) return {};
  return v;
}

double default_fill(nc_type t) {
  switch (t) {
    case NC_BYTE: return NC_FILL_BYTE;
    case NC_SHORT: return NC_FILL_SHORT;
    case NC_INT: return NC_FILL_INT;
    case NC_FLOAT: return double(NC_FILL_FLOAT);
    case NC_DOUBLE: return NC_FILL_DOUBLE;
    case NC_UBYTE: return NC_FILL_UBYTE;
    case NC_USHORT: return NC_FILL_USHORT;
    case NC_UINT: return NC_FILL_UINT;
    default: return NC_FILL_DOUBLE;
  }
}

std::string variable_list(const NetcdfApi& nc, int id) {
  int n = 0;
  nc.inq_nvars(id, &n);
  std::string out;
  for (int v = 0; v < n; ++v) {
    char name[NC_MAX_NAME + 1] = {0};
    int ndims = 0;
    nc.inq_var(id, v, name, nullptr, &ndims, nullptr, nullptr);
    out += (out.empty() ? "" : ", ") + std::string(name) + "[" + std::to_string(ndims) + "-D]";
  }
  return out;
}

}  // namespace

Field read_netcdf_field(const std::string& path, const std::string& var_name) {
  const NetcdfApi& nc = netcdf_api(path);
  int id = -1;
  int rc = nc.open(path.c_str(), NC_NOWRITE, &id);
  require(rc == NC_NOERR, path, std::string("cannot open as netCDF: ") + nc.strerror(rc));
  std::unique_ptr<int, std::function<void(int*)>> guard(&id, [&](int* p) { nc.close(*p); });
  int var = -1;
  if (!var_name.empty()) {
    std::string name = var_name[0] == '/' ? var_name.substr(1) : var_name;
    require(nc.inq_varid(id, name.c_str(), &var) == NC_NOERR, path,
            "no variable '" + name + "' (variables: " + variable_list(nc, id) + ")");
  } else {
    // The first variable of rank 3 or 4 (time, [depth,] lat, lon).
    int n = 0;
    nc.inq_nvars(id, &n);
    for (int v = 0; v < n && var < 0; ++v) {
      int ndims = 0;
      nc.inq_var(id, v, nullptr, nullptr, &ndims, nullptr, nullptr);
      if (ndims == 3 || ndims == 4) var = v;
    }
    require(var >= 0, path, "no 3-D or 4-D variable (variables: " + variable_list(nc, id) + "); name one with --var");
  }
  char name[NC_MAX_NAME + 1] = {0};
  nc_type type;
  int ndims = 0, dimids[NC_MAX_VAR_DIMS];
  nc.inq_var(id, var, name, &type, &ndims, dimids, nullptr);
  require(ndims == 3 || ndims == 4, path, std::string("variable '") + name + "' has " + std::to_string(ndims) +
                                              " dimensions, expected [time][lat][lon] or [time][depth][lat][lon]");
  require(type != NC_CHAR && type != NC_STRING, path, std::string("variable '") + name + "' is not numeric");
  std::size_t dims[4] = {1, 1, 1, 1};
  std::size_t count = 1;
  for (int k = 0; k < ndims; ++k) {
    nc.inq_dimlen(id, dimids[k], &dims[k]);
    count *= dims[k];
  }
  require(count > 0, path, std::string("variable '") + name + "' is empty");
  std::vector<double> values(count);
  rc = nc.get_var_double(id, var, values.data());
  require(rc == NC_NOERR, path, std::string("reading '") + name + "': " + nc.strerror(rc));

  std::vector<double> missing = attribute(nc, id, var, "_FillValue");
  if (missing.empty()) missing.push_back(default_fill(type));
  for (double m : attribute(nc, id, var, "missing_value")) missing.push_back(m);
  auto is_missing = [&](double v) {
    if (std::isnan(v)) return true;  // a NaN fill value, or NaN used as the missing marker
    for (double m : missing)
      if (v == m) return true;
    return false;
  };
  auto scale = attribute(nc, id, var, "scale_factor");
  auto offset = attribute(nc, id, var, "add_offset");
  // Missing samples are compared in the packed values; the rest are unpacked.
  if (!scale.empty() || !offset.empty())
    for (double& v : values)
      if (!is_missing(v)) v = v * (scale.empty() ? 1.0 : scale[0]) + (offset.empty() ? 0.0 : offset[0]);
  const int T = int(dims[0]);
  const int D = ndims == 4 ? int(dims[1]) : 1;
  const int H = int(dims[ndims - 2]), W = int(dims[ndims - 1]);
  Field f = field_from_tdhw(values, T, D, H, W, is_missing, path + ": variable '" + name + "'");
  f.variable = name;
  return f;
}

}  // namespace hpv::simmat
