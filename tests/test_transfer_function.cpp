// Transfer functions: evaluation, the LUT fast path, loaders and validation.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "core/error.h"
#include "core/transfer_function.h"

namespace hpv {
namespace {

TransferFunction three_points() {
  TransferFunction tf;
  tf.points = {{0.0, 0.0, 0.2, 1.0, 0.0}, {0.25, 1.0, 0.6, 0.0, 0.5}, {1.0, 0.5, 1.0, 0.5, 1.0}};
  return tf;
}

void expect_rgba(Vec4d c, double r, double g, double b, double a, double tol, const std::string& what = "") {
  EXPECT_NEAR(c.x, r, tol) << what;
  EXPECT_NEAR(c.y, g, tol) << what;
  EXPECT_NEAR(c.z, b, tol) << what;
  EXPECT_NEAR(c.w, a, tol) << what;
}

std::string parse_error(const std::string& json) {
  try {
    parse_transfer_function(json, "tf.json");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(TransferFunctionEval, ControlPointsAreExact) {
  TransferFunction tf = three_points();
  for (const TFPoint& p : tf.points) expect_rgba(tf.eval(p.x), p.r, p.g, p.b, p.a, 0, std::to_string(p.x));
}

TEST(TransferFunctionEval, BetweenPointsIsLinear) {
  TransferFunction tf = three_points();
  expect_rgba(tf.eval(0.125), 0.5, 0.4, 0.5, 0.25, 1e-15);
  expect_rgba(tf.eval(0.25 + 0.75 * 0.2), 0.9, 0.68, 0.1, 0.6, 1e-15);
}

TEST(TransferFunctionEval, OutsideTheUnitIntervalClamps) {
  TransferFunction tf = three_points();
  expect_rgba(tf.eval(-0.5), 0.0, 0.2, 1.0, 0.0, 0);
  expect_rgba(tf.eval(7.0), 0.5, 1.0, 0.5, 1.0, 0);
  TransferFunction one;
  one.points = {{0.4, 0.1, 0.2, 0.3, 0.4}};
  for (double x : {-1.0, 0.0, 0.4, 0.9, 2.0}) expect_rgba(one.eval(x), 0.1, 0.2, 0.3, 0.4, 0);
}

TEST(TransferFunctionEval, DuplicatePositionsMakeSteps) {
  TransferFunction tf;
  tf.points = {{0.0, 0, 0, 0, 0}, {0.5, 0, 0, 0, 0}, {0.5, 1, 1, 1, 1}, {1.0, 1, 1, 1, 1}};
  tf.validate("step");
  expect_rgba(tf.eval(0.4999), 0, 0, 0, 0, 0);
  expect_rgba(tf.eval(0.5001), 1, 1, 1, 1, 0);
}

TEST(TransferFunctionLut, MatchesExactEvaluationOnEveryPreset) {
  for (const std::string& name : transfer_function_preset_names()) {
    TransferFunction tf = transfer_function_preset(name);
    tf.validate(name);
    std::vector<Vec4f> lut = tf.make_lut(kTFLutSize);
    ASSERT_EQ(lut.size(), std::size_t(kTFLutSize));
    TFLutView view{lut.data(), kTFLutSize};
    double worst = 0, worst_x = 0;
    for (int i = -10; i <= 100010; ++i) {
      double x = i / 100000.0;
      Vec4d e = tf.eval(x);
      Vec4<double> l = view.lookup(x);
      double err = std::max({std::fabs(l.x - e.x), std::fabs(l.y - e.y), std::fabs(l.z - e.z),
                             std::fabs(l.w - e.w)});
      if (err > worst) worst = err, worst_x = x;
    }
    // The error peaks at a control point between two table entries: about the slope change
    // there times the entry spacing 1/(n-1) over 2 to 4.
    EXPECT_LT(worst, 1e-3) << name << ": worst at x = " << worst_x;
    // The table's end entries are the end values exactly (up to float rounding).
    Vec4d e0 = tf.eval(0), e1 = tf.eval(1);
    EXPECT_NEAR(lut.front().w, e0.w, 1e-7);
    EXPECT_NEAR(lut.back().x, e1.x, 1e-7);
  }
}

TEST(TransferFunctionLut, ExactViewMatchesEval) {
  TransferFunction tf = transfer_function_preset("default");
  TFExactView view{tf.points.data(), int(tf.points.size())};
  for (double x : {-0.1, 0.0, 0.1, 0.2, 0.3, 0.35, 0.5, 0.99, 1.0, 1.5}) {
    Vec4<double> a = view.lookup(x);
    Vec4d b = tf.eval(x);
    EXPECT_EQ(a.x, b.x);
    EXPECT_EQ(a.w, b.w);
    Vec4<float> f = view.lookup(float(x));
    EXPECT_NEAR(f.w, b.w, 1e-6);
  }
}

TEST(TransferFunctionParaView, PresetInDataUnitsMergesColourAndOpacity) {
  // Colour breakpoints at -1000, 500, 3000; opacity at -1000, 200, 3000 (ParaView's groups of
  // [x, alpha, midpoint, sharpness]). The file is a list of presets; the first is used.
  const char* json = R"([{"Name": "ct", "ColorSpace": "RGB",
    "RGBPoints": [-1000, 0, 0, 0,   500, 1, 0.5, 0.25,   3000, 1, 1, 1],
    "Points": [-1000, 0, 0.5, 0,   200, 0.3, 0.5, 0,   3000, 1, 0.5, 0]}])";
  TransferFunction tf = parse_transfer_function(json, "ct.json");
  ASSERT_TRUE(tf.has_domain);
  EXPECT_EQ(tf.domain_lo, -1000.0);
  EXPECT_EQ(tf.domain_hi, 3000.0);
  ASSERT_EQ(tf.points.size(), 4u);  // the union of the two breakpoint lists
  const double xs[] = {0.0, 1200.0 / 4000, 1500.0 / 4000, 1.0};
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(tf.points[i].x, xs[i], 1e-15) << i;
  // At 200 the colour is 1200/1500 = 0.8 of the way from black to (1, 0.5, 0.25).
  const TFPoint& p200 = tf.points[1];
  expect_rgba(Vec4d(p200.r, p200.g, p200.b, p200.a), 0.8, 0.4, 0.2, 0.3, 1e-15);
  // At 500 the opacity is 300/2800 of the way from 0.3 to 1.
  const TFPoint& p500 = tf.points[2];
  expect_rgba(Vec4d(p500.r, p500.g, p500.b, p500.a), 1, 0.5, 0.25, 0.3 + 0.7 * 300.0 / 2800, 1e-15);
  expect_rgba(tf.eval(0), 0, 0, 0, 0, 0);
  expect_rgba(tf.eval(1), 1, 1, 1, 1, 0);
}

TEST(TransferFunctionParaView, WithoutOpacityItRampsOverTheColourRange) {
  TransferFunction tf =
      parse_transfer_function(R"({"RGBPoints": [10, 0, 0, 1,  20, 1, 0, 0]})", "noalpha.json");
  EXPECT_EQ(tf.domain_lo, 10.0);
  EXPECT_EQ(tf.domain_hi, 20.0);
  expect_rgba(tf.eval(0.5), 0.5, 0, 0.5, 0.5, 1e-15);
}

TEST(TransferFunctionJson, OwnFormatWithDomainRoundTrips) {
  const char* json = R"({"domain": [-5, 15], "points": [[0, 0, 0, 0, 0], [0.5, 1, 0.5, 0, 0.2], [1, 1, 1, 1, 1]]})";
  TransferFunction tf = parse_transfer_function(json, "own.json");
  ASSERT_TRUE(tf.has_domain);
  EXPECT_EQ(tf.domain_lo, -5.0);
  EXPECT_EQ(tf.domain_hi, 15.0);
  ASSERT_EQ(tf.points.size(), 3u);
  expect_rgba(tf.eval(0.5), 1, 0.5, 0, 0.2, 0);
  TransferFunction back = parse_transfer_function(transfer_function_to_json(tf), "again");
  EXPECT_EQ(back.domain_lo, -5.0);
  ASSERT_EQ(back.points.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(back.points[i].x, tf.points[i].x);
    EXPECT_EQ(back.points[i].a, tf.points[i].a);
  }
  TransferFunction nodomain = parse_transfer_function(R"({"points": [[0, 1, 1, 1, 1]]})", "nd.json");
  EXPECT_FALSE(nodomain.has_domain);
}

TEST(TransferFunctionJson, InvalidInputsAreRefused) {
  struct Case {
    const char* json;
    const char* expect;
  };
  const Case cases[] = {
      {R"({"points": [[0, 0, 0, 0, 0], [1, 1, 1, 1, 1])", "not valid JSON"},
      {R"({"points": [[0.6, 0, 0, 0, 0], [0.4, 1, 1, 1, 1]]})", "sorted"},
      {R"({"points": [[0, 0, 0, 0, 1.5]]})", "[0, 1]"},
      {R"({"points": [[0, 0, 0, 0, -0.1]]})", "[0, 1]"},
      {R"({"points": [[1.2, 0, 0, 0, 0.5]]})", "[0, 1]"},
      // nlohmann 3.11 refuses an overflowing literal while parsing instead of returning inf.
      {R"({"points": [[0, 0, 0, 0, 1e999]]})", "overflow"},
      {R"({"RGBPoints": [0, 0, 0, 0, 1e999, 1, 1, 1]})", "overflow"},
      {R"({"points": []})", "no control points"},
      {R"({"points": [[0, 0, 0, 0]]})", "[x, r, g, b, a]"},
      {R"({"points": [[0, 0, "red", 0, 0]]})", "numbers"},
      {R"({"colours": [[0, 0, 0, 0, 0]]})", "neither"},
      {R"({"domain": [5, 1], "points": [[0, 0, 0, 0, 0]]})", "lo <= hi"},
      {R"({"domain": [1], "points": [[0, 0, 0, 0, 0]]})", "[lo, hi]"},
      {R"({"RGBPoints": [0, 0, 0]})", "groups of 4"},
      {R"({"RGBPoints": [10, 0, 0, 0, 5, 1, 1, 1]})", "sorted"},
      {R"({"RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1], "Points": [0, 0, 0.5, 0, 1, 2, 0.5, 0]})", "[0, 1]"},
      {R"([])", "empty ParaView preset list"},
      {R"("grayscale")", "JSON object"},
  };
  for (const Case& c : cases) {
    std::string msg = parse_error(c.json);
    EXPECT_EQ(msg.rfind("tf.json: ", 0), 0u) << c.json << " -> " << msg;
    EXPECT_NE(msg.find(c.expect), std::string::npos) << c.json << " -> " << msg;
  }
}

TEST(TransferFunctionJson, NonFiniteValuesBuiltInCodeAreRefused) {
  // JSON cannot carry NaN or inf, but transfer functions built in code can.
  TransferFunction tf = three_points();
  tf.points[1].g = std::nan("");
  EXPECT_THROW(tf.validate("code"), InputError);
  tf = three_points();
  tf.points[2].x = std::numeric_limits<double>::infinity();
  EXPECT_THROW(tf.validate("code"), InputError);
  tf = three_points();
  tf.has_domain = true;
  tf.domain_lo = 0;
  tf.domain_hi = std::numeric_limits<double>::infinity();
  EXPECT_THROW(tf.validate("code"), InputError);
  tf.domain_hi = 1;
  EXPECT_NO_THROW(tf.validate("code"));
}

TEST(TransferFunctionJson, UnknownPresetListsTheKnownOnes) {
  try {
    transfer_function_preset("rainbow");
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    std::string msg = e.what();
    for (const std::string& n : transfer_function_preset_names()) EXPECT_NE(msg.find(n), std::string::npos) << msg;
  }
}

TEST(TransferFunctionDomain, ResolvesAgainstTheDataRange) {
  TransferFunction tf = three_points();
  double lo, hi;
  resolve_domain(tf, -2, 6, &lo, &hi);  // no domain: the data range
  EXPECT_EQ(lo, -2.0);
  EXPECT_EQ(hi, 6.0);
  resolve_domain(tf, 5, 5, &lo, &hi);  // a constant volume: widened around the value
  EXPECT_EQ(lo, 4.5);
  EXPECT_EQ(hi, 5.5);
  tf.has_domain = true;
  tf.domain_lo = 100;
  tf.domain_hi = 200;
  resolve_domain(tf, 5, 5, &lo, &hi);  // an explicit domain wins over the data
  EXPECT_EQ(lo, 100.0);
  EXPECT_EQ(hi, 200.0);
  tf.domain_hi = 100;  // a degenerate explicit domain is widened too
  resolve_domain(tf, 0, 1, &lo, &hi);
  EXPECT_EQ(lo, 99.5);
  EXPECT_EQ(hi, 100.5);
}

}  // namespace
}  // namespace hpv

namespace hpv {
namespace {
// A ParaView step (two RGBPoints at one position) stays a step after the merge.
TEST(TransferFunctionParaView, StepSurvivesMerge) {
  TransferFunction tf = parse_transfer_function(
      R"({"RGBPoints": [0,0,0,0, 0.5,0,0,0, 0.5,1,1,1, 1,1,1,1], "Points": [0,1,0.5,0, 1,1,0.5,0]})", "step");
  EXPECT_DOUBLE_EQ(tf.eval(0.25).x, 0.0);
  EXPECT_DOUBLE_EQ(tf.eval(0.75).x, 1.0);
  EXPECT_DOUBLE_EQ(tf.eval(0.4999).x, 0.0);
  EXPECT_DOUBLE_EQ(tf.eval(0.5001).x, 1.0);
}
}  // namespace
}  // namespace hpv
