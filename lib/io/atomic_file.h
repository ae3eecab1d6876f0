// Artifacts are written to a temporary name beside the target and renamed on success, so a
// killed job leaves no half-written file under the real name.
#pragma once
#include <string>

namespace hpv {

class AtomicPath {
 public:
  explicit AtomicPath(std::string target);
  ~AtomicPath();  // removes the temporary file unless commit() succeeded
  AtomicPath(const AtomicPath&) = delete;
  AtomicPath& operator=(const AtomicPath&) = delete;

  const std::string& temp() const { return temp_; }
  const std::string& target() const { return target_; }
  // Renames the temporary file onto the target; throws hpv::Error on failure.
  void commit();

 private:
  std::string target_, temp_;
  bool committed_ = false;
};

// Lower-case extension of a path including compound ones we care about (".raw.gz", ".nii.gz").
std::string path_extension(const std::string& path);

}  // namespace hpv
