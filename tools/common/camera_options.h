// The camera options every rendering tool shares: --camera CAM.json | --orbit AZ,EL[,DIST] |
// --path PATH.json --frame K/N, and --size WxH.
#pragma once
#include <string>

#include "core/camera.h"
#include "core/volume.h"

namespace hpv {

struct CameraOptions {
  std::string camera_path;  // --camera
  std::string orbit;        // --orbit AZ,EL[,DIST] (degrees; DIST in bounding-sphere radii, > 1)
  std::string size;         // --size WxH (overrides the camera file's size)
  std::string path;         // --path PATH.json: a camera path (core/camera_path.h) ...
  std::string frame;        // --frame K/N: ... its frame K of N, K = 1..N (one job per frame)
};

// --frame K/N of a camera path: the time t0 + (K-1)(t1-t0)/(N-1) over the path's keyframe
// range [t0, t1] (N = 1: t0), the same times as CameraPath::sample(N). Throws InputError naming
// --frame unless 1 <= K <= N.
double frame_time(const std::string& frame, double t0, double t1);

// The camera the options select for a volume box; `default_orbit` applies when neither --camera
// nor --orbit is given (empty: then one of them is required). Throws InputError naming the option.
Camera pick_camera(const CameraOptions& o, const Grid& g, const std::string& default_orbit);

}  // namespace hpv
