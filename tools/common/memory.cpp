#include "common/memory.h"

#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace hpv {

void keep_freed_memory() {
#if defined(__GLIBC__)
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, std::numeric_limits<int>::max());
#endif
}

namespace {

constexpr const char* kTunable = "glibc.malloc.hugetlb=1";

// "always [madvise] never": the bracketed mode. Only in "madvise" mode does the tunable change
// anything ("always" gives huge pages without asking, "never" refuses them).
bool huge_pages_on_request_only() {
  std::ifstream f("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string line;
  return std::getline(f, line) && line.find("[madvise]") != std::string::npos;
}

}  // namespace

void use_huge_page_malloc(char** argv) {
#if defined(__GLIBC__) && defined(__linux__)
  const char* off = std::getenv("HPV_HUGE_PAGES");
  if (off && std::strcmp(off, "0") == 0) return;
  const char* env = std::getenv("GLIBC_TUNABLES");
  if (env && std::strstr(env, "glibc.malloc.hugetlb")) return;  // set already (by us or the user)
  if (!huge_pages_on_request_only()) return;
  const bool had = env != nullptr;
  const std::string old = had ? env : "";  // a copy: setenv may free the string env points to
  const std::string value = old.empty() ? std::string(kTunable) : old + ":" + kTunable;
  if (setenv("GLIBC_TUNABLES", value.c_str(), 1) != 0) return;
  execv("/proc/self/exe", argv);
  // The exec failed: go on with ordinary pages, leaving the environment as it was.
  if (had) setenv("GLIBC_TUNABLES", old.c_str(), 1);
  else unsetenv("GLIBC_TUNABLES");
#else
  (void)argv;
#endif
}

}  // namespace hpv
