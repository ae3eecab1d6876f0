// Line-by-line reading of text files that may be gzip (.gz, zlib) or bzip2 (.bz2, libbz2)
// compressed, so LAMMPS dumps and XYZ trajectories are read without unpacking them first.
#pragma once
#include <memory>
#include <string>

namespace hpv::lccvd {

class TextStream {
 public:
  explicit TextStream(const std::string& path);  // InputError if it cannot be opened
  ~TextStream();
  TextStream(const TextStream&) = delete;
  TextStream& operator=(const TextStream&) = delete;
  // Next line without its '\n' (and '\r'); false at the end. InputError on a corrupt stream.
  bool next_line(std::string* line);
  std::size_t line_number() const { return line_no_; }
  const std::string& path() const { return path_; }

 private:
  bool fill();  // refills buf_, false at the end
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string path_, buf_;
  std::size_t pos_ = 0, line_no_ = 0;
  bool eof_ = false;
};

}  // namespace hpv::lccvd
