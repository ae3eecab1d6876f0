// Sets an environment variable for a scope and restores what was there (the tools read their
// HPV_* overrides with getenv, so tests switch modes this way).
#pragma once

#include <cstdlib>
#include <optional>
#include <string>

namespace hpv {

class ScopedEnv {
 public:
  ScopedEnv(const char* name, const std::string& value) : name_(name) {
    // A copy: setenv may free the string getenv pointed to.
    if (const char* old = std::getenv(name)) old_ = old;
    setenv(name, value.c_str(), 1);
  }
  ~ScopedEnv() {
    if (old_) setenv(name_, old_->c_str(), 1); else unsetenv(name_);
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  std::optional<std::string> old_;
};

}  // namespace hpv
