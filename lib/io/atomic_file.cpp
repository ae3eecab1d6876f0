#include "atomic_file.h"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>

#include "core/error.h"

namespace hpv {

AtomicPath::AtomicPath(std::string target) : target_(std::move(target)) {
  // The temporary lives in the same directory so that rename() is atomic (same file system).
  temp_ = target_ + ".tmp." + std::to_string(::getpid());
}

AtomicPath::~AtomicPath() {
  if (!committed_) std::remove(temp_.c_str());
}

void AtomicPath::commit() {
  if (std::rename(temp_.c_str(), target_.c_str()) != 0)
    throw Error(target_ + ": cannot rename temporary file into place (" + std::strerror(errno) + ")");
  committed_ = true;
}

std::string path_extension(const std::string& path) {
  std::string base = path.substr(path.find_last_of('/') + 1);
  std::transform(base.begin(), base.end(), base.begin(), [](unsigned char c) { return std::tolower(c); });
  for (const char* compound : {".raw.gz", ".nii.gz", ".vdi.h5"}) {
    std::string cs(compound);
    if (base.size() > cs.size() && base.compare(base.size() - cs.size(), cs.size(), cs) == 0) return cs;
  }
  auto dot = base.find_last_of('.');
  return dot == std::string::npos ? std::string() : base.substr(dot);
}

}  // namespace hpv
