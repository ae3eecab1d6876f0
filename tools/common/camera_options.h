// The camera options every rendering tool shares: --camera CAM.json | --orbit AZ,EL[,DIST], --size WxH.
#pragma once
#include <string>

#include "core/camera.h"
#include "core/volume.h"

namespace hpv {

struct CameraOptions {
  std::string camera_path;  // --camera
  std::string orbit;        // --orbit AZ,EL[,DIST] (degrees; DIST in bounding-sphere radii, > 1)
  std::string size;         // --size WxH (overrides the camera file's size)
};

// The camera the options select for a volume box; `default_orbit` applies when neither --camera
// nor --orbit is given (empty: then one of them is required). Throws InputError naming the option.
Camera pick_camera(const CameraOptions& o, const Grid& g, const std::string& default_orbit);

}  // namespace hpv
