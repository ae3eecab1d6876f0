// Runs a built tool as a subprocess (tests of exit codes and messages, as users see them).
#pragma once
#include <string>

namespace hpv::test {

struct ToolResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr together
};

// `tool` is a name under HPV_BIN_DIR; `args` is appended to the shell command line verbatim.
ToolResult run_tool(const std::string& tool, const std::string& args);
// Runs a shell command line (e.g. mpirun ... render ...), stdout and stderr together.
ToolResult run_shell(const std::string& command);

// A fresh empty directory under the system temp dir, removed by the destructor.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  const std::string& path() const { return path_; }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

bool file_exists(const std::string& path);
std::string shared_data(const std::string& relative);  // HPV_TEST_DATA_DIR + "/" + relative

}  // namespace hpv::test
