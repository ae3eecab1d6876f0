// Time-dependent scalar fields for simmat: S spatial signals of T time steps each.
//
// A field [T][D][H][W] (D = 1 for 2-D fields) is stored signal-major, data[s*T + t], with the
// spatial index s = (z*H + y)*W + x, because every task of Sec. 3.1 walks whole signals.
// A signal whose samples are missing (netCDF _FillValue/missing_value, NaN in a source that marks
// missing data that way) is masked: it takes part in no matrix and yields no lines, instead of
// being read as zeros (land in ocean data).
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "core/error.h"
#include "io/volume_io.h"

namespace hpv::simmat {

struct Field {
  int T = 0, D = 1, H = 1, W = 1;
  std::vector<float> data;        // [S][T], physical values (masked signals hold 0)
  std::vector<std::uint8_t> masked;  // [S], 1 = signal excluded
  std::string source;             // the input spec
  std::string variable;           // the dataset or variable that was read

  std::size_t signals() const { return std::size_t(D) * H * W; }
  const float* signal(std::size_t s) const { return data.data() + s * std::size_t(T); }
  float* signal(std::size_t s) { return data.data() + s * std::size_t(T); }
};

struct FieldOptions {
  std::string var;             // --var: netCDF variable or HDF5 dataset (default: the only/first 3-D+ one)
  ReaderOptions raw;           // .raw/.raw.gz: --dims WxHxT --dtype ...
  std::array<int, 2> grid{0, 0};  // --grid WxH: spatial layout of a 2-D .npy [S][T]
};

// Reads a field: "file.h5[:/dataset]", "file.nc", "file.npy", "file.raw[.gz]" or
// "synthetic:NAME?k=v". Throws InputError "<spec>: <problem>" for every bad input (unknown
// variable, wrong rank, T < 2, every signal missing, NaN or Inf that is not marked missing).
Field load_field(const std::string& spec, const FieldOptions& opt = {});

// Builds a Field from samples in [T][D][H][W] order; `missing(v)` says which samples are missing.
// A signal with any missing sample is masked. NaN/Inf not declared missing are refused.
template <class Missing>
Field field_from_tdhw(const std::vector<double>& tdhw, int T, int D, int H, int W, Missing missing,
                      const std::string& where);

// Per-format readers (load_field dispatches here).
Field read_npy_field(const std::string& path, const FieldOptions& opt);
Field read_netcdf_field(const std::string& path, const std::string& var);
Field read_h5_field(const std::string& path, const std::string& dataset);
Field read_raw_field(const std::string& path, const ReaderOptions& opt);

// Embedded fields, spec without the "synthetic:" prefix:
//   chirp-pair  t[600] dx[0.1]: two signals (W = 2) sin(x) and sin(0.01 x^2 + 0.1 x), x = t*dx (Fig. 3.4)
//   regions     w[32] h[32] t[320]: four quadrants oscillating at periods 16/32/32/16 during known
//               time windows, zero elsewhere (ground truth: regions_truth)
//   karman      w[301] h[101] t[800] re[150] every[10] spinup[4000]: velocity magnitude of a D2Q9
//               lattice-Boltzmann flow past a cylinder, sampled every `every` steps after spin-up
Field make_synthetic_field(const std::string& spec);
// Ground-truth label of each space-time voxel of synthetic:regions, [T][H][W] (0 = inactive).
std::vector<int> regions_truth(int w, int h, int t);

// Implementation of the template above, kept here so every reader shares it.
template <class Missing>
Field field_from_tdhw(const std::vector<double>& tdhw, int T, int D, int H, int W, Missing missing,
                      const std::string& where) {
  Field f;
  f.T = T; f.D = D; f.H = H; f.W = W;
  const std::size_t S = f.signals();
  f.data.assign(S * std::size_t(T), 0.f);
  f.masked.assign(S, 0);
  for (std::size_t s = 0; s < S; ++s) {
    for (int t = 0; t < T; ++t) {
      double v = tdhw[std::size_t(t) * S + s];
      if (missing(v)) { f.masked[s] = 1; break; }
      if (!std::isfinite(v))
        throw InputError(where + ": non-finite value at time " + std::to_string(t) + ", signal " +
                         std::to_string(s) + " (not marked as missing)");
      f.data[s * T + t] = float(v);
    }
    if (f.masked[s]) std::fill(f.data.begin() + s * T, f.data.begin() + (s + 1) * T, 0.f);
  }
  std::size_t valid = 0;
  for (auto m : f.masked) valid += !m;
  if (valid == 0) throw InputError(where + ": every signal is missing (masked)");
  return f;
}

}  // namespace hpv::simmat
