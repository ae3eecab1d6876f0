// NumPy .npy arrays (format versions 1.0, 2.0, 3.0) with a strict header parser: the dict must
// hold exactly 'descr', 'fortran_order' and 'shape', the dtype must be a plain numeric one
// (f4, f8, i1..i8, u1..u8, either byte order), and the file size must match the shape.
// Shared by every reader of .npy files (simmat fields, lccvd particles).
#pragma once
#include <cstddef>
#include <string>
#include <vector>

namespace hpv {

struct NpyArray {
  std::vector<std::size_t> shape;  // logical (C-order) shape
  char kind = 0;                   // 'f', 'i', 'u'
  int item_size = 0;               // bytes per sample
  bool big_endian = false;
  bool fortran_order = false;
  std::string bytes;               // the raw data block (after the header)

  std::size_t count() const;
  // Sample at the logical multi-index idx (idx.size() == shape.size()), decoded to double.
  double at(const std::vector<std::size_t>& idx) const;
  // Sample number k of the raw data block (storage order), decoded to double.
  double raw(std::size_t k) const;
};

// Reads a whole .npy file; throws InputError("<path>: ...") on any malformation.
NpyArray read_npy(const std::string& path);

}  // namespace hpv
