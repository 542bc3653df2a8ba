// Joint roles from the naming conventions hand rigs come with (rig/joint_roles.h): a skeleton
// per convention, with the joints and hierarchy such rigs have (no finger metacarpals in most,
// end bones in some, helpers and a forearm around them), must map onto the WebXR joints.
#include "rig/joint_roles.h"

#include <gtest/gtest.h>

#include <map>
#include <string>
#include <vector>

#include "rig/skeleton.h"

namespace handcast {
namespace {

// A skeleton from (name, parent name) pairs in parent-first order; bind frames at the origin.
Skeleton Make(const std::vector<std::pair<std::string, std::string>>& joints) {
  Skeleton sk;
  for (const auto& [name, parent] : joints) {
    sk.names.push_back(name);
    sk.parents.push_back(parent.empty() ? -1 : sk.Find(parent));
    sk.bind_world.emplace_back(1.0f);
  }
  EXPECT_TRUE(sk.Finalize().ok());
  return sk;
}

// A hand: `wrist` under `arm`, each finger a chain of the given names.
Skeleton Hand(const std::string& arm, const std::string& wrist,
              const std::vector<std::vector<std::string>>& fingers) {
  std::vector<std::pair<std::string, std::string>> joints = {{arm, ""}, {wrist, arm}};
  for (const auto& chain : fingers) {
    std::string parent = wrist;
    for (const auto& n : chain) {
      joints.emplace_back(n, parent);
      parent = n;
    }
  }
  return Make(joints);
}

std::map<std::string, std::string> RolesOf(const Skeleton& sk) {
  std::map<std::string, std::string> out;
  for (int j = 0; j < sk.joint_count(); ++j)
    out[sk.names[static_cast<std::size_t>(j)]] = sk.roles[static_cast<std::size_t>(j)];
  return out;
}

TEST(JointRoles, MixamoNamesWithEndBonesAndNoMetacarpals) {
  std::vector<std::vector<std::string>> f;
  for (const char* n : {"Thumb", "Index", "Middle", "Ring", "Pinky"}) {
    std::vector<std::string> c;
    for (int i = 1; i <= 4; ++i)
      c.push_back(std::string("mixamorig:RightHand") + n + std::to_string(i));
    f.push_back(c);
  }
  const Skeleton sk = Hand("mixamorig:RightForeArm", "mixamorig:RightHand", f);
  const auto r = RolesOf(sk);
  EXPECT_EQ(r.at("mixamorig:RightForeArm"), "");
  EXPECT_EQ(r.at("mixamorig:RightHand"), "wrist");
  EXPECT_EQ(r.at("mixamorig:RightHandThumb1"), "thumb-metacarpal");
  EXPECT_EQ(r.at("mixamorig:RightHandThumb2"), "thumb-phalanx-proximal");
  EXPECT_EQ(r.at("mixamorig:RightHandThumb3"), "thumb-phalanx-distal");
  EXPECT_EQ(r.at("mixamorig:RightHandThumb4"), "thumb-tip");
  EXPECT_EQ(r.at("mixamorig:RightHandIndex1"), "index-finger-phalanx-proximal");
  EXPECT_EQ(r.at("mixamorig:RightHandIndex2"), "index-finger-phalanx-intermediate");
  EXPECT_EQ(r.at("mixamorig:RightHandIndex3"), "index-finger-phalanx-distal");
  EXPECT_EQ(r.at("mixamorig:RightHandIndex4"), "index-finger-tip");
  EXPECT_EQ(r.at("mixamorig:RightHandPinky2"), "pinky-finger-phalanx-intermediate");
  const JointRoles roles = FindJointRoles(sk);
  EXPECT_EQ(roles.side, HandSide::kRight);
  EXPECT_TRUE(roles.problems.empty()) << roles.problems.front();
  EXPECT_EQ(roles.how[static_cast<std::size_t>(sk.Find("mixamorig:RightHandIndex1"))],
            "Mixamo name");
  // Samples speak WebXR: Find resolves a role to the rig's own joint.
  EXPECT_EQ(sk.Find("index-finger-phalanx-proximal"), sk.Find("mixamorig:RightHandIndex1"));
  EXPECT_EQ(sk.Find("index-finger-metacarpal"), -1) << "the rig has none";
}

TEST(JointRoles, RigifyNamesWithPalmBonesAndDeformPrefixes) {
  std::vector<std::vector<std::string>> f = {
      {"DEF-thumb.01.L", "DEF-thumb.02.L", "DEF-thumb.03.L"},
      {"DEF-palm.01.L", "DEF-f_index.01.L", "DEF-f_index.02.L", "DEF-f_index.03.L"},
      {"DEF-palm.02.L", "DEF-f_middle.01.L", "DEF-f_middle.02.L", "DEF-f_middle.03.L"},
      {"DEF-palm.03.L", "DEF-f_ring.01.L", "DEF-f_ring.02.L", "DEF-f_ring.03.L"},
      {"DEF-palm.04.L", "DEF-f_pinky.01.L", "DEF-f_pinky.02.L", "DEF-f_pinky.03.L"}};
  const Skeleton sk = Hand("DEF-forearm.L", "DEF-hand.L", f);
  const auto r = RolesOf(sk);
  EXPECT_EQ(r.at("DEF-hand.L"), "wrist");
  EXPECT_EQ(r.at("DEF-thumb.01.L"), "thumb-metacarpal");
  EXPECT_EQ(r.at("DEF-thumb.03.L"), "thumb-phalanx-distal");
  EXPECT_EQ(r.at("DEF-palm.01.L"), "index-finger-metacarpal");
  EXPECT_EQ(r.at("DEF-palm.04.L"), "pinky-finger-metacarpal");
  EXPECT_EQ(r.at("DEF-f_index.01.L"), "index-finger-phalanx-proximal");
  EXPECT_EQ(r.at("DEF-f_ring.02.L"), "ring-finger-phalanx-intermediate");
  EXPECT_EQ(r.at("DEF-f_pinky.03.L"), "pinky-finger-phalanx-distal");
  EXPECT_EQ(FindJointRoles(sk).side, HandSide::kLeft);
}

TEST(JointRoles, UnrealAndUnityNames) {
  std::vector<std::vector<std::string>> f = {{"thumb_01_r", "thumb_02_r", "thumb_03_r"}};
  for (const char* n : {"index", "middle", "ring", "pinky"})
    f.push_back({std::string(n) + "_metacarpal_r", std::string(n) + "_01_r",
                 std::string(n) + "_02_r", std::string(n) + "_03_r"});
  const auto r = RolesOf(Hand("lowerarm_r", "hand_r", f));
  EXPECT_EQ(r.at("hand_r"), "wrist");
  EXPECT_EQ(r.at("lowerarm_r"), "");
  EXPECT_EQ(r.at("thumb_01_r"), "thumb-metacarpal");
  EXPECT_EQ(r.at("thumb_02_r"), "thumb-phalanx-proximal");
  EXPECT_EQ(r.at("index_metacarpal_r"), "index-finger-metacarpal");
  EXPECT_EQ(r.at("index_01_r"), "index-finger-phalanx-proximal");
  EXPECT_EQ(r.at("pinky_03_r"), "pinky-finger-phalanx-distal");
}

TEST(JointRoles, UltraleapAndLeapNames) {
  {
    std::vector<std::vector<std::string>> f = {
        {"R_thumb_meta", "R_thumb_a", "R_thumb_b", "R_thumb_end"}};
    for (const char* n : {"index", "middle", "ring", "pinky"}) {
      const std::string p = std::string("R_") + n;
      f.push_back({p + "_meta", p + "_a", p + "_b", p + "_c", p + "_end"});
    }
    const auto r = RolesOf(Hand("R_Forearm", "R_Wrist", f));
    EXPECT_EQ(r.at("R_Wrist"), "wrist");
    EXPECT_EQ(r.at("R_thumb_meta"), "thumb-metacarpal");
    EXPECT_EQ(r.at("R_thumb_a"), "thumb-phalanx-proximal");
    EXPECT_EQ(r.at("R_thumb_b"), "thumb-phalanx-distal");
    EXPECT_EQ(r.at("R_thumb_end"), "thumb-tip");
    EXPECT_EQ(r.at("R_middle_meta"), "middle-finger-metacarpal");
    EXPECT_EQ(r.at("R_middle_b"), "middle-finger-phalanx-intermediate");
    EXPECT_EQ(r.at("R_ring_end"), "ring-finger-tip");
  }
  {
    std::vector<std::vector<std::string>> f;
    for (int finger = 0; finger < 5; ++finger) {
      std::vector<std::string> c;
      for (int bone = 0; bone < 4; ++bone)
        c.push_back("Finger_" + std::to_string(finger) + std::to_string(bone));
      f.push_back(c);
    }
    const auto r = RolesOf(Hand("Forearm", "Palm", f));
    EXPECT_EQ(r.at("Palm"), "wrist");
    EXPECT_EQ(r.at("Finger_00"), "") << "Leap's zero-length thumb metacarpal";
    EXPECT_EQ(r.at("Finger_01"), "thumb-metacarpal");
    EXPECT_EQ(r.at("Finger_03"), "thumb-phalanx-distal");
    EXPECT_EQ(r.at("Finger_10"), "index-finger-metacarpal");
    EXPECT_EQ(r.at("Finger_12"), "index-finger-phalanx-intermediate");
    EXPECT_EQ(r.at("Finger_43"), "pinky-finger-phalanx-distal");
  }
}

TEST(JointRoles, OculusAndPlainNames) {
  {
    std::vector<std::vector<std::string>> f = {
        {"b_l_thumb0", "b_l_thumb1", "b_l_thumb2", "b_l_thumb3", "b_l_thumb_null"},
        {"b_l_index1", "b_l_index2", "b_l_index3", "b_l_index_null"},
        {"b_l_middle1", "b_l_middle2", "b_l_middle3", "b_l_middle_null"},
        {"b_l_ring1", "b_l_ring2", "b_l_ring3", "b_l_ring_null"},
        {"b_l_pinky0", "b_l_pinky1", "b_l_pinky2", "b_l_pinky3", "b_l_pinky_null"}};
    const Skeleton sk = Hand("b_l_forearm_stub", "b_l_wrist", f);
    const auto r = RolesOf(sk);
    EXPECT_EQ(r.at("b_l_wrist"), "wrist");
    EXPECT_EQ(r.at("b_l_thumb0"), "") << "the trapezium: no WebXR joint";
    EXPECT_EQ(r.at("b_l_thumb1"), "thumb-metacarpal");
    EXPECT_EQ(r.at("b_l_thumb3"), "thumb-phalanx-distal");
    EXPECT_EQ(r.at("b_l_thumb_null"), "thumb-tip");
    EXPECT_EQ(r.at("b_l_index1"), "index-finger-phalanx-proximal");
    EXPECT_EQ(r.at("b_l_pinky0"), "pinky-finger-metacarpal");
    EXPECT_EQ(r.at("b_l_pinky3"), "pinky-finger-phalanx-distal");
    EXPECT_EQ(FindJointRoles(sk).side, HandSide::kLeft);
  }
  {
    std::vector<std::vector<std::string>> f;
    for (const char* n : {"Thumb", "Index", "Middle", "Ring", "Little"})
      f.push_back({std::string(n) + "1", std::string(n) + "2", std::string(n) + "3"});
    const auto r = RolesOf(Hand("Arm", "Hand", f));
    EXPECT_EQ(r.at("Hand"), "wrist");
    EXPECT_EQ(r.at("Thumb1"), "thumb-metacarpal");
    EXPECT_EQ(r.at("Index1"), "index-finger-phalanx-proximal");
    EXPECT_EQ(r.at("Little3"), "pinky-finger-phalanx-distal");
  }
}

TEST(JointRoles, ProblemsAreNamed) {
  // Two chains naming one finger get no role; names that say nothing are a problem.
  {
    const Skeleton sk =
        Hand("arm", "hand",
             {{"index_01", "index_02", "index_03"}, {"index.01", "x_index.02", "y_index.03"}});
    const JointRoles roles = FindJointRoles(sk);
    EXPECT_EQ(roles.role[static_cast<std::size_t>(sk.Find("index_01"))], "");
    bool named = false;
    for (const auto& p : roles.problems)
      named = named || p.find("not one chain") != std::string::npos;
    EXPECT_TRUE(named);
  }
  {
    const Skeleton sk = Hand("a", "b", {{"c1", "c2"}, {"d1", "d2"}});
    const JointRoles roles = FindJointRoles(sk);
    ASSERT_FALSE(roles.problems.empty());
    EXPECT_NE(roles.problems.front().find("joint_map"), std::string::npos);
  }
  {
    // Both hands in one rig (a body): the side with more finger joints is mapped.
    std::vector<std::vector<std::string>> f = {
        {"hand_l_index_01"}, {"index_01_r", "index_02_r"}, {"middle_01_r"}};
    const Skeleton sk = Hand("root", "body", f);
    const JointRoles roles = FindJointRoles(sk);
    EXPECT_EQ(roles.side, HandSide::kRight);
    EXPECT_EQ(roles.role[static_cast<std::size_t>(sk.Find("hand_l_index_01"))], "");
  }
}

TEST(JointRoles, WebXrNamesAreTheirOwnRoles) {
  Skeleton sk = Make({{"wrist", ""},
                      {"index-finger-metacarpal", "wrist"},
                      {"index-finger-phalanx-proximal", "index-finger-metacarpal"}});
  EXPECT_EQ(sk.roles[2], "index-finger-phalanx-proximal");
  EXPECT_EQ(FindJointRoles(sk).how[0], "WebXR name");
}

}  // namespace
}  // namespace handcast
