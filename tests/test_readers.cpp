// Volume readers: the shared real data sets (expected values computed here independently of the
// readers, or taken from the data's README / vdb_print), hand-made files of every format, and
// corrupted inputs that must fail with an InputError naming the file and the problem.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nifti/nifti1.h>
#include <string>
#include <vector>

#include "core/error.h"
#include "io/artifact.h"
#include "io/volume_io.h"
#include "support/run_tool.h"

namespace hpv {
namespace {

using Bytes = std::vector<unsigned char>;
using test::TempDir;

std::string data_file(const std::string& name) { return test::shared_data("volumes/" + name); }

#define REQUIRE_SHARED_DATA()                                                             \
  if (!std::filesystem::exists(test::shared_data("volumes")))                             \
  GTEST_SKIP() << "shared data not found at " << test::shared_data("volumes")

Bytes slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return Bytes(std::istreambuf_iterator<char>(in), {});
}

void write_bytes(const std::string& path, const void* data, std::size_t n) {
  std::ofstream out(path, std::ios::binary);
  out.write(static_cast<const char*>(data), std::streamsize(n));
}
void write_bytes(const std::string& path, const Bytes& b) { write_bytes(path, b.data(), b.size()); }
void write_text(const std::string& path, const std::string& s) { write_bytes(path, s.data(), s.size()); }

// zlib inflate of a gzip or zlib stream held in memory (a different zlib path than the readers'
// gzread, so the expected values do not come from the code under test).
Bytes inflate_all(const unsigned char* src, std::size_t n) {
  z_stream zs{};
  inflateInit2(&zs, 15 + 32);
  zs.next_in = const_cast<unsigned char*>(src);
  zs.avail_in = unsigned(n);
  Bytes out;
  unsigned char buf[1 << 16];
  int rc;
  do {
    zs.next_out = buf;
    zs.avail_out = sizeof buf;
    rc = inflate(&zs, Z_NO_FLUSH);
    out.insert(out.end(), buf, buf + (sizeof buf - zs.avail_out));
  } while (rc == Z_OK);
  inflateEnd(&zs);
  EXPECT_EQ(rc, Z_STREAM_END);
  return out;
}

Bytes gzip_bytes(const Bytes& in) {
  z_stream zs{};
  deflateInit2(&zs, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY);
  Bytes out(deflateBound(&zs, in.size()) + 64);
  zs.next_in = const_cast<unsigned char*>(in.data());
  zs.avail_in = unsigned(in.size());
  zs.next_out = out.data();
  zs.avail_out = unsigned(out.size());
  EXPECT_EQ(deflate(&zs, Z_FINISH), Z_STREAM_END);
  out.resize(zs.total_out);
  deflateEnd(&zs);
  return out;
}

template <class T>
Bytes as_bytes(const std::vector<T>& v, bool big_endian = false) {
  Bytes b(v.size() * sizeof(T));
  std::memcpy(b.data(), v.data(), b.size());
  if (big_endian)
    for (std::size_t i = 0; i < b.size(); i += sizeof(T)) std::reverse(b.begin() + i, b.begin() + i + sizeof(T));
  return b;
}

Bytes concat(Bytes a, const Bytes& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}
Bytes text_bytes(const std::string& s) { return Bytes(s.begin(), s.end()); }

// Runs f and checks it throws InputError whose message starts with `path` and contains `phrase`.
template <class F>
void expect_input_error(F&& f, const std::string& path, const std::string& phrase) {
  try {
    f();
    ADD_FAILURE() << "no InputError for " << path << " (wanted '" << phrase << "')";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.rfind(path, 0), 0u) << "message does not start with the path: " << m;
    EXPECT_NE(m.find(phrase), std::string::npos) << "message: " << m << "\nwanted: " << phrase;
  }
}

void expect_load_error(const std::string& path, const ReaderOptions& opt, const std::string& phrase) {
  expect_input_error([&] { load_volume(path, opt); }, path, phrase);
}

// Physical value of every voxel, for comparisons independent of the stored type.
std::vector<double> physical_values(const AnyVolume& v) {
  return std::visit([](const auto& x) {
    std::vector<double> out(x.data.size());
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = x.physical(x.data[i]);
    return out;
  }, v);
}

void expect_vec_eq(const Vec3d& a, const Vec3d& b, double tol = 0) {
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(a[i], b[i], tol) << "component " << i;
}

ReaderOptions raw_options(int w, int h, int d, const std::string& dtype, const std::string& endian = "little") {
  ReaderOptions o;
  o.dims = {w, h, d};
  o.dtype = dtype;
  o.endian = endian;
  return o;
}

// ------------------------------------------------------------------------------ shared data

TEST(ReaderRaw, BuckyU8) {
  REQUIRE_SHARED_DATA();
  const std::string path = data_file("bucky_32x32x32_uint8.raw");
  Bytes raw = slurp(path);
  ASSERT_EQ(raw.size(), 32768u);
  AnyVolume v = load_volume(path, raw_options(32, 32, 32, "u8"));
  ASSERT_EQ(dtype_of(v), DType::U8);
  EXPECT_EQ(grid_of(v).dims, (std::array<int, 3>{32, 32, 32}));
  expect_vec_eq(grid_of(v).spacing, {1, 1, 1});
  expect_vec_eq(grid_of(v).origin, {0, 0, 0});
  EXPECT_EQ(min_value_of(v), *std::min_element(raw.begin(), raw.end()));
  EXPECT_EQ(max_value_of(v), *std::max_element(raw.begin(), raw.end()));
  EXPECT_EQ(max_value_of(v), 255);  // README: range 0..255
  EXPECT_EQ(std::get<Volume<std::uint8_t>>(v).data, raw);
}

TEST(ReaderRaw, HeadsqGzipInt16StoredAsU16) {
  REQUIRE_SHARED_DATA();
  const std::string path = data_file("headsq_64x64x93_int16le.raw.gz");
  Bytes gz = slurp(path);
  Bytes raw = inflate_all(gz.data(), gz.size());
  ASSERT_EQ(raw.size(), 64u * 64 * 93 * 2);  // README: 761856 B
  ReaderOptions opt = raw_options(64, 64, 93, "i16");
  opt.spacing = Vec3d(3.2, 3.2, 1.5);  // headsq_index.json
  AnyVolume v = load_volume(path, opt);
  ASSERT_EQ(dtype_of(v), DType::U16);
  const auto& vol = std::get<Volume<std::uint16_t>>(v);
  EXPECT_EQ(vol.grid.dims, (std::array<int, 3>{64, 64, 93}));
  expect_vec_eq(vol.grid.spacing, {3.2, 3.2, 1.5});
  EXPECT_EQ(vol.value_scale, 1.0);
  EXPECT_EQ(vol.value_offset, -32768.0);
  EXPECT_EQ(vol.min_value, 0.0);     // README / index.json: range 0..3926
  EXPECT_EQ(vol.max_value, 3926.0);
  for (std::size_t i = 0; i < vol.data.size(); ++i) {
    std::int16_t s = std::int16_t(raw[2 * i] | (raw[2 * i + 1] << 8));
    ASSERT_EQ(vol.physical(vol.data[i]), double(s)) << "voxel " << i;
  }
}

TEST(ReaderNrrd, NucleonDetachedHeader) {
  REQUIRE_SHARED_DATA();
  Bytes raw = slurp(data_file("nucleon.raw"));
  AnyVolume v = load_volume(data_file("nucleon.nrrd"));
  ASSERT_EQ(dtype_of(v), DType::U8);
  EXPECT_EQ(grid_of(v).dims, (std::array<int, 3>{41, 41, 41}));
  expect_vec_eq(grid_of(v).spacing, {1, 1, 1});
  EXPECT_EQ(min_value_of(v), 0);
  EXPECT_EQ(max_value_of(v), 249);  // README: range 0..249
  EXPECT_EQ(max_value_of(v), *std::max_element(raw.begin(), raw.end()));
  EXPECT_EQ(std::get<Volume<std::uint8_t>>(v).data, raw);
}

TEST(ReaderNrrd, FlairGzipAttachedOblique) {
  REQUIRE_SHARED_DATA();
  const std::string path = data_file("FLAIR.nrrd");
  Bytes file = slurp(path);
  const char sep[] = "\n\n";
  auto end = std::search(file.begin(), file.end(), sep, sep + 2);
  ASSERT_NE(end, file.end());
  std::size_t start = std::size_t(end - file.begin()) + 2;
  Bytes raw = inflate_all(file.data() + start, file.size() - start);
  ASSERT_EQ(raw.size(), 124u * 160 * 140);  // README: 2777600 B

  AnyVolume v = load_volume(path);
  ASSERT_EQ(dtype_of(v), DType::U8);
  EXPECT_EQ(grid_of(v).dims, (std::array<int, 3>{124, 160, 140}));
  // The header's oblique space directions: spacing = their lengths (~1 mm).
  const Vec3d dirs[3] = {{-0.99359200921208746, 0.04970492721885441, -0.10151029228632795},
                         {-0.016005020190061219, -0.95093665139041228, -0.30897139733494045},
                         {-0.11188725988575336, -0.30536684015686016, 0.94563858529983524}};
  const Vec3d spacing(length(dirs[0]), length(dirs[1]), length(dirs[2]));
  expect_vec_eq(grid_of(v).spacing, spacing, 1e-12);
  const Vec3d space_origin(64.898239135742202, 110.4311447143555, -27.92553901672364);
  expect_vec_eq(grid_of(v).origin, space_origin - 0.5 * spacing, 1e-9);
  EXPECT_EQ(min_value_of(v), *std::min_element(raw.begin(), raw.end()));
  EXPECT_EQ(max_value_of(v), *std::max_element(raw.begin(), raw.end()));
  EXPECT_EQ(std::get<Volume<std::uint8_t>>(v).data, raw);
}

// The transform as OpenVDB serializes it, read straight from the file: the map's type name
// (length-prefixed), then for (Uniform)ScaleTranslateMap the translation and the scale as
// doubles, for (Uniform)ScaleMap the scale only. (vdb_print rounds them to 3 digits.)
struct VdbMap {
  Vec3d translation, scale;
};

VdbMap read_vdb_map(const std::string& path) {
  const Bytes b = slurp(path);
  for (std::string name : {"UniformScaleTranslateMap", "ScaleTranslateMap", "UniformScaleMap", "ScaleMap"}) {
    Bytes key(4 + name.size());
    const std::uint32_t len = std::uint32_t(name.size());
    std::memcpy(key.data(), &len, 4);
    std::memcpy(key.data() + 4, name.data(), name.size());
    auto it = std::search(b.begin(), b.end(), key.begin(), key.end());
    if (it == b.end()) continue;
    double d[6];
    std::memcpy(d, &*(it + long(key.size())), sizeof d);
    if (name.find("Translate") != std::string::npos) return {{d[0], d[1], d[2]}, {d[3], d[4], d[5]}};
    return {{0, 0, 0}, {d[0], d[1], d[2]}};
  }
  ADD_FAILURE() << "no known map in " << path;
  return {};
}

// Other expected values from vdb_print -l on the shared files (see the data's README).
TEST(ReaderVdb, SmokeDensity) {
  REQUIRE_SHARED_DATA();
#ifndef HPV_HAVE_OPENVDB
  GTEST_SKIP() << "this build lacks OpenVDB";
#else
  AnyVolume v = load_volume(data_file("smoke.vdb"));
  ASSERT_EQ(dtype_of(v), DType::F32);
  const auto& vol = std::get<Volume<float>>(v);
  // Active bbox (1,2,1)-(111,223,112); voxel size ~0.476, translation ~(-34, -13.1, -26.4).
  EXPECT_EQ(vol.grid.dims, (std::array<int, 3>{111, 222, 112}));
  const VdbMap map = read_vdb_map(data_file("smoke.vdb"));
  expect_vec_eq(map.scale, {0.476, 0.476, 0.476}, 5e-4);
  expect_vec_eq(map.translation, {-34, -13.1, -26.4}, 0.05);
  expect_vec_eq(vol.grid.spacing, map.scale, 1e-12);
  // Voxel (1,2,1) is centred at translation + (1,2,1)*s; our origin is half a voxel before.
  expect_vec_eq(vol.grid.origin, map.translation + (Vec3d(1, 2, 1) - Vec3d(0.5, 0.5, 0.5)) * map.scale, 1e-9);
  // Inactive voxels hold the background 0; every active one is >= 1.00136e-05.
  EXPECT_EQ(vol.min_value, 0.0);
  EXPECT_NEAR(vol.max_value, 5.71484, 1e-4);
  std::size_t nonzero = std::count_if(vol.data.begin(), vol.data.end(), [](float x) { return x != 0; });
  EXPECT_EQ(nonzero, 1049275u);  // the number of active voxels
#endif
}

TEST(ReaderVdb, SphereLevelSetKeepsSignedDistances) {
  REQUIRE_SHARED_DATA();
#ifndef HPV_HAVE_OPENVDB
  GTEST_SKIP() << "this build lacks OpenVDB";
#else
  ReaderOptions opt;
  opt.grid = "ls_sphere";
  AnyVolume v = load_volume(data_file("sphere.vdb"), opt);
  const auto& vol = std::get<Volume<float>>(v);
  EXPECT_EQ(vol.grid.dims, (std::array<int, 3>{125, 125, 125}));  // bbox (-62..62)^3
  const VdbMap map = read_vdb_map(data_file("sphere.vdb"));
  expect_vec_eq(map.scale, {0.05, 0.05, 0.05}, 1e-7);  // the float 0.05, widened
  expect_vec_eq(vol.grid.spacing, map.scale, 1e-12);
  expect_vec_eq(vol.grid.origin, Vec3d(-62.5, -62.5, -62.5) * map.scale, 1e-9);
  // Background 0.150024: outside +background, the interior tiles -background.
  EXPECT_NEAR(vol.min_value, -0.150024, 1e-5);
  EXPECT_NEAR(vol.max_value, 0.150024, 1e-5);
  EXPECT_LT(vol.at(62, 62, 62), 0.0f);  // the centre is inside
  EXPECT_GT(vol.at(0, 0, 0), 0.0f);     // a corner is outside
  std::size_t band = std::count_if(vol.data.begin(), vol.data.end(), [](float x) { return std::abs(x) < 0.15002f; });
  EXPECT_EQ(band, 270638u);  // the active narrow band: |d| <= 0.149658 < background
#endif
}

TEST(ReaderVdb, GridSelectionErrors) {
  REQUIRE_SHARED_DATA();
  const std::string path = data_file("smoke.vdb");
  ReaderOptions opt;
  opt.grid = "nope";
#ifdef HPV_HAVE_OPENVDB
  expect_load_error(path, opt, "no grid named 'nope' (grids: density (float))");
#else
  expect_load_error(path, opt, "needs OpenVDB");
#endif
}

// ------------------------------------------------------------------------------ raw

TEST(ReaderRaw, BigEndianTypes) {
  TempDir dir;
  const std::vector<std::int16_t> i16 = {-32768, -1, 0, 1, 1000, 32767};
  write_bytes(dir.file("a.raw"), as_bytes(i16, true));
  AnyVolume v = load_volume(dir.file("a.raw"), raw_options(3, 2, 1, "i16", "big"));
  EXPECT_EQ(dtype_of(v), DType::U16);
  EXPECT_EQ(physical_values(v), std::vector<double>(i16.begin(), i16.end()));
  EXPECT_EQ(min_value_of(v), -32768);
  EXPECT_EQ(max_value_of(v), 32767);

  const std::vector<float> f32 = {-1.5f, 0.0f, 3.25f, 1e-20f};
  write_bytes(dir.file("b.raw"), as_bytes(f32, true));
  v = load_volume(dir.file("b.raw"), raw_options(1, 2, 2, "f32", "big"));
  EXPECT_EQ(std::get<Volume<float>>(v).data, f32);

  const std::vector<std::uint16_t> u16 = {0, 1, 65535, 258};
  write_bytes(dir.file("c.raw"), as_bytes(u16, false));
  v = load_volume(dir.file("c.raw"), raw_options(2, 1, 2, "u16"));
  EXPECT_EQ(std::get<Volume<std::uint16_t>>(v).data, u16);
}

TEST(ReaderRaw, SizeErrors) {
  REQUIRE_SHARED_DATA();
  TempDir dir;
  Bytes bucky = slurp(data_file("bucky_32x32x32_uint8.raw"));
  const std::string truncated = dir.file("truncated.raw"), big = dir.file("oversized.raw");
  write_bytes(truncated, bucky.data(), 1000);
  write_bytes(big, concat(bucky, {0}));
  ReaderOptions opt = raw_options(32, 32, 32, "u8");
  expect_load_error(truncated, opt, "file is 1000 bytes, expected 32768 bytes (32x32x32 u8)");
  expect_load_error(big, opt, "file is 32769 bytes, expected 32768 bytes");
  expect_load_error(data_file("bucky_32x32x32_uint8.raw"), raw_options(32, 32, 31, "u8"),
                    "file is 32768 bytes, expected 31744 bytes");
  expect_load_error(data_file("bucky_32x32x32_uint8.raw"), raw_options(32, 32, 32, "u16"),
                    "expected 65536 bytes");
  expect_load_error(data_file("bucky_32x32x32_uint8.raw"), ReaderOptions{}, "need --dims WxHxD and --dtype");
}

TEST(ReaderRaw, GzipErrors) {
  REQUIRE_SHARED_DATA();
  TempDir dir;
  const std::string headsq = data_file("headsq_64x64x93_int16le.raw.gz");
  Bytes gz = slurp(headsq);
  const std::string cut = dir.file("cut.raw.gz");
  write_bytes(cut, gz.data(), gz.size() / 2);
  expect_load_error(cut, raw_options(64, 64, 93, "i16"), "truncated");
  expect_load_error(cut, raw_options(64, 64, 93, "i16"), "expected 761856 bytes");
  // The stream holds one slice more than these dims: detected at its end.
  expect_load_error(headsq, raw_options(64, 64, 92, "i16"), "decompressed data is larger than the expected 753664 bytes");
  // All the data but the gzip trailer (CRC + length) is missing.
  const std::string no_trailer = dir.file("notrailer.raw.gz");
  write_bytes(no_trailer, gz.data(), gz.size() - 8);
  expect_load_error(no_trailer, raw_options(64, 64, 93, "i16"), "truncated");
  // zlib would pass plain bytes through unnoticed.
  const std::string plain = dir.file("plain.raw.gz");
  write_bytes(plain, Bytes(64, 7));
  expect_load_error(plain, raw_options(4, 4, 4, "u8"), "not gzip-compressed");
  // Dimensions no gzip stream of this size could hold: refused before allocating.
  expect_load_error(cut, raw_options(4096, 4096, 4096, "f32"), "cannot hold");
}

TEST(ReaderRaw, NanAndInfRefused) {
  TempDir dir;
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  write_bytes(dir.file("nan.raw"), as_bytes(std::vector<float>{1, nan, 2, 3}));
  write_bytes(dir.file("inf.raw"), as_bytes(std::vector<float>{1, 2, -inf, inf}));
  expect_load_error(dir.file("nan.raw"), raw_options(2, 2, 1, "f32"), "1 voxels are NaN or infinite");
  expect_load_error(dir.file("inf.raw"), raw_options(2, 2, 1, "f32"), "2 voxels are NaN or infinite");
}

// ------------------------------------------------------------------------------ general errors

TEST(ReaderErrors, MissingEmptyDirectoryUnknown) {
  TempDir dir;
  expect_load_error(dir.file("nope.raw"), raw_options(1, 1, 1, "u8"), "cannot open: No such file or directory");
  expect_load_error(dir.file("nope.nrrd"), {}, "cannot open: No such file or directory");
  expect_load_error(dir.file("nope.h5"), {}, "cannot open: No such file or directory");
  for (const char* name : {"empty.raw", "empty.nrrd", "empty.h5", "empty.vdb", "empty.nii"}) {
    write_text(dir.file(name), "");
    expect_load_error(dir.file(name), raw_options(1, 1, 1, "u8"), "file is empty");
  }
  std::filesystem::create_directory(dir.file("folder.nrrd"));
  expect_load_error(dir.file("folder.nrrd"), {}, "is a directory");
  write_text(dir.file("volume.xyz"), "data");
  expect_load_error(dir.file("volume.xyz"), {}, "unknown volume format '.xyz' (supported: .raw, .raw.gz, .nrrd");
  write_text(dir.file("noext"), "data");
  expect_load_error(dir.file("noext"), {}, "unknown volume format ''");
}

TEST(ReaderErrors, NotOfTheFormatItsNameSays) {
  TempDir dir;
  testing::internal::CaptureStderr();  // the libraries must print nothing
  write_text(dir.file("text.h5"), "this is not HDF5\n");
  expect_load_error(dir.file("text.h5"), {}, "not an HDF5 file");
  write_text(dir.file("text.nrrd"), "this is not NRRD\n");
  expect_load_error(dir.file("text.nrrd"), {}, "not a NRRD file");
  write_bytes(dir.file("text.vdb"), Bytes(500, 'x'));
#ifdef HPV_HAVE_OPENVDB
  expect_load_error(dir.file("text.vdb"), {}, "cannot read as an OpenVDB file");
#else
  expect_load_error(dir.file("text.vdb"), {}, "needs OpenVDB");
#endif
  write_bytes(dir.file("text.nii"), Bytes(500, 'x'));
#ifdef HPV_HAVE_NIFTI
  expect_load_error(dir.file("text.nii"), {}, "not a NIfTI-1 file");
#else
  expect_load_error(dir.file("text.nii"), {}, "needs nifticlib");
#endif
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
}

TEST(ReaderSynthetic, SpecAndSpacingOverride) {
  AnyVolume v = load_volume("synthetic:sphere?n=8");
  EXPECT_EQ(grid_of(v).dims, (std::array<int, 3>{8, 8, 8}));
  ReaderOptions opt;
  opt.spacing = Vec3d(1, 2, 3);
  v = load_volume("synthetic:sphere?n=8", opt);
  expect_vec_eq(grid_of(v).spacing, {1, 2, 3});
}

TEST(ReaderOptionParsers, DimsAndSpacing) {
  EXPECT_EQ(parse_dims("64x64x93"), (std::array<int, 3>{64, 64, 93}));
  EXPECT_EQ(parse_dims("1X2x3"), (std::array<int, 3>{1, 2, 3}));
  for (const char* bad : {"", "64x64", "64x64x", "0x1x1", "-1x2x3", "1x2x3x4", "a x b x c", "1 x2x3", "1x2x3 ",
                          "99999999999x1x1", "+1x2x3"})
    EXPECT_FALSE(parse_dims(bad).has_value()) << bad;
  auto s = parse_spacing("3.2,3.2,1.5");
  ASSERT_TRUE(s.has_value());
  expect_vec_eq(*s, {3.2, 3.2, 1.5});
  for (const char* bad : {"", "1,2", "1,2,3,4", "0,1,1", "1,-1,1", "1,nan,1", "1,inf,1", "1,,2", "a,b,c", "1,2,3x"})
    EXPECT_FALSE(parse_spacing(bad).has_value()) << bad;
}

// The options as users meet them: the render tool adds them with add_reader_options.
TEST(ReaderCli, BadOptionValuesExitWithUsageError) {
  for (const char* args : {"--dims 64x64 x.raw", "--dims 0x1x1 x.raw", "--dtype f64 x.raw", "--endian middle x.raw",
                           "--spacing 1,0,1 x.raw", "--spacing 1,2 x.raw", "--grid '' x.vdb"}) {
    test::ToolResult r = test::run_tool("render", args);
    EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.output;
    std::string option = std::string(args).substr(0, std::string(args).find(' '));
    EXPECT_NE(r.output.find(option), std::string::npos) << args << "\n" << r.output;
  }
}

// ------------------------------------------------------------------------------ NRRD

const char* kNrrdBase = "NRRD0004\n# a comment\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n";

TEST(ReaderNrrd, AttachedBigEndianShortWithByteSkip) {
  TempDir dir;
  const std::vector<std::int16_t> values = {-300, -1, 0, 1, 2, 3, 4000, -32768, 32767, 7, 8, 9};
  std::string header =
      "NRRD0005\ntype: signed short int\ndimension: 3\nsizes: 3 2 2\nspacings: 0.5 1 2\n"
      "endian: big\nencoding: raw\nbyte skip: 4\nsome key:=some value\ncontent: test\n\n";
  write_bytes(dir.file("a.nrrd"), concat(concat(text_bytes(header), {9, 9, 9, 9}), as_bytes(values, true)));
  AnyVolume v = load_volume(dir.file("a.nrrd"));
  ASSERT_EQ(dtype_of(v), DType::U16);
  EXPECT_EQ(physical_values(v), std::vector<double>(values.begin(), values.end()));
  expect_vec_eq(grid_of(v).spacing, {0.5, 1, 2});
  expect_vec_eq(grid_of(v).origin, {0, 0, 0});
}

TEST(ReaderNrrd, DetachedDoubleWithLineSkipAndDirections) {
  TempDir dir;
  std::filesystem::create_directory(dir.file("sub"));
  const std::vector<double> values = {0.5, -1.25, 3, 1e10, 5, 6, 7, 8};
  write_bytes(dir.file("sub/data.bin"), concat(text_bytes("junk line 1\njunk line 2\n"), as_bytes(values)));
  write_text(dir.file("a.nhdr"),
             "NRRD0004\ntype: double\ndimension: 3\nsizes: 2 2 2\nspace: right-anterior-superior\n"
             "space directions: (0,2,0) (-3,0,0) (0,0,0.5)\nspace origin: (10,20,30)\n"
             "kinds: domain domain domain\nendian: little\nencoding: raw\nline skip: 2\ndata file: sub/data.bin\n");
  AnyVolume v = load_volume(dir.file("a.nhdr"));
  ASSERT_EQ(dtype_of(v), DType::F32);  // doubles are narrowed to float
  std::vector<double> expected(values.begin(), values.end());
  for (auto& x : expected) x = double(float(x));
  EXPECT_EQ(physical_values(v), expected);
  expect_vec_eq(grid_of(v).spacing, {2, 3, 0.5});
  expect_vec_eq(grid_of(v).origin, {9, 18.5, 29.75});  // space origin minus half a voxel
}

TEST(ReaderNrrd, AttachedGzipIntWithByteSkipAfterDecompression) {
  TempDir dir;
  const std::vector<std::int32_t> values = {-5, 0, 5, 100000, 1, 2, 3, 4};
  Bytes payload = gzip_bytes(concat({1, 2, 3}, as_bytes(values)));
  std::string header = "NRRD0004\ntype: int\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: gz\nbyteskip: 3\n\n";
  write_bytes(dir.file("a.nrrd"), concat(text_bytes(header), payload));
  AnyVolume v = load_volume(dir.file("a.nrrd"));
  ASSERT_EQ(dtype_of(v), DType::F32);
  EXPECT_EQ(physical_values(v), std::vector<double>(values.begin(), values.end()));
}

TEST(ReaderNrrd, HeaderErrorsNameTheLine) {
  TempDir dir;
  struct Case {
    std::string header;
    std::string phrase;
  };
  const std::string b = kNrrdBase;
  const std::vector<Case> cases = {
      {"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 41 x 41\nencoding: raw\n\n",
       "line 4: bad 'sizes' value '41 x 41' (expected 3 positive integers)"},
      {"NRRD0004\ntype: uchar\nthis line is garbage\n\n", "line 3: not a 'field: value' line: 'this line is garbage'"},
      {"NRRD0004\ntype: uchar\ndimension: 2\nsizes: 2 2\nencoding: raw\n\n",
       "line 3: dimension 2 is not supported (only 3-D volumes)"},
      {"NRRD0004\ntype: uchar\ndimension: 4\nsizes: 2 2 2 2\nencoding: raw\n\n", "dimension 4 is not supported"},
      {"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: bzip2\n\n",
       "line 5: encoding 'bzip2' is not supported (supported: raw, gzip)"},
      {"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: ascii\n\n", "encoding 'ascii' is not supported"},
      {"NRRD0004\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n", "missing required field 'type'"},
      {"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\n\n", "missing required field 'encoding'"},
      {"NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n", "missing required field 'endian'"},
      {"NRRD0004\ntype: block\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n", "line 2: type 'block' is not supported"},
      {"NRRD0004\ntype: complex\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n", "type 'complex' is not supported"},
      {b + "byte skip: -1\n\n", "line 7: byte skip -1 (data at the end of the file) is not supported"},
      {b + "line skip: -3\n\n", "line 7: bad 'line skip' value '-3'"},
      {b + "data file: LIST\n\n", "line 7: multi-file 'data file' forms are not supported"},
      {b + "data file: slice%03d.raw 1 8 1\n\n", "multi-file 'data file' forms are not supported"},
      {b + "type: ushort\n\n", "line 7: field 'type' repeats line 3"},
      {b + "spacings: 1 1\n\n", "line 7: bad 'spacings' value '1 1' (expected 3 numbers)"},
      {b + "spacings: 1 -1 1\n\n", "expected 3 positive numbers"},
      {b + "space directions: (1,0,0) (0,1,0) none\n\n", "axis 2 has no space direction"},
      {b + "space directions: (1,0,0) (0,1) (0,0,1)\n\n", "bad 'space directions' value"},
      {b + "spacings: 1 1 1\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n\n",
       "line 8: both 'spacings' (line 7) and 'space directions' are given"},
      {b + "space origin: 1,2,3\n\n", "bad 'space origin' value '1,2,3' (expected a vector (x,y,z))"},
      {b + "kinds: RGB-color domain domain\n\n", "axis kind 'RGB-color' is not supported"},
      {"NRRD0009\ntype: uchar\n\n", "not a NRRD file"},
      {std::string(kNrrdBase), "not followed by a blank line"},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const std::string path = dir.file("case" + std::to_string(i) + ".nrrd");
    write_bytes(path, concat(text_bytes(cases[i].header), Bytes(8, 1)));
    // Without data after the header the "blank line" case really has none.
    if (cases[i].header == kNrrdBase) write_text(path, cases[i].header);
    SCOPED_TRACE(cases[i].header);
    expect_load_error(path, {}, cases[i].phrase);
  }
}

TEST(ReaderNrrd, DataErrors) {
  TempDir dir;
  const std::string b = kNrrdBase;
  // Attached data one byte short / one byte long.
  write_bytes(dir.file("short.nrrd"), concat(text_bytes(b + "\n"), Bytes(7, 1)));
  expect_load_error(dir.file("short.nrrd"), {}, "holds 7 bytes of data after byte");
  expect_load_error(dir.file("short.nrrd"), {}, "expected 8 bytes (2x2x2 u8)");
  write_bytes(dir.file("long.nrrd"), concat(text_bytes(b + "\n"), Bytes(9, 1)));
  expect_load_error(dir.file("long.nrrd"), {}, "holds 9 bytes of data");
  // Sizes far beyond the file are refused before anything is allocated.
  write_bytes(dir.file("huge.nrrd"),
              concat(text_bytes("NRRD0004\ntype: float\ndimension: 3\nsizes: 10000 10000 10000\nendian: little\n"
                                "encoding: raw\n\n"),
                     Bytes(64, 0)));
  expect_load_error(dir.file("huge.nrrd"), {}, "expected 4000000000000 bytes");
  // Detached: a missing data file is named, relative to the header's directory.
  write_text(dir.file("a.nhdr"), b + "data file: missing.raw\n");
  expect_load_error(dir.file("a.nhdr"), {}, "data file '" + dir.file("missing.raw") + "': cannot open: No such file");
  write_text(dir.file("b.nhdr"), b);
  expect_load_error(dir.file("b.nhdr"), {}, "detached header (.nhdr) without a 'data file' field");
  write_text(dir.file("c.nhdr"), b + "line skip: 5\ndata file: c.raw\n");
  write_text(dir.file("c.raw"), "one\ntwo\n");
  expect_load_error(dir.file("c.nhdr"), {}, "line skip 5 goes past the end of the data file");
  // Truncated gzip payload.
  Bytes gz = gzip_bytes(Bytes(4096, 3));
  write_bytes(dir.file("cut.nrrd"),
              concat(text_bytes("NRRD0004\ntype: uchar\ndimension: 3\nsizes: 16 16 16\nencoding: gzip\n\n"),
                     Bytes(gz.begin(), gz.begin() + long(gz.size() / 2))));
  expect_load_error(dir.file("cut.nrrd"), {}, "truncated");
}

TEST(ReaderNrrd, TruncatedFlair) {
  REQUIRE_SHARED_DATA();
  TempDir dir;
  Bytes file = slurp(data_file("FLAIR.nrrd"));
  write_bytes(dir.file("flair.nrrd"), file.data(), file.size() - 100000);
  expect_load_error(dir.file("flair.nrrd"), {}, "truncated: the gzip data ends after");
}

// ------------------------------------------------------------------------------ NIfTI

struct NiftiSpec {
  std::array<short, 8> dim{3, 1, 1, 1, 1, 1, 1, 1};
  short datatype = DT_UINT8;
  short bitpix = 8;
  std::array<float, 3> pixdim{1, 1, 1};
  float slope = 0, inter = 0;
  short sform_code = 0;
  std::array<float, 3> sform_offset{0, 0, 0};
};

template <class T>
void swap_in_place(T* p, std::size_t n = 1) {
  for (std::size_t i = 0; i < n; ++i) {
    auto* b = reinterpret_cast<unsigned char*>(p + i);
    std::reverse(b, b + sizeof(T));
  }
}

// A NIfTI-1 single file written by hand: 348-byte header, 4-byte extension flag, data (already
// in the byte order asked for).
Bytes nifti_file(const NiftiSpec& s, const Bytes& data, bool big_endian = false) {
  nifti_1_header h{};
  h.sizeof_hdr = 348;
  for (int i = 0; i < 8; ++i) h.dim[i] = s.dim[i];
  h.datatype = s.datatype;
  h.bitpix = s.bitpix;
  h.pixdim[0] = 1;
  for (int i = 0; i < 3; ++i) h.pixdim[i + 1] = s.pixdim[i];
  h.vox_offset = 352;
  h.scl_slope = s.slope;
  h.scl_inter = s.inter;
  h.sform_code = s.sform_code;
  h.srow_x[0] = s.pixdim[0];
  h.srow_y[1] = s.pixdim[1];
  h.srow_z[2] = s.pixdim[2];
  h.srow_x[3] = s.sform_offset[0];
  h.srow_y[3] = s.sform_offset[1];
  h.srow_z[3] = s.sform_offset[2];
  std::memcpy(h.magic, "n+1\0", 4);
  if (big_endian) {  // every field set above
    swap_in_place(&h.sizeof_hdr);
    swap_in_place(h.dim, 8);
    swap_in_place(&h.datatype);
    swap_in_place(&h.bitpix);
    swap_in_place(h.pixdim, 8);
    swap_in_place(&h.vox_offset);
    swap_in_place(&h.scl_slope);
    swap_in_place(&h.scl_inter);
    swap_in_place(&h.sform_code);
    swap_in_place(h.srow_x, 4);
    swap_in_place(h.srow_y, 4);
    swap_in_place(h.srow_z, 4);
  }
  Bytes out(352, 0);
  std::memcpy(out.data(), &h, sizeof h);
  return concat(out, data);
}

TEST(ReaderNifti, Int16WithScalingAndSform) {
#ifndef HPV_HAVE_NIFTI
  GTEST_SKIP() << "this build lacks nifticlib";
#else
  TempDir dir;
  const std::vector<std::int16_t> values = {-1000, -1, 0, 1, 2, 3, 500, 32767, -32768, 4, 5, 6};
  NiftiSpec s;
  s.dim = {3, 2, 3, 2, 1, 1, 1, 1};
  s.datatype = DT_INT16;
  s.bitpix = 16;
  s.pixdim = {0.5f, 2.0f, 1.25f};
  s.slope = 2.0f;
  s.inter = -10.0f;
  s.sform_code = 1;
  s.sform_offset = {-4.0f, 8.0f, 16.0f};
  const Bytes file = nifti_file(s, as_bytes(values));
  for (const char* name : {"a.nii", "a.nii.gz"}) {
    SCOPED_TRACE(name);
    const std::string path = dir.file(name);
    write_bytes(path, std::string(name).find(".gz") != std::string::npos ? gzip_bytes(file) : file);
    AnyVolume v = load_volume(path);
    ASSERT_EQ(dtype_of(v), DType::U16);
    const auto& vol = std::get<Volume<std::uint16_t>>(v);
    EXPECT_EQ(vol.grid.dims, (std::array<int, 3>{2, 3, 2}));
    expect_vec_eq(vol.grid.spacing, {0.5, 2.0, 1.25});
    expect_vec_eq(vol.grid.origin, {-4.25, 7.0, 15.375});  // sform translation minus half a voxel
    EXPECT_EQ(vol.value_scale, 2.0);
    EXPECT_EQ(vol.value_offset, -10.0 - 2.0 * 32768);
    std::vector<double> expected;
    for (auto x : values) expected.push_back(2.0 * x - 10.0);
    EXPECT_EQ(physical_values(v), expected);
    EXPECT_EQ(vol.min_value, 2.0 * -32768 - 10);
    EXPECT_EQ(vol.max_value, 2.0 * 32767 - 10);
  }
#endif
}

TEST(ReaderNifti, BigEndian) {
#ifndef HPV_HAVE_NIFTI
  GTEST_SKIP() << "this build lacks nifticlib";
#else
  TempDir dir;
  const std::vector<std::int16_t> i16 = {-7, 0, 300, -32768, 32767, 1, 2, 3};
  const std::vector<float> f32 = {-1.5f, 0.0f, 2.25f, 1e-3f, 5, 6, 7, 8};
  NiftiSpec s;
  s.dim = {3, 2, 2, 2, 1, 1, 1, 1};
  s.pixdim = {0.5f, 0.75f, 3.0f};
  s.slope = 4.0f;
  s.inter = 1.0f;
  s.sform_code = 2;
  s.sform_offset = {1.0f, 2.0f, 3.0f};
  for (const char* name : {"be.nii", "be.nii.gz"}) {
    SCOPED_TRACE(name);
    const bool gz = std::string(name).find(".gz") != std::string::npos;
    s.datatype = DT_INT16;
    s.bitpix = 16;
    Bytes file = nifti_file(s, as_bytes(i16, true), true);
    write_bytes(dir.file(name), gz ? gzip_bytes(file) : file);
    AnyVolume v = load_volume(dir.file(name));
    ASSERT_EQ(dtype_of(v), DType::U16);
    std::vector<double> expected;
    for (auto x : i16) expected.push_back(4.0 * x + 1.0);
    EXPECT_EQ(physical_values(v), expected);
    expect_vec_eq(grid_of(v).spacing, {0.5, 0.75, 3.0});
    expect_vec_eq(grid_of(v).origin, {0.75, 1.625, 1.5});

    s.datatype = DT_FLOAT32;
    s.bitpix = 32;
    file = nifti_file(s, as_bytes(f32, true), true);
    write_bytes(dir.file(name), gz ? gzip_bytes(file) : file);
    v = load_volume(dir.file(name));
    ASSERT_EQ(dtype_of(v), DType::F32);
    expected.clear();
    for (auto x : f32) expected.push_back(4.0 * x + 1.0);
    EXPECT_EQ(physical_values(v), expected);
  }
#endif
}

TEST(ReaderNifti, FloatAndU8WithoutScaling) {
#ifndef HPV_HAVE_NIFTI
  GTEST_SKIP() << "this build lacks nifticlib";
#else
  TempDir dir;
  NiftiSpec s;
  s.dim = {3, 2, 2, 1, 1, 1, 1, 1};
  s.datatype = DT_FLOAT32;
  s.bitpix = 32;
  const std::vector<float> f = {-1.5f, 0.25f, 7.0f, 1e6f};
  write_bytes(dir.file("f.nii"), nifti_file(s, as_bytes(f)));
  AnyVolume v = load_volume(dir.file("f.nii"));
  ASSERT_EQ(dtype_of(v), DType::F32);
  EXPECT_EQ(std::get<Volume<float>>(v).data, f);
  EXPECT_EQ(std::get<Volume<float>>(v).value_scale, 1.0);  // slope 0 means "no scaling"
  expect_vec_eq(grid_of(v).origin, {0, 0, 0});              // no sform/qform

  s.datatype = DT_UINT8;
  s.bitpix = 8;
  s.dim = {4, 2, 2, 1, 1, 1, 1, 1};  // a 4-D header whose 4th axis has length 1 is a volume
  write_bytes(dir.file("u.nii.gz"), gzip_bytes(nifti_file(s, Bytes{1, 2, 3, 250})));
  v = load_volume(dir.file("u.nii.gz"));
  ASSERT_EQ(dtype_of(v), DType::U8);
  EXPECT_EQ(std::get<Volume<std::uint8_t>>(v).data, (Bytes{1, 2, 3, 250}));
#endif
}

TEST(ReaderNifti, Errors) {
#ifndef HPV_HAVE_NIFTI
  TempDir dir;
  write_bytes(dir.file("a.nii"), Bytes(400, 0));
  expect_load_error(dir.file("a.nii"), {}, "reading .nii files needs nifticlib");
#else
  TempDir dir;
  testing::internal::CaptureStderr();  // nifticlib must print nothing
  NiftiSpec s;
  s.dim = {4, 2, 2, 2, 3, 1, 1, 1};
  write_bytes(dir.file("4d.nii"), nifti_file(s, Bytes(24, 1)));
  expect_load_error(dir.file("4d.nii"), {}, "is 4-D (2x2x2x3); only 3-D volumes are supported");
  s.dim = {2, 4, 4, 1, 1, 1, 1, 1};
  write_bytes(dir.file("2d.nii"), nifti_file(s, Bytes(16, 1)));
  expect_load_error(dir.file("2d.nii"), {}, "is a 2-D image");
  s.dim = {3, 4, 4, 4, 1, 1, 1, 1};
  write_bytes(dir.file("short.nii"), nifti_file(s, Bytes(63, 1)));
  expect_load_error(dir.file("short.nii"), {}, "file is 415 bytes, expected 416 bytes");
  s.datatype = DT_RGB24;
  s.bitpix = 24;
  write_bytes(dir.file("rgb.nii"), nifti_file(s, Bytes(192, 1)));
  expect_load_error(dir.file("rgb.nii"), {}, "NIfTI datatype RGB24 is not supported");
  s.datatype = DT_UINT8;
  s.bitpix = 8;
  s.dim = {3, 32, 32, 32, 1, 1, 1, 1};
  Bytes noisy(32 * 32 * 32);
  for (std::size_t i = 0; i < noisy.size(); ++i) noisy[i] = (unsigned char)((i * i * 2654435761u) >> 13);
  Bytes gz = gzip_bytes(nifti_file(s, noisy));
  write_bytes(dir.file("cut.nii.gz"), gz.data(), gz.size() / 2);
  expect_load_error(dir.file("cut.nii.gz"), {}, "truncated: the gzip data ends after");
  write_bytes(dir.file("tiny.nii"), Bytes(100, 0));
  expect_load_error(dir.file("tiny.nii"), {}, "shorter than the 348-byte header");
  Bytes header = nifti_file(s, noisy);
  std::memcpy(header.data() + 344, "ni1", 4);  // the magic of a .hdr/.img pair
  write_bytes(dir.file("pair.nii"), header);
  expect_load_error(dir.file("pair.nii"), {}, "not a single-file NIfTI-1 image");
  header = nifti_file(s, noisy);
  const int nifti2 = 540;
  std::memcpy(header.data(), &nifti2, 4);
  write_bytes(dir.file("two.nii"), header);
  expect_load_error(dir.file("two.nii"), {}, "is a NIfTI-2 file");
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
#endif
}

// ------------------------------------------------------------------------------ HDF5

// A plain HDF5 file as users bring them: datasets of any type and rank, optional attributes.
class H5Writer {
 public:
  explicit H5Writer(const std::string& path) : file_(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT)) {}
  ~H5Writer() { H5Fclose(file_); }
  hid_t file() const { return file_; }
  template <class T>
  hid_t dataset(const std::string& name, std::vector<hsize_t> dims, hid_t type, const std::vector<T>& data) {
    hid_t lcpl = H5Pcreate(H5P_LINK_CREATE);
    H5Pset_create_intermediate_group(lcpl, 1);
    hid_t space = H5Screate_simple(int(dims.size()), dims.data(), nullptr);
    hid_t ds = H5Dcreate2(file_, name.c_str(), type, space, lcpl, H5P_DEFAULT, H5P_DEFAULT);
    H5Dwrite(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data());
    H5Sclose(space);
    H5Pclose(lcpl);
    datasets_.push_back(ds);
    return ds;
  }
  void close_datasets() {
    for (hid_t d : datasets_) H5Dclose(d);
    datasets_.clear();
  }

 private:
  hid_t file_;
  std::vector<hid_t> datasets_;
};

TEST(ReaderH5, PlainFileInt16WithAttributes) {
  TempDir dir;
  const std::string path = dir.file("ct.h5");
  const std::vector<std::int16_t> values = {-1024, -1, 0, 1, 2, 3000};
  {
    H5Writer w(path);
    hid_t ds = w.dataset("/scan/ct", {1, 2, 3}, H5T_NATIVE_INT16, values);  // [D][H][W]
    const double spacing[3] = {0.7, 0.8, 2.5}, origin[3] = {-1, -2, -3}, scale = 0.5;
    h5::write_double_attribute(ds, "spacing", spacing, 3, path);
    h5::write_double_attribute(ds, "origin", origin, 3, path);
    h5::write_double_attribute(w.file(), "value_scale", &scale, 1, path);  // on the root: also found
    w.close_datasets();
  }
  for (const std::string& spec : {path, path + ":/scan/ct"}) {  // the only 3-D dataset, or named
    SCOPED_TRACE(spec);
    AnyVolume v = load_volume(spec);
    ASSERT_EQ(dtype_of(v), DType::U16);
    const auto& vol = std::get<Volume<std::uint16_t>>(v);
    EXPECT_EQ(vol.grid.dims, (std::array<int, 3>{3, 2, 1}));
    expect_vec_eq(vol.grid.spacing, {0.7, 0.8, 2.5});
    expect_vec_eq(vol.grid.origin, {-1, -2, -3});
    EXPECT_EQ(vol.value_scale, 0.5);
    EXPECT_EQ(vol.value_offset, -0.5 * 32768);
    std::vector<double> expected;
    for (auto x : values) expected.push_back(0.5 * x);
    EXPECT_EQ(physical_values(v), expected);
  }
}

TEST(ReaderH5, DoubleAndU8) {
  TempDir dir;
  const std::string path = dir.file("d.h5");
  const std::vector<double> d = {0.1, -2.5, 3, 4, 5, 6, 7, 8};
  const std::vector<std::uint8_t> u = {9, 8, 7, 6, 5, 4, 3, 2};
  {
    H5Writer w(path);
    w.dataset("/volume", {2, 2, 2}, H5T_NATIVE_DOUBLE, d);
    w.dataset("/other", {2, 2, 2}, H5T_NATIVE_UINT8, u);
    w.close_datasets();
  }
  AnyVolume v = load_volume(path);  // /volume is the default even among several 3-D datasets
  ASSERT_EQ(dtype_of(v), DType::F32);
  std::vector<double> expected;
  for (double x : d) expected.push_back(double(float(x)));
  EXPECT_EQ(physical_values(v), expected);
  v = load_volume(path + ":/other");
  ASSERT_EQ(dtype_of(v), DType::U8);
  EXPECT_EQ(std::get<Volume<std::uint8_t>>(v).data, u);
}

TEST(ReaderH5, Errors) {
  TempDir dir;
  const std::string flat = dir.file("flat.h5"), many = dir.file("many.h5"), none = dir.file("none.h5");
  const std::vector<float> f(24, 1.0f);
  {
    H5Writer w(flat);
    w.dataset("/image", {4, 6}, H5T_NATIVE_FLOAT, f);
    w.close_datasets();
  }
  {
    H5Writer w(many);
    w.dataset("/a", {2, 3, 4}, H5T_NATIVE_FLOAT, f);
    w.dataset("/g/b", {2, 3, 4}, H5T_NATIVE_FLOAT, f);
    w.close_datasets();
  }
  { H5Writer w(none); }
  expect_input_error([&] { load_volume(flat + ":/image"); }, flat,
                     "dataset '/image': is 2-D (4x6), expected a 3-D dataset with dims [D][H][W]");
  expect_load_error(flat, {}, "no 3-D dataset in the file (datasets: /image (2-D))");
  expect_load_error(many, {}, "several 3-D datasets (/a (3-D), /g/b (3-D)); name one as " + many + ":/DATASET");
  expect_input_error([&] { load_volume(many + ":/nope"); }, many, "no dataset '/nope' (datasets: /a (3-D), /g/b (3-D))");
  expect_load_error(none, {}, "no 3-D dataset in the file (datasets: none)");
  // A bad attribute: spacing with 2 numbers.
  const std::string bad_attr = dir.file("attr.h5");
  {
    H5Writer w(bad_attr);
    hid_t ds = w.dataset("/volume", {2, 3, 4}, H5T_NATIVE_FLOAT, f);
    const double two[2] = {1, 2};
    h5::write_double_attribute(ds, "spacing", two, 2, bad_attr);
    w.close_datasets();
  }
  expect_load_error(bad_attr, {}, "attribute 'spacing' must hold 3 numbers");
}

TEST(ReaderH5, OtherArtifactRefused) {
  TempDir dir;
  const std::string path = dir.file("leap.h5");
  {
    H5Writer w(path);
    w.dataset("/volume", {2, 2, 2}, H5T_NATIVE_FLOAT, std::vector<float>(8, 0.0f));
    ArtifactInfo info;
    info.format = "hpvkit.leapvolume/1";
    info.tool = "leap";
    write_artifact_attributes(w.file(), info);
    w.close_datasets();
  }
  expect_load_error(path, {}, path + ": is a 'hpvkit.leapvolume/1' artifact, expected 'hpvkit.volume/1'");
}

}  // namespace
}  // namespace hpv
