// Sample decoding shared by the readers: every format ends in "N samples of some type and byte
// order, at some place", which these helpers turn into a stored volume (types as in
// volume_io.h), checking sizes against the file before anything large is allocated.
#pragma once
#include <cstdint>
#include <functional>
#include <string>

#include "core/volume.h"

namespace hpv::rawio {

enum class Sample { I8, U8, I16, U16, I32, U32, I64, U64, F32, F64 };
std::size_t sample_size(Sample t);
const char* sample_name(Sample t);  // "u8", "i16", "f64", ...
bool host_big_endian();

// Fills exactly n bytes at dst or throws. decode_samples calls it once, for all the data.
using ByteSource = std::function<void(unsigned char* dst, std::size_t n)>;

// Reads g.voxel_count() samples of type t (byte order big_endian) through `read` and converts
// them to the stored type. scale/offset: the file's mapping, physical = sample*scale + offset.
AnyVolume decode_samples(const ByteSource& read, Sample t, bool big_endian, const Grid& g,
                         double scale, double offset, const std::string& where);

// Throws Error("<where>: out of memory: ...") if `bytes` exceeds this machine's physical
// memory, so a sparse grid or a header with absurd sizes does not take the machine down.
void check_allocation(std::uint64_t bytes, const std::string& where);

// Size of `path` in bytes; InputError "<where>: cannot open: <strerror>" if it cannot be read.
std::uint64_t file_size(const std::string& path, const std::string& where);

// Uncompressed samples at byte `offset` of `path`; the rest of the file must be exactly the data
// (else InputError stating expected and actual bytes).
// scale/offset as for decode_samples.
AnyVolume read_raw_samples(const std::string& path, std::uint64_t offset, Sample t, bool big_endian,
                           const Grid& g, const std::string& where, double scale = 1.0, double offset_value = 0.0);

// Samples in a gzip stream that starts at byte `offset` of `path`, after `skip` decompressed
// bytes; the stream must end exactly after the data (truncation is detected at its end).
AnyVolume read_gzip_samples(const std::string& path, std::uint64_t offset, std::uint64_t skip, Sample t,
                            bool big_endian, const Grid& g, const std::string& where, double scale = 1.0,
                            double offset_value = 0.0);

// "32x32x32 u8": the layout that a size message talks about.
std::string layout_text(const Grid& g, Sample t);

}  // namespace hpv::rawio
