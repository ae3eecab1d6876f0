// Raw fields: the volume reader's raw path with dims W x H x T (time is the slowest axis, as in
// the (x, y, t) space-time volumes simmat writes).
#include "simmat/field.h"

namespace hpv::simmat {

Field read_raw_field(const std::string& path, const ReaderOptions& opt) {
  AnyVolume any = read_raw(path, opt);
  return std::visit(
      [&](const auto& v) {
        const auto& d = v.grid.dims;
        std::vector<double> tdhw(v.data.size());
        for (std::size_t k = 0; k < v.data.size(); ++k) tdhw[k] = v.physical(v.data[k]);
        Field f = field_from_tdhw(tdhw, d[2], 1, d[1], d[0], [](double x) { return std::isnan(x); }, path);
        f.variable = "raw";
        return f;
      },
      any);
}

}  // namespace hpv::simmat
