// Building the macrocell grid: per-brick value ranges (once per volume) and their
// classification through a transfer function (once per TF).
#pragma once
#include <cstdint>
#include <vector>

#include "core/macrocell.h"
#include "core/transfer_function.h"
#include "core/volume.h"

namespace hpv {

constexpr int kDefaultBrick = 8;

struct MacrocellGrid {
  int brick = kDefaultBrick;
  int bx = 0, by = 0, bz = 0;
  Vec3d origin, brick_size;
  // Range of the stored values that trilinear samples inside each brick can take: the brick's
  // voxels plus a one-voxel apron (the stencil of a sample near a face reaches one voxel out).
  std::vector<float> lo, hi;
  std::vector<std::uint8_t> opaque;  // filled by classify_macrocells
};

template <class T>
MacrocellGrid build_macrocells(const Volume<T>& v, int brick = kDefaultBrick);
MacrocellGrid build_macrocells(const AnyVolume& v, int brick = kDefaultBrick);

// Marks a brick opaque unless the TF's alpha is 0 over its whole range (stored value s maps to
// TF coordinate s * tf_scale + tf_offset). Decided by the exact TF and, for the fast path, the
// lookup table it samples; a brick is transparent only if both say so.
void classify_macrocells(MacrocellGrid& g, const TransferFunction& tf, const std::vector<Vec4f>& lut,
                         double tf_scale, double tf_offset);

// True if the TF's alpha is 0 for every stored value in [lo, hi] (mapped by tf_scale and
// tf_offset), by the exact TF and by the lookup table (if not empty).
bool range_is_transparent(const TransferFunction& tf, const std::vector<Vec4f>& lut, double lo, double hi,
                          double tf_scale, double tf_offset);

MacrocellView macrocell_view(const MacrocellGrid& g);

// Fraction of bricks that are transparent (for stats).
double transparent_fraction(const MacrocellGrid& g);

// With no transparent brick the DDA can skip nothing and is pure overhead (measured on the
// H100: 1.34-1.66x the plain kernel's time on Shepp-Logan 512^3, where the TF leaves no brick
// transparent): the drivers then take the plain path, which gives the same image.
inline bool macrocells_can_skip(double transparent_fraction) { return transparent_fraction > 0; }
inline constexpr const char* kMacrocellPlainNote = "macrocell (no transparent brick: plain path)";

}  // namespace hpv
