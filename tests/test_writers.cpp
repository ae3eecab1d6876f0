// Volume writers: every writer's output reads back as the same volume (exactly: grid, stored
// type, mapping, values), leaves no temporary file, and refuses what it cannot write.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "core/error.h"
#include "io/artifact.h"
#include "io/volume_io.h"
#include "support/run_tool.h"

namespace hpv {
namespace {

using test::TempDir;

Grid make_grid(int nx, int ny, int nz, Vec3d spacing, Vec3d origin) {
  Grid g;
  g.dims = {nx, ny, nz};
  g.spacing = spacing;
  g.origin = origin;
  return g;
}

template <class T, class F>
AnyVolume make_volume(const Grid& g, double scale, double offset, F value) {
  Volume<T> v;
  v.grid = g;
  v.value_scale = scale;
  v.value_offset = offset;
  for (int k = 0; k < g.dims[2]; ++k)
    for (int j = 0; j < g.dims[1]; ++j)
      for (int i = 0; i < g.dims[0]; ++i) v.data.push_back(T(value(i, j, k)));
  AnyVolume any = std::move(v);
  finalize_volume(any, "test volume");
  return any;
}

// Test volumes: non-dyadic spacings and origins (exactness must not depend on luck), zero
// voxels including whole boundary slices (a sparse writer would shrink the box), and a
// value mapping on the integer types.
std::vector<std::pair<std::string, AnyVolume>> test_volumes() {
  std::vector<std::pair<std::string, AnyVolume>> out;
  out.emplace_back("u8", make_volume<std::uint8_t>(make_grid(5, 4, 3, {0.1, 0.25, 2.0 / 3}, {-12.8, 7.1, 0.3}), 1, 0,
                                                   [](int i, int j, int k) { return k == 0 ? 0 : (i * 37 + j * 11 + k) % 256; }));
  out.emplace_back("u8 scaled", make_volume<std::uint8_t>(make_grid(3, 3, 3, {1, 1, 1}, {0, 0, 0}), 0.5, 3.0,
                                                          [](int i, int j, int k) { return i == 2 ? 0 : 255 - i - 3 * j - 9 * k; }));
  out.emplace_back("u16 CT", make_volume<std::uint16_t>(make_grid(6, 5, 4, {3.2, 3.2, 1.5}, {-100.3, 0, 55.55}), 1, -32768,
                                                        [](int i, int j, int k) { return i == 0 ? 0 : 32768 - 1024 + i * 1000 + j * 77 + k * 5; }));
  out.emplace_back("f32", make_volume<float>(make_grid(4, 3, 5, {0.7, 0.3, 0.9}, {-0.05, 1e-3, 123.456}), 1, 0,
                                             [](int i, int j, int k) { return k == 4 ? 0.0 : std::sin(i + 0.1 * j) * 1e3 - k * 0.001; }));
  return out;
}

template <class T>
void expect_same(const Volume<T>& a, const Volume<T>& b) {
  EXPECT_EQ(a.grid.dims, b.grid.dims);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(a.grid.spacing[i], b.grid.spacing[i]) << "spacing " << i;
    EXPECT_EQ(a.grid.origin[i], b.grid.origin[i]) << "origin " << i;
  }
  EXPECT_EQ(a.value_scale, b.value_scale);
  EXPECT_EQ(a.value_offset, b.value_offset);
  EXPECT_EQ(a.min_value, b.min_value);
  EXPECT_EQ(a.max_value, b.max_value);
  EXPECT_EQ(a.data, b.data);
}

void expect_same(const AnyVolume& a, const AnyVolume& b) {
  ASSERT_EQ(dtype_of(a), dtype_of(b));
  std::visit([&](const auto& x) { expect_same(x, std::get<std::decay_t<decltype(x)>>(b)); }, a);
}

std::vector<std::string> dir_listing(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

ArtifactInfo test_info() {
  ArtifactInfo info;
  info.tool = "test_writers";
  info.parameters = {{"n", 3}, {"mode", "exact"}};
  info.inputs = {"synthetic:sphere?n=8", "a.raw"};
  return info;
}

TEST(WriterH5, RoundTripExact) {
  for (const auto& [name, vol] : test_volumes()) {
    SCOPED_TRACE(name);
    TempDir dir;
    const std::string path = dir.file("v.h5");
    save_volume(vol, path, test_info());
    expect_same(load_volume(path), vol);
    expect_same(load_volume(path + ":/volume"), vol);
    EXPECT_EQ(dir_listing(dir.path()), std::vector<std::string>{"v.h5"});
  }
}

TEST(WriterH5, CarriesArtifactAttributes) {
  TempDir dir;
  const std::string path = dir.file("v.h5");
  ArtifactInfo info = test_info();
  info.format = "something else";  // ignored: a volume file is always hpvkit.volume/1
  save_volume(test_volumes()[0].second, path, info);
  ArtifactInfo back = read_artifact_attributes(path);
  EXPECT_EQ(back.format, "hpvkit.volume/1");
  EXPECT_EQ(back.tool, "test_writers");
  EXPECT_EQ(back.parameters, info.parameters);
  EXPECT_EQ(back.inputs, info.inputs);
  EXPECT_EQ(back.version, HPV_VERSION);
  EXPECT_NO_THROW(require_artifact_format(path, kVolumeFormat));
}

TEST(WriterH5, OverwritesExistingFile) {
  TempDir dir;
  const std::string path = dir.file("v.h5");
  auto vols = test_volumes();
  save_volume(vols[0].second, path, test_info());
  save_volume(vols[3].second, path, test_info());
  expect_same(load_volume(path), vols[3].second);
}

TEST(WriterRaw, RoundTripExactThroughSidecar) {
  for (const auto& [name, vol] : test_volumes()) {
    SCOPED_TRACE(name);
    TempDir dir;
    const std::string path = dir.file("v.raw");
    save_volume(vol, path, test_info());
    EXPECT_EQ(dir_listing(dir.path()), (std::vector<std::string>{"v.raw", "v.raw.json"}));
    EXPECT_EQ(std::filesystem::file_size(path), stored_bytes(vol));
    expect_same(load_volume(path), vol);  // no --dims/--dtype: the sidecar describes the file
  }
}

TEST(WriterRaw, SidecarContentAndOptionsOverride) {
  TempDir dir;
  const std::string path = dir.file("ct.raw");
  const AnyVolume vol = test_volumes()[2].second;  // u16 with offset -32768
  save_volume(vol, path, test_info());
  nlohmann::json j = nlohmann::json::parse(std::ifstream(path + ".json"));
  EXPECT_EQ(j["hpvkit_format"], "hpvkit.volume/1");
  EXPECT_EQ(j["dims"], nlohmann::json::array({6, 5, 4}));
  EXPECT_EQ(j["dtype"], "u16");
  EXPECT_EQ(j["value_offset"], -32768.0);
  EXPECT_EQ(j["tool"], "test_writers");
  // Explicit options describe the file instead (here: the same bytes as signed i16).
  ReaderOptions opt;
  opt.dims = {6, 5, 4};
  opt.dtype = "u16";
  AnyVolume plain = load_volume(path, opt);
  EXPECT_EQ(std::get<Volume<std::uint16_t>>(plain).value_offset, 0.0);
  EXPECT_EQ(std::get<Volume<std::uint16_t>>(plain).data, std::get<Volume<std::uint16_t>>(vol).data);
  // A broken sidecar is named.
  std::ofstream(path + ".json") << "{\"dims\": [6, 5]";
  try {
    load_volume(path);
    ADD_FAILURE() << "no error for a broken sidecar";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(path + ".json: malformed sidecar"), std::string::npos) << e.what();
  }
}

TEST(WriterVdb, RoundTripPhysicalValues) {
#ifndef HPV_HAVE_OPENVDB
  TempDir dir;
  EXPECT_THROW(save_volume(test_volumes()[0].second, dir.file("v.vdb"), test_info()), InputError);
  GTEST_SKIP() << "this build lacks OpenVDB";
#else
  for (const auto& [name, vol] : test_volumes()) {
    SCOPED_TRACE(name);
    TempDir dir;
    const std::string path = dir.file("v.vdb");
    save_volume(vol, path, test_info());
    EXPECT_EQ(dir_listing(dir.path()), std::vector<std::string>{"v.vdb"});
    ReaderOptions opt;
    opt.grid = "density";
    AnyVolume back = load_volume(path, opt);
    // A VDB grid holds physical values as float: the round trip gives a Volume<float>.
    ASSERT_EQ(dtype_of(back), DType::F32);
    const auto& b = std::get<Volume<float>>(back);
    const Grid& g = grid_of(vol);
    EXPECT_EQ(b.grid.dims, g.dims);  // zero boundary slices included: every voxel is active
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(b.grid.spacing[i], g.spacing[i]);
      EXPECT_EQ(b.grid.origin[i], g.origin[i]);
    }
    std::visit([&](const auto& x) {
      ASSERT_EQ(b.data.size(), x.data.size());
      for (std::size_t i = 0; i < x.data.size(); ++i) ASSERT_EQ(b.data[i], float(x.physical(x.data[i]))) << i;
    }, vol);
    EXPECT_EQ(b.min_value, double(float(min_value_of(vol))));
    EXPECT_EQ(b.max_value, double(float(max_value_of(vol))));
  }
#endif
}

TEST(WriterErrors, UnsupportedExtensionAndUnwritablePath) {
  TempDir dir;
  const AnyVolume vol = test_volumes()[0].second;
  try {
    save_volume(vol, dir.file("v.nrrd"), test_info());
    ADD_FAILURE() << "no error for .nrrd";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), dir.file("v.nrrd") + ": cannot write '.nrrd' volumes (supported: .h5, .hdf5, .vdb, .raw)");
  }
  // A missing directory is a write failure (exit 1), not bad input.
  for (const char* name : {"no/such/dir/v.h5", "no/such/dir/v.raw"}) {
    try {
      save_volume(vol, dir.file(name), test_info());
      ADD_FAILURE() << "no error for " << name;
    } catch (const InputError& e) {
      ADD_FAILURE() << "InputError for a write failure: " << e.what();
    } catch (const Error& e) {
      EXPECT_EQ(std::string(e.what()).rfind(dir.file(name), 0), 0u) << e.what();
    }
  }
#ifdef HPV_HAVE_OPENVDB
  EXPECT_THROW(save_volume(vol, dir.file("no/such/dir/v.vdb"), test_info()), Error);
#endif
  EXPECT_EQ(dir_listing(dir.path()), std::vector<std::string>{});
}

}  // namespace
}  // namespace hpv
