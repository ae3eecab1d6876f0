// synthetic:karman: velocity magnitude of a D2Q9 lattice-Boltzmann (BGK) flow past a cylinder.
#pragma once
#include "simmat/field.h"

namespace hpv::simmat {

struct KarmanParams {
  int w = 301, h = 101, t = 800;  // grid and number of sampled time steps
  double re = 100;                // Reynolds number from the cylinder diameter and inflow speed
  int every = 10;                 // lattice steps between samples
  int spinup = 4000;              // lattice steps before the first sample (the street forms)
};

// The cylinder's nodes are masked signals. Bit-identical for any OpenMP thread count (each node
// update reads only the previous step).
Field karman_field(const KarmanParams& p);

}  // namespace hpv::simmat
