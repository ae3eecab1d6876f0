#include "json_file.h"

#include <fstream>

#include "core/error.h"
#include "io/atomic_file.h"

namespace hpv {

void write_json_file(const std::string& path, const nlohmann::json& j) {
  AtomicPath ap(path);
  {
    std::ofstream out(ap.temp());
    if (!out) throw Error(path + ": cannot open for writing");
    out << j.dump(2) << "\n";
    if (!out) throw Error(path + ": write failed");
  }
  ap.commit();
}

}  // namespace hpv
