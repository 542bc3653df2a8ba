// A rig with its own joint names is driven by samples in WebXR names (rig/joint_roles.h): the
// WebXR hand renamed to Rigify's and Mixamo's conventions (Mixamo: the finger metacarpals named
// so that they play no role, as in rigs without them) poses exactly like the original, and
// the canonical JSON of a sample keeps the WebXR names.
#include <gtest/gtest.h>

#include <glm/gtc/type_ptr.hpp>
#include <nlohmann/json.hpp>

#include "core/file_io.h"
#include "pose/forward_kinematics.h"
#include "pose/joint_sample.h"
#include "rig/gltf_loader.h"
#include "rig/joint_roles.h"
#include "support/assets.h"
#include "support/gltf_rewrite.h"

namespace handcast {
namespace {

std::map<std::string, std::string> Rigify() {
  std::map<std::string, std::string> m = {{"wrist", "hand.R"}};
  const char* fingers[] = {"index", "middle", "ring", "pinky"};
  for (int i = 0; i < 4; ++i) {
    const std::string w = std::string(fingers[i]) + "-finger-";
    const std::string r = std::string("f_") + fingers[i];
    m[w + "metacarpal"] = "palm.0" + std::to_string(i + 1) + ".R";
    m[w + "phalanx-proximal"] = r + ".01.R";
    m[w + "phalanx-intermediate"] = r + ".02.R";
    m[w + "phalanx-distal"] = r + ".03.R";
    m[w + "tip"] = r + ".tip.R";
  }
  m["thumb-metacarpal"] = "thumb.01.R";
  m["thumb-phalanx-proximal"] = "thumb.02.R";
  m["thumb-phalanx-distal"] = "thumb.03.R";
  m["thumb-tip"] = "thumb.tip.R";
  return m;
}

std::map<std::string, std::string> Mixamo() {
  std::map<std::string, std::string> m = {{"wrist", "mixamorig:RightHand"}};
  const char* fingers[] = {"Index", "Middle", "Ring", "Pinky"};
  const char* webxr[] = {"index", "middle", "ring", "pinky"};
  for (int i = 0; i < 4; ++i) {
    const std::string w = std::string(webxr[i]) + "-finger-";
    const std::string r = std::string("mixamorig:RightHand") + fingers[i];
    m[w + "metacarpal"] = std::string("mixamorig:RightPalmCarpal") + std::to_string(i);
    m[w + "phalanx-proximal"] = r + "1";
    m[w + "phalanx-intermediate"] = r + "2";
    m[w + "phalanx-distal"] = r + "3";
    m[w + "tip"] = r + "4";
  }
  m["thumb-metacarpal"] = "mixamorig:RightHandThumb1";
  m["thumb-phalanx-proximal"] = "mixamorig:RightHandThumb2";
  m["thumb-phalanx-distal"] = "mixamorig:RightHandThumb3";
  m["thumb-tip"] = "mixamorig:RightHandThumb4";
  return m;
}

std::vector<glm::mat4> Posed(const Rig& rig, const JointSample& s) {
  std::vector<glm::mat4> world(static_cast<std::size_t>(rig.skeleton.joint_count()));
  PoseJob job{&rig.skeleton, rig.joint_axes, &s, world, {}};
  EXPECT_TRUE(job.Validate().ok());
  job.Run();
  return world;
}

TEST(RigNames, ARenamedHandPosesLikeTheWebXrHandFromWebXrSamples) {
  tinygltf::Model model;
  HANDCAST_REQUIRE_ASSET(test::LoadGltfModel(test::kWebXrRightGlb, &model),
                         test::kWebXrRightGlb << " (run scripts/setup.sh)");
  test::ChainWebXrJoints(model);  // rigs from modelling tools are hierarchies
  auto original = LoadGltfRig(test::kWebXrRightGlb);
  ASSERT_TRUE(original.ok()) << original.status().ToString();
  auto fist = ReadFileToString(std::string(HANDCAST_SOURCE_DIR) + "/configs/poses/hand-fist.json");
  ASSERT_TRUE(fist.ok());
  auto want_sample = ParseJointSample(*fist, *original);
  ASSERT_TRUE(want_sample.ok()) << want_sample.status().ToString();
  const std::vector<glm::mat4> want = Posed(*original, *want_sample);

  for (const auto& [convention, rename] :
       {std::pair{"Rigify", Rigify()}, std::pair{"Mixamo", Mixamo()}}) {
    SCOPED_TRACE(convention);
    auto rig = LoadGltfRigFromMemory(
        test::Rewritten(model, 1.0, glm::dvec3(0.0), glm::dquat(1, 0, 0, 0), 1.0, rename),
        std::string(convention) + ".glb", {JointNaming::kNodes});
    ASSERT_TRUE(rig.ok()) << rig.status().ToString();
    const Skeleton& sk = rig->skeleton;
    for (const auto& p : FindJointRoles(sk).problems) ADD_FAILURE() << p;
    for (const auto& [webxr, own] : rename) {
      const int j = sk.Find(own);
      ASSERT_GE(j, 0) << own;
      const bool metacarpal_less = std::string(convention) == "Mixamo" &&
                                   webxr.find("finger-metacarpal") != std::string::npos;
      EXPECT_EQ(sk.roles[static_cast<std::size_t>(j)], metacarpal_less ? "" : webxr) << own;
    }
    auto sample = ParseJointSample(*fist, *rig);
    ASSERT_TRUE(sample.ok()) << sample.status().ToString();
    const std::vector<glm::mat4> got = Posed(*rig, *sample);
    for (const auto& [webxr, own] : rename) {
      const auto a = static_cast<std::size_t>(original->skeleton.Find(webxr));
      const auto b = static_cast<std::size_t>(sk.Find(own));
      for (int k = 0; k < 16; ++k)
        ASSERT_NEAR(glm::value_ptr(got[b])[k], glm::value_ptr(want[a])[k], 1e-6) << own;
    }
    // The sample's canonical JSON speaks WebXR, whatever the rig calls its joints.
    EXPECT_EQ(JointSampleToJson(*sample, sk)["angles"],
              JointSampleToJson(*want_sample, original->skeleton)["angles"]);
  }
}

TEST(RigNames, AnglesOfAWebXrJointTheRigLacksGoToTheNearestJointItHas) {
  tinygltf::Model model;
  HANDCAST_REQUIRE_ASSET(test::LoadGltfModel(test::kWebXrRightGlb, &model),
                         test::kWebXrRightGlb << " (run scripts/setup.sh)");
  test::ChainWebXrJoints(model);
  auto rig = LoadGltfRigFromMemory(
      test::Rewritten(model, 1.0, glm::dvec3(0.0), glm::dquat(1, 0, 0, 0), 1.0, Mixamo()),
      "mixamo.glb", {JointNaming::kNodes});
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  auto s = ParseJointSample(R"({"angles": {"index-finger-metacarpal": [5, 3, 0],
                                           "index-finger-phalanx-proximal": [40, 0, 0],
                                           "middle-finger-metacarpal": [2, 0, 0],
                                           "index-finger-tip": [10, 0, 0]}})",
                            *rig);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  const auto deg = [&](const char* joint) {
    return glm::degrees(s->angles_rad[static_cast<std::size_t>(rig->skeleton.Find(joint))]);
  };
  EXPECT_NEAR(deg("mixamorig:RightHandIndex1").x, 45.0f, 1e-4f) << "metacarpal + proximal";
  EXPECT_NEAR(deg("mixamorig:RightHandIndex1").y, 3.0f, 1e-4f);
  EXPECT_NEAR(deg("mixamorig:RightHandMiddle1").x, 2.0f, 1e-4f);
  EXPECT_NEAR(deg("mixamorig:RightHandIndex4").x, 10.0f, 1e-4f) << "the rig has this tip: its own";
  // A name that is neither the rig's nor WebXR's is still refused, by name.
  auto bad = ParseJointSample(R"({"angles": {"index-finger-knuckle": [5, 0, 0]}})", *rig);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("index-finger-knuckle"), std::string::npos);
}

}  // namespace
}  // namespace handcast
