// Reading and writing volumes.
//
// Inputs (load_volume): .raw/.raw.gz (needs --dims and --dtype, or the "<path>.json" sidecar that
// save_volume writes), .nrrd/.nhdr, .nii/.nii.gz (NIfTI-1, needs nifticlib), .vdb (needs
// OpenVDB), .h5/.hdf5 (optionally "file.h5:/dataset"), and "synthetic:NAME?k=v&...".
//
// Stored types are u8, u16 and f32 (volume.h). Other sample types are mapped as follows:
//   int16           -> u16 with stored = raw + 32768 and value_offset -= 32768*value_scale, so
//                      CT data keeps 2 bytes a voxel and its exact physical values;
//   anything else   -> f32 (int8, int32, uint32, int64, uint64, double; int32/64 values above
//                      2^24 and doubles lose precision).
// A file's own physical mapping (NIfTI scl_slope/scl_inter, HDF5 value_scale/value_offset)
// becomes value_scale/value_offset.
//
// Geometry: voxel (i,j,k) is centred at origin + (i+0.5)*spacing (volume.h). Oblique or flipped
// NRRD space directions, NIfTI affines and rotated VDB transforms are treated as axis-aligned:
// spacing = the lengths of the axis vectors, origin = the world position of the first voxel's
// centre minus half a voxel. Nothing is printed about it.
//
// Every problem with an input is an InputError whose message starts with the path.
#pragma once
#include <array>
#include <optional>
#include <string>

#include "core/volume.h"
#include "io/artifact.h"

namespace hpv {

// The format tag of volume artifacts (.h5 root attribute, .raw sidecar, .vdb grid metadata).
inline constexpr const char* kVolumeFormat = "hpvkit.volume/1";

struct ReaderOptions {
  std::array<int, 3> dims{0, 0, 0};  // --dims WxHxD (required for .raw/.raw.gz without sidecar)
  std::string dtype;                 // --dtype u8|i16|u16|f32 (required for raw without sidecar)
  std::string endian = "little";     // --endian little|big
  std::optional<Vec3d> spacing;      // --spacing x,y,z (overrides the file's; origin is kept)
  std::string grid;                  // --grid NAME for .vdb (default: the first float grid)
};

// Reads a volume and finalizes it (range computed, NaN/Inf refused, sizes checked).
// Options that do not apply to the format (e.g. --dims for a .nrrd) are ignored.
AnyVolume load_volume(const std::string& spec, const ReaderOptions& opt = {});

// Writes .h5 (dataset /volume), .vdb (float grid "density" of physical values) or .raw (stored
// samples in host byte order + "<path>.json" sidecar), atomically. info.format is ignored: the
// file is always a kVolumeFormat artifact. Throws InputError for an unsupported extension and
// Error when writing fails.
void save_volume(const AnyVolume& v, const std::string& path, const ArtifactInfo& info);

// Parsers shared with the command-line options: "WxHxD" (each 1..2^31-1) and "x,y,z" (finite,
// > 0). nullopt if malformed.
std::optional<std::array<int, 3>> parse_dims(const std::string& s);
std::optional<Vec3d> parse_spacing(const std::string& s);

// ---- per-format entry points (load_volume/save_volume dispatch here; the readers do not
// finalize and do not apply ReaderOptions::spacing).
AnyVolume read_raw(const std::string& path, const ReaderOptions& opt);
AnyVolume read_nrrd(const std::string& path);
AnyVolume read_nifti(const std::string& path);
AnyVolume read_vdb(const std::string& path, const std::string& grid_name);
// dataset "" picks /volume, else the only 3-D dataset in the file.
AnyVolume read_h5_volume(const std::string& path, const std::string& dataset);

void write_raw(const AnyVolume& v, const std::string& path, const ArtifactInfo& info);
void write_h5_volume(const AnyVolume& v, const std::string& path, const ArtifactInfo& info);
void write_vdb(const AnyVolume& v, const std::string& path, const ArtifactInfo& info);

}  // namespace hpv
