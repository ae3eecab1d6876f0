// HDF5 artifact conventions: root attributes written and read back, formats checked.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <fstream>
#include <regex>
#include <string>

#include "core/error.h"
#include "io/artifact.h"
#include "support/run_tool.h"

namespace hpv {
namespace {

using test::TempDir;

ArtifactInfo sample_info(const std::string& format) {
  ArtifactInfo info;
  info.format = format;
  info.tool = "leap";
  info.parameters = {{"levels", 4}, {"tf", {{"preset", "bone"}, {"alpha", 0.25}}}, {"name", "ünïcode"}};
  info.inputs = {"data/ct.nrrd", "synthetic:sphere?n=64"};
  return info;
}

void write_file(const std::string& path, const ArtifactInfo& info) {
  hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  write_artifact_attributes(f, info);
  H5Fclose(f);
}

template <class F>
void expect_message(F&& f, const std::string& expected_part) {
  try {
    f();
    ADD_FAILURE() << "no InputError (wanted '" << expected_part << "')";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(expected_part), std::string::npos) << e.what();
  }
}

TEST(ArtifactAttributes, WrittenAndReadBack) {
  TempDir dir;
  const std::string path = dir.file("a.h5");
  const ArtifactInfo info = sample_info("hpvkit.leapvolume/1");
  write_file(path, info);
  ArtifactInfo back = read_artifact_attributes(path);
  EXPECT_EQ(back.format, info.format);
  EXPECT_EQ(back.tool, info.tool);
  EXPECT_EQ(back.parameters, info.parameters);
  EXPECT_EQ(back.inputs, info.inputs);
  EXPECT_EQ(back.version, HPV_VERSION);
  EXPECT_TRUE(std::regex_match(back.created_utc, std::regex(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ)"))) << back.created_utc;
}

TEST(ArtifactAttributes, RewritingReplaces) {
  TempDir dir;
  const std::string path = dir.file("a.h5");
  hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  write_artifact_attributes(f, sample_info("hpvkit.one/1"));
  ArtifactInfo second = sample_info("hpvkit.two/1");
  second.inputs.clear();
  second.parameters = nlohmann::json::object();
  write_artifact_attributes(f, second);
  H5Fclose(f);
  ArtifactInfo back = read_artifact_attributes(path);
  EXPECT_EQ(back.format, "hpvkit.two/1");
  EXPECT_TRUE(back.inputs.empty());
  EXPECT_EQ(back.parameters, nlohmann::json::object());
}

TEST(ArtifactFormat, WrongFormatRefused) {
  TempDir dir;
  const std::string path = dir.file("leap.h5");
  write_file(path, sample_info("hpvkit.leapvolume/1"));
  EXPECT_NO_THROW(require_artifact_format(path, "hpvkit.leapvolume/1"));
  try {
    require_artifact_format(path, "hpvkit.volume/1");
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), path + ": is a 'hpvkit.leapvolume/1' artifact, expected 'hpvkit.volume/1'");
  }
}

TEST(ArtifactFormat, NotAnArtifact) {
  TempDir dir;
  const std::string text = dir.file("text.h5"), plain = dir.file("plain.h5"), missing = dir.file("missing.h5");
  std::ofstream(text) << "not hdf5";
  H5Fclose(H5Fcreate(plain.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT));
  expect_message([&] { read_artifact_attributes(text); }, text + ": not an HDF5 file");
  expect_message([&] { read_artifact_attributes(plain); },
                 plain + ": not an hpvkit artifact (no 'hpvkit_format' attribute)");
  expect_message([&] { require_artifact_format(missing, "hpvkit.volume/1"); },
                 missing + ": cannot open: No such file or directory");
}

TEST(ArtifactAttributes, MalformedJsonAndForeignStringTypes) {
  TempDir dir;
  const std::string path = dir.file("odd.h5");
  hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  // A fixed-length string, as some writers (h5py with numpy bytes, MATLAB) produce.
  hid_t type = H5Tcopy(H5T_C_S1);
  const std::string fmt = "hpvkit.volume/1";
  H5Tset_size(type, fmt.size());
  hid_t space = H5Screate(H5S_SCALAR);
  hid_t attr = H5Acreate2(f, "hpvkit_format", type, space, H5P_DEFAULT, H5P_DEFAULT);
  H5Awrite(attr, type, fmt.data());
  H5Aclose(attr);
  H5Sclose(space);
  H5Tclose(type);
  h5::write_string_attribute(f, "parameters", "{\"broken\": ", path);
  H5Fclose(f);
  expect_message([&] { read_artifact_attributes(path); }, path + ": attribute 'parameters' is not valid JSON");
  f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  h5::write_string_attribute(f, "parameters", "{}", path);
  h5::write_string_attribute(f, "inputs", "{\"a\": 1}", path);
  H5Fclose(f);
  expect_message([&] { read_artifact_attributes(path); }, "attribute 'inputs' is not a JSON array");
  f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  h5::write_string_attribute(f, "inputs", "[]", path);
  const double number = 3;
  h5::write_double_attribute(f, "tool", &number, 1, path);
  H5Fclose(f);
  expect_message([&] { read_artifact_attributes(path); }, "attribute 'tool' is not a string");
  f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  h5::write_string_attribute(f, "tool", "x", path);
  H5Fclose(f);
  EXPECT_EQ(read_artifact_attributes(path).format, fmt);
}

}  // namespace
}  // namespace hpv
