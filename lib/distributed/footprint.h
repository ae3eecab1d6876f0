// The pixels whose rays can pass through a box: the bounding rectangle of its projected
// corners, one pixel wider on each side for rounding. A box straddling the eye plane
// (perspective) covers the whole image, one wholly behind it none.
#pragma once
#include "core/camera.h"
#include "core/vec.h"
#include "distributed/pixel_rect.h"

namespace hpv {

PixelRect box_footprint(const Camera& cam, Vec3d bmin, Vec3d bmax);

}  // namespace hpv
