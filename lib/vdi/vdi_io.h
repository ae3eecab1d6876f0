// VDI files: HDF5 artifacts "hpvkit.vdi/1" (artifact.h conventions, written atomically).
//
//   root attributes  hpvkit_format, hpvkit_version, tool, parameters (JSON: gamma,
//                    max_supersegments, half, step, ert, shading, skip, brick, background,
//                    transfer_function, and whatever the tool adds), inputs, created_utc, plus
//     camera         the generating camera (JSON, README "Camera JSON")
//     image_size     int32 [2]: width, height (= the camera's)
//     box_min/max    float64 [3]: the volume box
//     rgba_encoding  "float32" or "binary16"
//   /offsets  uint64  [H][W]  first supersegment of each pixel's list (row 0 = top row)
//   /counts   uint32  [H][W]  list lengths; the lists tile /depth and /rgba in row-major order
//   /depth    float32 [S][2]  front and back depth: ray parameter t along the normalized ray
//                             direction from the pixel's ray origin (the eye for perspective)
//   /rgba     [S][4]          non-premultiplied colour and the supersegment's opacity, float32,
//                             or with --half an IEEE binary16 HDF5 float type (H5Tcopy of
//                             H5T_IEEE_F32LE with fields 15/10/5/0/10, size 2, bias 15: what h5py
//                             and numpy read as float16). The bits are converted by
//                             float_to_half (vdi/half.h), not by HDF5. Depths always stay float32:
//                             binary16's 11 significant bits would misplace frustums.
#pragma once
#include <string>

#include "io/artifact.h"
#include "vdi/vdi.h"

namespace hpv {

inline constexpr const char* kVdiFormat = "hpvkit.vdi/1";

// Writes atomically (temporary name + rename). info.format is ignored (always kVdiFormat); the
// VDI's own parameters are merged under info.parameters. Throws Error when writing fails.
void write_vdi(const Vdi& v, const std::string& path, const ArtifactInfo& info);

// Reads and validates (validate_vdi): InputError naming the path for anything that is not a
// well-formed hpvkit.vdi/1 file.
Vdi read_vdi(const std::string& path);

// The binary16 storage of an opacity: a positive opacity never rounds to 0 (it would no longer
// be a supersegment) but to the smallest subnormal.
std::uint16_t opacity_to_half(float a);

}  // namespace hpv
