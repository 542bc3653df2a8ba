// Rig import (rig/rig_import.h): the limits by role are the WebXR rigs' own, and the axes derived
// from the WebXR hands' bone frames are the axes their rig JSONs give by hand; the written rig
// JSON loads and keeps them.
#include "rig/rig_import.h"

#include <gtest/gtest.h>

#include "rig/rig_config.h"
#include "support/assets.h"

namespace handcast {
namespace {

const std::string kRigs = std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/";

TEST(RigImport, DefaultLimitsAreTheWebXrRigsLimits) {
  for (const char* side : {"right", "left"}) {
    auto r = LoadRig(kRigs + "webxr-" + side + ".json");
    HANDCAST_REQUIRE_ASSET(r.ok(), r.status().ToString() << " (run scripts/setup.sh)");
    const Skeleton& sk = r->rig.skeleton;
    for (int j = 0; j < sk.joint_count(); ++j) {
      const auto ju = static_cast<std::size_t>(j);
      const JointLimitsDeg want = DefaultLimitsForRole(sk.roles[ju]).value_or(JointLimitsDeg{});
      EXPECT_EQ(r->rig.limits[ju].min, want.min) << side << " " << sk.names[ju];
      EXPECT_EQ(r->rig.limits[ju].max, want.max) << side << " " << sk.names[ju];
    }
  }
  EXPECT_FALSE(DefaultLimitsForRole("index-finger-tip").has_value());
  EXPECT_FALSE(DefaultLimitsForRole("").has_value());
}

TEST(RigImport, AxesFromTheWebXrBoneFramesAreTheRigJsonAxes) {
  for (HandSide side : {HandSide::kRight, HandSide::kLeft}) {
    const std::string name = side == HandSide::kRight ? "right" : "left";
    auto r = LoadRig(kRigs + "webxr-" + name + ".json");
    HANDCAST_REQUIRE_ASSET(r.ok(), r.status().ToString() << " (run scripts/setup.sh)");
    auto axes = DeriveJointAxes(r->rig.skeleton, side);
    ASSERT_TRUE(axes.ok()) << axes.status().ToString();
    EXPECT_TRUE(axes->snapped) << name;
    EXPECT_EQ(axes->axes.flex, r->rig.axes.flex) << name;
    EXPECT_EQ(axes->axes.abduction, r->rig.axes.abduction) << name;
    EXPECT_EQ(axes->axes.twist, r->rig.axes.twist) << name;
    EXPECT_EQ(axes->joints_used, 12) << name;
    EXPECT_LT(axes->max_bone_off_deg, 3.0) << name;  // 1.6 and 2.3 deg
    EXPECT_TRUE(axes->problems.empty()) << name;
  }
}

TEST(RigImport, WrittenRigJsonLoadsWithTheSameLimitsAndAxes) {
  const std::string glb = std::string(HANDCAST_SOURCE_DIR) +
                          "/node_modules/@webxr-input-profiles/assets/dist/profiles/"
                          "generic-hand/right.glb";
  auto reference = LoadRig(kRigs + "webxr-right.json");
  HANDCAST_REQUIRE_ASSET(reference.ok(), reference.status().ToString());
  auto bare = LoadRig(glb);
  ASSERT_TRUE(bare.ok()) << bare.status().ToString();
  auto made = MakeRigImport(bare->rig, glb, glb);
  ASSERT_TRUE(made.ok()) << made.status().ToString();
  EXPECT_EQ(made->side, HandSide::kRight);  // from the file's name: WebXR names say no side
  EXPECT_EQ(made->joints_mapped, 25);
  EXPECT_NEAR(made->hand_length_m, 0.18, 0.03);
  auto back = LoadRigFromJson(made->doc.dump(), "imported.json");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  const Rig& rig = back->rig;
  ASSERT_EQ(rig.skeleton.joint_count(), reference->rig.skeleton.joint_count());
  for (int j = 0; j < rig.skeleton.joint_count(); ++j) {
    const auto ju = static_cast<std::size_t>(j);
    const int k = reference->rig.skeleton.Find(rig.skeleton.names[ju]);
    ASSERT_GE(k, 0) << rig.skeleton.names[ju];
    EXPECT_EQ(rig.limits[ju].min, reference->rig.limits[static_cast<std::size_t>(k)].min);
    EXPECT_EQ(rig.limits[ju].max, reference->rig.limits[static_cast<std::size_t>(k)].max);
  }
  EXPECT_EQ(rig.axes.flex, reference->rig.axes.flex);
  EXPECT_EQ(rig.axes.abduction, reference->rig.axes.abduction);
  EXPECT_EQ(rig.axes.twist, reference->rig.axes.twist);
  EXPECT_EQ(rig.default_weights, WeightSource::kArtist);
}

TEST(RigImport, ARigWithoutHandJointsIsRefusedSayingWhy) {
  auto finger = LoadRig("builtin:finger");
  ASSERT_TRUE(finger.ok());
  auto made = MakeRigImport(finger->rig, "builtin:finger", "finger");
  ASSERT_FALSE(made.ok());
  EXPECT_NE(made.status().message().find("wrist"), std::string::npos) << made.status().ToString();
}

}  // namespace
}  // namespace handcast
