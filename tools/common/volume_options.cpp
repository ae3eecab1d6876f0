#include "volume_options.h"

namespace hpv {

void add_reader_options(CLI::App& app, ReaderOptions& opt) {
  // Validators run before the callbacks, so the callbacks may assume a well-formed value.
  CLI::Validator dims_ok(
      [](std::string& s) { return parse_dims(s) ? std::string() : "expected WxHxD with positive integers, e.g. 64x64x93"; },
      "WxHxD");
  CLI::Validator spacing_ok(
      [](std::string& s) { return parse_spacing(s) ? std::string() : "expected x,y,z with finite numbers > 0, e.g. 1,1,2.5"; },
      "X,Y,Z");
  app.add_option_function<std::string>("--dims", [&opt](const std::string& s) { opt.dims = *parse_dims(s); },
                                       "Voxel counts of a .raw/.raw.gz volume")
      ->type_name("WxHxD")
      ->check(dims_ok);
  app.add_option("--dtype", opt.dtype, "Sample type of a .raw/.raw.gz volume (i16 is stored as u16 + offset)")
      ->check(CLI::IsMember({"u8", "i16", "u16", "f32"}));
  app.add_option("--endian", opt.endian, "Byte order of a .raw/.raw.gz volume")
      ->check(CLI::IsMember({"little", "big"}))
      ->capture_default_str();
  app.add_option_function<std::string>("--spacing", [&opt](const std::string& s) { opt.spacing = *parse_spacing(s); },
                                       "Voxel spacing, overriding the file's")
      ->type_name("X,Y,Z")
      ->check(spacing_ok);
  app.add_option("--grid", opt.grid, "Grid of a .vdb file (default: the first float grid)")
      ->check([](const std::string& s) { return s.empty() ? std::string("grid name must not be empty") : std::string(); });
}

nlohmann::json reader_options_json(const ReaderOptions& r) {
  nlohmann::json j = nlohmann::json::object();
  if (r.dims[0] > 0) j["dims"] = r.dims;
  if (!r.dtype.empty()) j["dtype"] = r.dtype;
  if (!r.dtype.empty() || r.dims[0] > 0) j["endian"] = r.endian;
  if (r.spacing) j["spacing"] = {r.spacing->x, r.spacing->y, r.spacing->z};
  if (!r.grid.empty()) j["grid"] = r.grid;
  return j;
}

}  // namespace hpv
