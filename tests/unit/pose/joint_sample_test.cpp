#include "pose/joint_sample.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "rig/builtin_finger.h"

namespace handcast {
namespace {

class JointSampleTest : public ::testing::Test {
 protected:
  void SetUp() override {
    rig_ = MakeBuiltinFinger();
    const int pip = rig_.skeleton.Find("index-finger-phalanx-intermediate");
    rig_.limits[static_cast<std::size_t>(pip)].min = {-5, -5, -5};
    rig_.limits[static_cast<std::size_t>(pip)].max = {110, 5, 5};
  }
  Rig rig_;
};

TEST_F(JointSampleTest, ParsesCanonicalForm) {
  auto s =
      ParseJointSample(R"({"t": 1.25, "angles": {"index-finger-phalanx-intermediate": [90, 0, 0],
      "index-finger-phalanx-distal": [10, 2]}, "root": {"position": [0.1, 0, 0], "rotation": [0, 0, 0, 2]}})",
                       rig_);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_DOUBLE_EQ(s->t_s, 1.25);
  const int pip = rig_.skeleton.Find("index-finger-phalanx-intermediate");
  const int dip = rig_.skeleton.Find("index-finger-phalanx-distal");
  EXPECT_NEAR(s->angles_rad[static_cast<std::size_t>(pip)].x, glm::radians(90.0f), 1e-6f);
  EXPECT_NEAR(s->angles_rad[static_cast<std::size_t>(dip)].y, glm::radians(2.0f), 1e-6f);
  EXPECT_EQ(s->angles_rad[0], glm::vec3(0.0f));  // not named: bind pose
  EXPECT_NEAR(s->root_position_m.x, 0.1f, 1e-7f);
  EXPECT_NEAR(s->root_rotation.w, 1.0f, 1e-7f);  // normalised
}

TEST_F(JointSampleTest, UnknownJointIsAnErrorThatNamesIt) {
  auto s = ParseJointSample(R"({"angles": {"pinky-finger-tip": [1, 0, 0], "elbow": [0]}})", rig_);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), StatusCode::kNotFound);
  EXPECT_NE(s.status().message().find("'pinky-finger-tip'"), std::string::npos);
  EXPECT_NE(s.status().message().find("'elbow'"), std::string::npos);
  // Issue 13: and lists the rig's own joints.
  const std::string& m = s.status().message();
  const std::size_t list = m.find("its joints: ");
  ASSERT_NE(list, std::string::npos) << m;
  for (const std::string& joint : rig_.skeleton.names)
    EXPECT_NE(m.find("'" + joint + "'", list), std::string::npos) << joint << ": " << m;
}

TEST_F(JointSampleTest, NonFiniteAndWrongTypesAreErrorsThatNameTheField) {
  // JSON has no NaN literal; nlohmann refuses it as a parse error.
  EXPECT_EQ(ParseJointSample(R"({"angles": {"wrist": [NaN, 0, 0]}})", rig_).status().code(),
            StatusCode::kParseError);
  nlohmann::json doc = {{"angles", {{"wrist", {std::nan(""), 0.0, 0.0}}}}};
  auto s = ParseJointSampleJson(doc, rig_);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("angles.wrist[0]"), std::string::npos)
      << s.status().message();
  doc = {{"angles", {{"wrist", {0.0, std::numeric_limits<double>::infinity()}}}}};
  EXPECT_NE(ParseJointSampleJson(doc, rig_).status().message().find("angles.wrist[1]"),
            std::string::npos);
  EXPECT_NE(ParseJointSample(R"({"angles": {"wrist": "90"}})", rig_)
                .status()
                .message()
                .find("angles.wrist"),
            std::string::npos);
  EXPECT_NE(ParseJointSample(R"({"angles": {"wrist": [1, 2, 3, 4]}})", rig_)
                .status()
                .message()
                .find("angles.wrist"),
            std::string::npos);
  EXPECT_NE(ParseJointSample(R"({"t": "now"})", rig_).status().message().find("t:"),
            std::string::npos);
  EXPECT_NE(ParseJointSample(R"({"root": {"rotation": [0, 0, 0, 0]}})", rig_)
                .status()
                .message()
                .find("root.rotation"),
            std::string::npos);
  EXPECT_NE(ParseJointSample(R"({"root": {"position": [0, 0]}})", rig_)
                .status()
                .message()
                .find("root.position"),
            std::string::npos);
  EXPECT_NE(ParseJointSample(R"({"angels": {}})", rig_).status().message().find("angels"),
            std::string::npos);
  EXPECT_EQ(ParseJointSample("[1, 2]", rig_).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseJointSample("{", rig_).status().code(), StatusCode::kParseError);
}

TEST_F(JointSampleTest, OutOfRangeAnglesAreClampedOrRefused) {
  SampleParseReport report;
  auto s = ParseJointSample(R"({"angles": {"index-finger-phalanx-intermediate": [150, -9, 0]}})",
                            rig_, {}, &report);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(report.clamped, 2);
  const int pip = rig_.skeleton.Find("index-finger-phalanx-intermediate");
  EXPECT_NEAR(s->angles_rad[static_cast<std::size_t>(pip)].x, glm::radians(110.0f), 1e-6f);
  EXPECT_NEAR(s->angles_rad[static_cast<std::size_t>(pip)].y, glm::radians(-5.0f), 1e-6f);
  SampleParseOptions strict;
  strict.clamp_to_limits = false;
  auto r = ParseJointSample(R"({"angles": {"index-finger-phalanx-intermediate": [150, 0, 0]}})",
                            rig_, strict);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("limits"), std::string::npos);
}

TEST_F(JointSampleTest, RoundTripsThroughJson) {
  auto s = ParseJointSample(
      R"({"t": 0.5, "angles": {"index-finger-phalanx-proximal": [30, 4, -2]}})", rig_);
  ASSERT_TRUE(s.ok());
  auto again = ParseJointSampleJson(JointSampleToJson(*s, rig_.skeleton), rig_);
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  for (std::size_t j = 0; j < s->angles_rad.size(); ++j)
    EXPECT_NEAR(glm::distance(s->angles_rad[j], again->angles_rad[j]), 0.0f, 1e-6f);
}

}  // namespace
}  // namespace handcast
