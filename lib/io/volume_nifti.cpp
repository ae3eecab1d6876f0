// NIfTI-1 volumes (.nii, .nii.gz) through nifticlib. Spacing comes from pixdim; the first voxel's
// centre from the sform if set, else the qform, else the grid starts at 0. The affine's rotation
// is dropped (the grid is treated as axis-aligned). scl_slope/scl_inter, when the slope is a
// finite non-zero number (the format's rule for "scaling applies"), become value_scale and
// value_offset.
#include <nifti1_io.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>

#include "core/error.h"
#include "io/atomic_file.h"
#include "io/raw_reader.h"
#include "io/volume_io.h"

namespace hpv {
namespace {

using rawio::Sample;
using NiftiPtr = std::unique_ptr<nifti_image, void (*)(nifti_image*)>;
constexpr int kMsbFirst = 2;  // nifti_image::byteorder of big-endian files (MSB_FIRST, private to nifticlib)

Sample nifti_sample(int datatype, const std::string& path) {
  switch (datatype) {
    case DT_INT8: return Sample::I8;
    case DT_UINT8: return Sample::U8;
    case DT_INT16: return Sample::I16;
    case DT_UINT16: return Sample::U16;
    case DT_INT32: return Sample::I32;
    case DT_UINT32: return Sample::U32;
    case DT_INT64: return Sample::I64;
    case DT_UINT64: return Sample::U64;
    case DT_FLOAT32: return Sample::F32;
    case DT_FLOAT64: return Sample::F64;
    default:
      throw InputError(path + ": NIfTI datatype " + nifti_datatype_string(datatype) +
                       " is not supported (only scalar integer and float types)");
  }
}

void check_dimensions(const nifti_image& nim, const std::string& path) {
  std::string shape;
  for (int a = 1; a <= std::max(nim.ndim, 3); ++a) shape += (a > 1 ? "x" : "") + std::to_string(nim.dim[a]);
  require(nim.ndim >= 3, path, "is a " + std::to_string(nim.ndim) + "-D image (" + shape + "); only 3-D volumes are supported");
  for (int a = 4; a <= nim.ndim && a <= 7; ++a)
    require(nim.dim[a] == 1, path, "is " + std::to_string(nim.ndim) + "-D (" + shape + "); only 3-D volumes are supported");
  require(nim.nx >= 1 && nim.ny >= 1 && nim.nz >= 1, path, "bad dimensions " + shape);
}

// nifticlib allocates what the header says and zero-fills data missing from a short file
// without a word: check that the file holds it all first.
void check_size(const nifti_image& nim, const std::string& path) {
  const std::uint64_t data = std::uint64_t(nim.nvox) * std::uint64_t(nim.nbyper);
  const std::uint64_t size = rawio::file_size(path, path);
  const std::uint64_t need = std::uint64_t(nim.iname_offset) + data;
  require(size >= need, path,
          "file is " + std::to_string(size) + " bytes, expected " + std::to_string(need) + " bytes (header + data)");
  rawio::check_allocation(data, path);
}

double valid_spacing(float p) { return std::isfinite(p) && p != 0 ? std::abs(double(p)) : 1.0; }

Grid nifti_grid(const nifti_image& nim) {
  Grid g;
  g.dims = {nim.nx, nim.ny, nim.nz};
  g.spacing = {valid_spacing(nim.pixdim[1]), valid_spacing(nim.pixdim[2]), valid_spacing(nim.pixdim[3])};
  const mat44* m = nim.sform_code > 0 ? &nim.sto_xyz : nim.qform_code > 0 ? &nim.qto_xyz : nullptr;
  if (m) {
    // The affine maps voxel (0,0,0)'s centre to its translation column; our origin is the corner.
    Vec3d centre(m->m[0][3], m->m[1][3], m->m[2][3]);
    g.origin = centre - 0.5 * g.spacing;
  }
  return g;
}

// nifticlib prints some header errors to stderr whatever its debug level, so the checks it
// would make first are made here.
void check_header(const std::string& path) {
  nifti_1_header h{};
  gzFile gz = gzopen(path.c_str(), "rb");  // reads uncompressed files as they are
  require(gz != nullptr, path, "cannot open");
  const int n = gzread(gz, &h, sizeof h);
  gzclose(gz);
  require(n == int(sizeof h), path, "not a NIfTI-1 file (shorter than the 348-byte header)");
  int swapped_size = h.sizeof_hdr;
  nifti_swap_4bytes(1, &swapped_size);
  require(h.sizeof_hdr != 540 && swapped_size != 540, path, "is a NIfTI-2 file; only NIfTI-1 is supported");
  require(h.sizeof_hdr == 348 || swapped_size == 348, path, "not a NIfTI-1 file (the header size field is not 348)");
  if (h.sizeof_hdr != 348) {  // the other byte order
    nifti_swap_2bytes(8, h.dim);
    nifti_swap_2bytes(1, &h.datatype);
  }
  require(std::memcmp(h.magic, "n+1", 4) == 0, path, "not a single-file NIfTI-1 image (magic is not 'n+1')");
  require(h.dim[0] >= 1 && h.dim[0] <= 7 && h.dim[1] >= 1, path, "bad NIfTI header: invalid dim[]");
  require(h.datatype != DT_UNKNOWN && h.datatype != DT_BINARY, path, "NIfTI datatype " +
          std::string(nifti_datatype_string(h.datatype)) + " is not supported (only scalar integer and float types)");
}

}  // namespace

AnyVolume read_nifti(const std::string& path) {
  nifti_set_debug_level(0);  // nifticlib prints diagnostics to stderr otherwise
  check_header(path);
  NiftiPtr nim(nifti_image_read(path.c_str(), /*read_data=*/0), &nifti_image_free);
  require(nim != nullptr, path, "not a readable NIfTI-1 file (bad, truncated or unsupported header)");
  check_dimensions(*nim, path);
  const Sample sample = nifti_sample(nim->datatype, path);
  double scale = 1.0, offset = 0.0;
  if (std::isfinite(nim->scl_slope) && nim->scl_slope != 0) {
    scale = nim->scl_slope;
    offset = std::isfinite(nim->scl_inter) ? nim->scl_inter : 0.0;
  }
  const Grid g = nifti_grid(*nim);
  if (path_extension(path) == ".nii.gz") {
    // Our own gzip reader: it notices a truncated stream, which nifticlib would zero-fill.
    return rawio::read_gzip_samples(path, 0, std::uint64_t(nim->iname_offset), sample, nim->byteorder == kMsbFirst,
                                    g, path, scale, offset);
  }
  check_size(*nim, path);
  require(nifti_image_load(nim.get()) >= 0 && nim->data != nullptr, path,
          "cannot read the image data (damaged file)");
  auto read = [&](unsigned char* dst, std::size_t n) { std::memcpy(dst, nim->data, n); };
  // nifti_image_load has already swapped the data into host order.
  return rawio::decode_samples(read, sample, rawio::host_big_endian(), g, scale, offset, path);
}

}  // namespace hpv
