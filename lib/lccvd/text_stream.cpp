#include "lccvd/text_stream.h"

#include <bzlib.h>
#include <zlib.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "core/error.h"
#include "io/atomic_file.h"

namespace hpv::lccvd {

struct TextStream::Impl {
  enum Kind { kPlain, kGzip, kBzip2 } kind = kPlain;
  std::FILE* file = nullptr;
  gzFile gz = nullptr;
  BZFILE* bz = nullptr;
  int bz_error = BZ_OK;
};

TextStream::TextStream(const std::string& path) : impl_(new Impl), path_(path) {
  std::string ext = path_extension(path);
  impl_->file = std::fopen(path.c_str(), "rb");
  require(impl_->file != nullptr, path, std::string("cannot open: ") + std::strerror(errno));
  if (ext == ".gz") {
    impl_->kind = Impl::kGzip;
    std::fclose(impl_->file);
    impl_->file = nullptr;
    impl_->gz = gzopen(path.c_str(), "rb");
    require(impl_->gz != nullptr, path, "cannot open as gzip");
  } else if (ext == ".bz2") {
    impl_->kind = Impl::kBzip2;
    impl_->bz = BZ2_bzReadOpen(&impl_->bz_error, impl_->file, 0, 0, nullptr, 0);
    require(impl_->bz_error == BZ_OK, path, "cannot open as bzip2");
  }
}

TextStream::~TextStream() {
  if (impl_->bz) BZ2_bzReadClose(&impl_->bz_error, impl_->bz);
  if (impl_->gz) gzclose(impl_->gz);
  if (impl_->file) std::fclose(impl_->file);
}

bool TextStream::fill() {
  if (eof_) return false;
  char chunk[1 << 16];
  int n = 0;
  switch (impl_->kind) {
    case Impl::kPlain:
      n = int(std::fread(chunk, 1, sizeof chunk, impl_->file));
      require(!std::ferror(impl_->file), path_, "read error");
      break;
    case Impl::kGzip:
      n = gzread(impl_->gz, chunk, sizeof chunk);
      require(n >= 0, path_, "corrupt gzip stream");
      break;
    case Impl::kBzip2:
      n = BZ2_bzRead(&impl_->bz_error, impl_->bz, chunk, sizeof chunk);
      require(impl_->bz_error == BZ_OK || impl_->bz_error == BZ_STREAM_END, path_, "corrupt bzip2 stream");
      if (impl_->bz_error == BZ_STREAM_END) eof_ = true;  // multi-stream files: first stream only
      break;
  }
  if (n == 0) eof_ = true;
  buf_.erase(0, pos_);
  pos_ = 0;
  buf_.append(chunk, std::size_t(n));
  return n > 0;
}

bool TextStream::next_line(std::string* line) {
  for (;;) {
    std::size_t nl = buf_.find('\n', pos_);
    if (nl != std::string::npos) {
      line->assign(buf_, pos_, nl - pos_);
      pos_ = nl + 1;
      break;
    }
    if (!fill()) {
      if (pos_ >= buf_.size()) return false;
      line->assign(buf_, pos_, std::string::npos);
      pos_ = buf_.size();
      break;
    }
  }
  if (!line->empty() && line->back() == '\r') line->pop_back();
  ++line_no_;
  return true;
}

}  // namespace hpv::lccvd
