#include "cli.h"

#include <sys/resource.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <iostream>
#include <new>

#include "core/error.h"
#include "core/version.h"
#include "io/atomic_file.h"

namespace hpv {

namespace {
// CLI11 reports --help as an exception too; carry its output and exit code to run_tool.
struct HelpExit {
  int code;
};
}  // namespace

int run_tool(const char* tool, const std::function<int()>& body) {
  try {
    return body();
  } catch (const HelpExit& h) {
    return h.code;
  } catch (const InputError& e) {
    std::cerr << tool << ": error: " << e.what() << "\n";
    return 2;
  } catch (const std::bad_alloc&) {
    std::cerr << tool << ": error: out of memory\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << tool << ": error: " << e.what() << "\n";
    return 1;
  }
}

void add_version_flag(CLI::App& app, const char* tool) {
  app.set_version_flag("--version", std::string(tool) + " (hpvkit " + version() + ") features: " + build_features());
}

void parse_cli(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    app.exit(e);
    throw HelpExit{0};
  } catch (const CLI::CallForAllHelp& e) {
    app.exit(e);
    throw HelpExit{0};
  } catch (const CLI::CallForVersion& e) {
    app.exit(e);
    throw HelpExit{0};
  } catch (const CLI::ParseError& e) {
    throw InputError(e.what() + std::string(" (see --help)"));
  }
}

std::uint64_t peak_rss_bytes() {
  struct rusage ru {};
  getrusage(RUSAGE_SELF, &ru);
  return std::uint64_t(ru.ru_maxrss) * 1024;  // Linux reports KiB
}

std::uint64_t current_rss_bytes() {
  std::ifstream in("/proc/self/statm");
  std::uint64_t pages_total = 0, pages_resident = 0;
  in >> pages_total >> pages_resident;
  return pages_resident * std::uint64_t(sysconf(_SC_PAGESIZE));
}

void parse_size(const std::string& s, const std::string& option, int* w, int* h) {
  int a = 0, b = 0;
  char x = 0, extra = 0;
  if (std::sscanf(s.c_str(), "%d%c%d%c", &a, &x, &b, &extra) != 3 || (x != 'x' && x != 'X') || a < 1 ||
      b < 1 || a > 32768 || b > 32768)
    throw InputError(option + ": expected WxH with 1 <= W, H <= 32768 (got '" + s + "')");
  *w = a;
  *h = b;
}

}  // namespace hpv
