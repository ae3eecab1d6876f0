// Particle data for lccvd: frames of N points in 2-D or 3-D, an optional box (periodic per axis
// when the file says so), and the readers of every input kind (README "lccvd"):
//   file.h5md / file.h5 / file.hdf5   H5MD (particles/<group>/position/value [T,N,D], box, step,
//                                     time) or plain HDF5 "file.h5[:/dataset]" [T,N,D] or [N,D]
//   file.xyz[.gz|.bz2]                XYZ text frames ("N", comment, "name x y z" lines)
//   file.lammpstrj / .dump[.gz|.bz2]  LAMMPS text dumps (ITEM: TIMESTEP / NUMBER OF ATOMS /
//                                     BOX BOUNDS / ATOMS id ... x y z), rows ordered by id
//   file.npy                          NumPy [N,D] or [T,N,D]
//   synthetic:NAME?k=v                embedded generators (generators.cpp)
// Coordinates are kept as float (4 bytes per coordinate): the exchange works on float points with
// double sites, which is what the 64-bytes-per-point budget allows.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace hpv::lccvd {

struct Box {
  bool known = false;  // lo/hi hold the domain
  std::array<double, 3> lo{0, 0, 0}, hi{0, 0, 0};
  std::array<bool, 3> periodic{false, false, false};
  bool any_periodic() const { return periodic[0] || periodic[1] || periodic[2]; }
};

struct Frame {
  std::vector<float> pos;  // N * dim coordinates, point-major
  std::int64_t step = 0;
  double time = 0;
};

struct Particles {
  int dim = 3;
  Box box;
  std::vector<Frame> frames;
  std::string source;  // what was read, for messages
  std::size_t count(std::size_t t) const { return frames[t].pos.size() / std::size_t(dim); }
};

struct ReadOptions {
  std::string group;  // H5MD particles group (default: the only one with position/value, else "all"/first)
  int first = 0;      // --steps A:B: frames [first, last) of the file; last < 0 means to the end
  int last = -1;
};

// Reads the input named by spec. Throws InputError("<spec>: ...") for an unknown format, a
// malformed file, NaN/infinite coordinates (naming frame and particle), a dimension other than
// 2 or 3, frames of different sizes, or a --steps range outside the file.
Particles read_particles(const std::string& spec, const ReadOptions& opt);

// "A:B", "A:", ":B", "A" (a single frame) -> opt.first/last; throws InputError.
void parse_steps(const std::string& text, ReadOptions* opt);

// Per-format readers (dispatched by read_particles on the extension).
Particles read_h5_particles(const std::string& path, const std::string& dataset, const ReadOptions& opt);
Particles read_xyz_particles(const std::string& path, const ReadOptions& opt);
Particles read_lammps_particles(const std::string& path, const ReadOptions& opt);
Particles read_npy_particles(const std::string& path, const ReadOptions& opt);
Particles make_synthetic_particles(const std::string& spec, const ReadOptions& opt);
std::string synthetic_particles_help();

// Checks coordinates (finite), dimension and equal frame sizes; wraps periodic axes into the box.
void finalize_particles(Particles& p, const std::string& where);

}  // namespace hpv::lccvd
