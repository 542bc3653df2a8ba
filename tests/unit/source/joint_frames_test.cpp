// Anatomical frames per joint (rig/joint_frames.h, issue 13): a rig whose bone frames are not
// WebXR's gets its own axes per joint, derived at load, and moves as the WebXR hand does.
//
// The rig: the WebXR right hand (tests/support/gltf_rewrite.h, its joints chained) with the bind
// frames of some joints turned about their own origins (the node rotations changed, the
// children and inverse bind matrices compensated: the same mesh, the same world joint
// positions, other bone frames): the index and middle fingers' bones along local +Y, the ring
// and pinky fingers' along +X, the thumb's along +Y with another roll. Its rig JSON is the WebXR
// rig's without "axes".
//
//   derived      the bare WebXR glbs (right and left) derive exactly WebXR's axes for every
//                joint (so a bare WebXR glb poses as the rig JSON does);
//   pose files   hand-fist.json and finger-flex-90.json deform the turned rig to the WebXR
//                rig's mesh (DQS, within 1e-4 m);
//   flexion      +flex of each finger joint moves its fingertip toward the palm, on the turned
//                right hand and on the left hand with derived axes;
//   leap         the npm leapjs-plugins recording drives the turned rig to the WebXR rig's bone
//                directions;
//   json         "joint_axes" overrides one joint; unknown keys and joints are refused.
#include "rig/joint_frames.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/file_io.h"
#include "pose/forward_kinematics.h"
#include "pose/joint_sample.h"
#include "rig/rig_config.h"
#include "skin/skinning_job.h"
#include "source/leap_to_angles.h"
#include "support/assets.h"
#include "support/gltf_rewrite.h"
#include "unit/source/leap_hands.h"
#include "unit/source/test_paths.h"

namespace handcast {
namespace {

namespace fs = std::filesystem;

const char* const kFingers[4] = {"index-finger", "middle-finger", "ring-finger", "pinky-finger"};

std::string TempDir() {
  const fs::path dir = fs::temp_directory_path() /
                       ("handcast-joint-frames-" + std::to_string(static_cast<long>(::getpid())));
  fs::create_directories(dir);
  return dir.string();
}

// The turns: bones (local -Z in WebXR) onto +Y for index and middle, +X for ring and pinky, +Y
// with a half turn of roll for the thumb; the wrist and metacarpals (index, middle) too.
std::map<std::string, glm::dquat> Turns() {
  const double q = glm::radians(90.0);
  // new = turn^-1 * old: turn^-1 = Rx(90) takes -Z to +Y; Ry(-90) takes -Z to +X.
  const glm::dquat to_y = glm::inverse(glm::angleAxis(q, glm::dvec3(1, 0, 0)));
  const glm::dquat to_x = glm::inverse(glm::angleAxis(-q, glm::dvec3(0, 1, 0)));
  const glm::dquat roll = glm::angleAxis(2.0 * q, glm::dvec3(0, 0, 1));
  std::map<std::string, glm::dquat> out;
  for (int f = 0; f < 4; ++f)
    for (const char* seg :
         {"metacarpal", "phalanx-proximal", "phalanx-intermediate", "phalanx-distal", "tip"})
      out[std::string(kFingers[f]) + "-" + seg] = f < 2 ? to_y : to_x;
  for (const char* seg : {"metacarpal", "phalanx-proximal", "phalanx-distal", "tip"})
    out[std::string("thumb-") + seg] = roll * to_y;
  out["wrist"] = to_x;
  return out;
}

nlohmann::json RigJsonWithoutAxes(const std::string& reference, const std::string& asset) {
  auto text = ReadFileToString(test::RigPath(reference), 1u << 20);
  EXPECT_TRUE(text.ok());
  nlohmann::json doc = nlohmann::json::parse(*text);
  doc.erase("axes");
  doc.erase("wrinkles");
  doc["asset"] = asset;
  doc["joint_naming"] = "auto";
  return doc;
}

StatusOr<LoadedRig> LoadJson(const nlohmann::json& doc, const std::string& name) {
  const std::string path = TempDir() + "/" + name;
  EXPECT_TRUE(WriteFileAtomically(path, doc.dump(1)).ok());
  return LoadRig(path);
}

const Rig* Reference() {
  static const StatusOr<LoadedRig> rig = LoadRig(test::RigPath("webxr-right.json"));
  return rig.ok() ? &rig->rig : nullptr;
}

const Rig* Turned() {
  static const std::unique_ptr<Rig> rig = []() -> std::unique_ptr<Rig> {
    tinygltf::Model model;
    if (!test::LoadGltfModel(test::kWebXrRightGlb, &model)) return nullptr;
    test::ChainWebXrJoints(model);
    test::TurnJointFrames(model, Turns());
    const std::string glb = TempDir() + "/turned-right.glb";
    if (!WriteFileAtomically(
             glb, test::Rewritten(model, 1.0, glm::dvec3(0.0), glm::dquat(1, 0, 0, 0), 1.0))
             .ok())
      return nullptr;
    auto loaded = LoadJson(RigJsonWithoutAxes("webxr-right.json", glb), "turned-right.json");
    EXPECT_TRUE(loaded.ok()) << loaded.status().ToString();
    if (!loaded.ok()) return nullptr;
    return std::make_unique<Rig>(std::move(loaded->rig));
  }();
  return rig.get();
}

const Rig* DerivedLeft() {
  static const std::unique_ptr<Rig> rig = []() -> std::unique_ptr<Rig> {
    const std::string glb =
        fs::absolute(test::RigPath("../../node_modules/@webxr-input-profiles/assets/"
                                   "dist/profiles/generic-hand/left.glb"))
            .lexically_normal()
            .string();
    if (!fs::exists(glb)) return nullptr;
    auto loaded = LoadJson(RigJsonWithoutAxes("webxr-left.json", glb), "derived-left.json");
    EXPECT_TRUE(loaded.ok()) << loaded.status().ToString();
    if (!loaded.ok()) return nullptr;
    return std::make_unique<Rig>(std::move(loaded->rig));
  }();
  return rig.get();
}

#define REQUIRE_RIGS()                                                                     \
  HANDCAST_REQUIRE_ASSET(Reference() && Turned() && DerivedLeft(),                         \
                         test::kWebXrRightGlb << " or webxr-right.json not loadable (run " \
                                                 "scripts/setup.sh)")

std::vector<glm::vec3> Skin(const Rig& rig, const JointSample& s) {
  const std::size_t n = static_cast<std::size_t>(rig.skeleton.joint_count());
  std::vector<glm::mat4> posed(n), skin(n);
  PoseJob pose{&rig.skeleton, rig.joint_axes, &s, posed, skin};
  EXPECT_TRUE(pose.Validate().ok()) << pose.Validate().ToString();
  pose.Run();
  const SkinWeights& w = *rig.artist_weights;
  std::vector<glm::vec3> p(rig.mesh.vertex_count()), nrm(rig.mesh.vertex_count());
  std::vector<float> scratch(SkinningJob::ScratchFloats(n));
  SkinningJob job;
  job.method = SkinningMethod::kDualQuaternion;
  job.skin_transforms = skin;
  job.joint_scratch = scratch;
  job.joints = w.joints;
  job.weights = w.weights;
  job.in_positions = rig.mesh.positions_m;
  job.in_normals = rig.mesh.normals;
  job.out_positions = p;
  job.out_normals = nrm;
  EXPECT_TRUE(job.ValidateWeights().ok());
  job.Run();
  return p;
}

// Joint index of `name` in `rig`, asserting it exists.
int J(const Rig& rig, const std::string& name) {
  const int j = rig.skeleton.Find(name);
  EXPECT_GE(j, 0) << name;
  return j;
}

TEST(JointFrames, TheBareWebXrHandsDeriveWebXrsAxesForEveryJoint) {
  REQUIRE_RIGS();
  for (const char* hand : {"right.glb", "left.glb"}) {
    const std::string glb = fs::path(test::kWebXrRightGlb).parent_path() / hand;
    auto rig = LoadRig(glb);
    ASSERT_TRUE(rig.ok()) << rig.status().ToString();
    const JointAxes webxr;
    ASSERT_EQ(rig->rig.joint_axes.size(),
              static_cast<std::size_t>(rig->rig.skeleton.joint_count()));
    for (std::size_t j = 0; j < rig->rig.joint_axes.size(); ++j) {
      const JointAxes& a = rig->rig.joint_axes[j];
      EXPECT_TRUE(a.flex == webxr.flex && a.abduction == webxr.abduction && a.twist == webxr.twist)
          << hand << " " << rig->rig.skeleton.names[j];
    }
  }
}

TEST(JointFrames, PoseFilesDeformTheTurnedRigToTheWebXrRigsMesh) {
  REQUIRE_RIGS();
  const Rig& ref = *Reference();
  const Rig& turned = *Turned();
  ASSERT_EQ(turned.mesh.vertex_count(), ref.mesh.vertex_count());
  // The frames really are other ones: the index proximal's bone runs along local +Y.
  const JointAxes& a =
      turned.joint_axes[static_cast<std::size_t>(J(turned, "index-finger-phalanx-proximal"))];
  EXPECT_EQ(a.twist, glm::vec3(0, 1, 0));
  for (const char* pose : {"hand-fist.json", "finger-flex-90.json", "hand-point.json"}) {
    SCOPED_TRACE(pose);
    auto text =
        ReadFileToString(std::string(HANDCAST_SOURCE_DIR) + "/configs/poses/" + pose, 1u << 20);
    ASSERT_TRUE(text.ok());
    auto s_ref = ParseJointSample(*text, ref);
    auto s_turned = ParseJointSample(*text, turned);
    ASSERT_TRUE(s_ref.ok() && s_turned.ok()) << s_turned.status().ToString();
    const auto want = Skin(ref, *s_ref), got = Skin(turned, *s_turned);
    double worst = 0.0, moved = 0.0;
    for (std::size_t v = 0; v < want.size(); ++v) {
      worst = std::max(worst, static_cast<double>(glm::distance(want[v], got[v])));
      moved = std::max(moved, static_cast<double>(glm::distance(want[v], ref.mesh.positions_m[v])));
    }
    std::printf(
        "%s: turned rig vs WebXR rig: worst %.3g m (the pose moves vertices up to %.3g m)\n", pose,
        worst, moved);
    EXPECT_GT(moved, 0.01);
    EXPECT_LT(worst, 1e-4);
  }
}

// +flex of each finger joint (index..pinky) moves the fingertip toward the palm (along -back).
void ExpectFlexTowardPalm(const Rig& rig, bool left) {
  const Skeleton& sk = rig.skeleton;
  const JointSample bind = JointSample::Bind(sk.joint_count());
  const auto rest = test::Pose(rig, bind);
  glm::vec3 back = glm::cross(test::Position(rest, J(rig, "middle-finger-phalanx-proximal")) -
                                  test::Position(rest, J(rig, "wrist")),
                              test::Position(rest, J(rig, "index-finger-phalanx-proximal")) -
                                  test::Position(rest, J(rig, "pinky-finger-phalanx-proximal")));
  back = glm::normalize(left ? -back : back);
  for (const char* f : kFingers) {
    const int tip = J(rig, std::string(f) + "-tip");
    for (const char* seg : {"phalanx-proximal", "phalanx-intermediate", "phalanx-distal"}) {
      JointSample s = bind;
      s.angles_rad[static_cast<std::size_t>(J(rig, std::string(f) + "-" + seg))].x =
          glm::radians(30.0f);
      const auto posed = test::Pose(rig, s);
      const glm::vec3 d = test::Position(posed, tip) - test::Position(rest, tip);
      EXPECT_LT(glm::dot(d, back), -0.3f * glm::length(d))
          << rig.name << " " << f << "-" << seg << ": the tip moves " << glm::length(d) * 1e3f
          << " mm, " << glm::dot(d, back) * 1e3f << " mm along the back of the hand";
    }
  }
}

TEST(JointFrames, PlusFlexBendsEveryFingerTowardThePalmOnTheTurnedAndTheLeftHand) {
  REQUIRE_RIGS();
  ExpectFlexTowardPalm(*Turned(), false);
  ExpectFlexTowardPalm(*DerivedLeft(), true);
  ExpectFlexTowardPalm(*Reference(), false);
}

TEST(JointFrames, LeapDrivesTheTurnedRigToTheWebXrRigsBoneDirections) {
  REQUIRE_RIGS();
  HANDCAST_REQUIRE_ASSET(fs::exists(test::FingerTapPath()), test::FingerTapPath());
  const Rig& ref = *Reference();
  const Rig& turned = *Turned();
  auto a = ConvertLeapRecording(test::FingerTapPath(), ref);
  auto b = ConvertLeapRecording(test::FingerTapPath(), turned);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  ASSERT_EQ(a->size(), b->size());
  double worst = 0.0;
  for (std::size_t i = 0; i < a->size(); ++i) {
    const auto pa = test::Pose(ref, (*a)[i]);
    const auto pb = test::Pose(turned, (*b)[i]);
    for (int j = 0; j < ref.skeleton.joint_count(); ++j) {
      const int p = ref.skeleton.parents[static_cast<std::size_t>(j)];
      if (p < 0) continue;
      const std::string& name = ref.skeleton.names[static_cast<std::size_t>(j)];
      const int tj = J(turned, name), tp = turned.skeleton.parents[static_cast<std::size_t>(tj)];
      const glm::dvec3 da = test::Position(pa, j) - test::Position(pa, p);
      const glm::dvec3 db = test::Position(pb, tj) - test::Position(pb, tp);
      if (glm::length(da) < 1e-6) continue;
      worst = std::max(worst, glm::degrees(std::acos(std::clamp(
                                  glm::dot(glm::normalize(da), glm::normalize(db)), -1.0, 1.0))));
    }
  }
  std::printf("Leap finger-tap, %zu frames: turned rig vs WebXR rig bones: worst %.3g deg\n",
              a->size(), worst);
  EXPECT_LT(worst, 0.5);
}

TEST(JointFrames, JointAxesInTheRigJsonOverrideOneJointAndRefuseTyposAndUnknownJoints) {
  REQUIRE_RIGS();
  const std::string glb = test::kWebXrRightGlb;
  nlohmann::json doc = RigJsonWithoutAxes("webxr-right.json", glb);
  doc["joint_axes"] = {{"index-finger-phalanx-distal",
                        {{"flex", {1, 0, 0}}, {"abduction", {0, -1, 0}}, {"twist", {0, 0, -1}}}}};
  auto r = LoadJson(doc, "override.json");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const JointAxes& a =
      r->rig.joint_axes[static_cast<std::size_t>(J(r->rig, "index-finger-phalanx-distal"))];
  EXPECT_EQ(a.flex, glm::vec3(1, 0, 0));
  EXPECT_EQ(a.abduction, glm::vec3(0, -1, 0));
  const JointAxes& other =
      r->rig.joint_axes[static_cast<std::size_t>(J(r->rig, "index-finger-phalanx-proximal"))];
  EXPECT_EQ(other.flex, glm::vec3(-1, 0, 0)) << "the others stay derived";

  doc["joint_axes"] = {{"index-finger-phalanx-distal", {{"flx", {1, 0, 0}}}}};
  r = LoadJson(doc, "typo.json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("unknown key 'flx'"), std::string::npos)
      << r.status().message();
  doc["joint_axes"] = {{"index-finger-phalanx-middle", {{"flex", {1, 0, 0}}}}};
  r = LoadJson(doc, "unknown.json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("index-finger-phalanx-middle"), std::string::npos);
  EXPECT_NE(r.status().message().find("wrist"), std::string::npos) << "lists the rig's joints";
}

}  // namespace
}  // namespace handcast
