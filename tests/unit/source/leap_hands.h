// Leap hands for tests made from a posed rig (the joint correspondence of
// source/leap_to_angles.h run backwards, the palm frame from the posed wrist frame), and the
// forward kinematics the source tests measure with.
#pragma once

#include <gtest/gtest.h>

#include <glm/geometric.hpp>
#include <glm/mat4x4.hpp>
#include <string>
#include <vector>

#include "pose/forward_kinematics.h"
#include "rig/rig.h"
#include "source/leap_recording.h"

namespace handcast::test {

inline std::vector<glm::mat4> Pose(const Rig& rig, const JointSample& s) {
  std::vector<glm::mat4> posed(static_cast<std::size_t>(rig.skeleton.joint_count()));
  PoseJob job{&rig.skeleton, rig.joint_axes, &s, posed, {}};
  EXPECT_TRUE(job.Validate().ok());
  job.Run();
  return posed;
}

inline glm::vec3 Position(const std::vector<glm::mat4>& posed, int j) {
  return glm::vec3(posed[static_cast<std::size_t>(j)][3]);
}

// A Leap hand made from a posed rig with all 25 WebXR joints: the joint correspondence run
// backwards, the palm frame from the posed wrist frame (WebXR: -Z toward the fingers, +Y back of
// the hand), the palm position the middle of the middle-finger metacarpal bone.
inline LeapHand HandFromRig(const Rig& rig, const std::vector<glm::mat4>& posed,
                            LeapHandType type) {
  const Skeleton& sk = rig.skeleton;
  LeapHand h;
  h.type = type;
  const glm::mat4& w = posed[static_cast<std::size_t>(sk.Find("wrist"))];
  h.direction = -glm::normalize(glm::vec3(w[2]));
  h.palm_normal = -glm::normalize(glm::vec3(w[1]));
  h.palm_position_m = 0.5f * (Position(posed, sk.Find("middle-finger-metacarpal")) +
                              Position(posed, sk.Find("middle-finger-phalanx-proximal")));
  const char* fingers[] = {"thumb", "index-finger", "middle-finger", "ring-finger", "pinky-finger"};
  for (int f = 0; f < kLeapFingerCount; ++f) {
    LeapFinger& lf = h.fingers[static_cast<std::size_t>(f)];
    const std::string p = std::string(fingers[f]) + "-";
    lf.present = true;
    lf.has_carp = true;
    if (f == 0) {
      lf.joints_m = {
          Position(posed, sk.Find(p + "metacarpal")), Position(posed, sk.Find(p + "metacarpal")),
          Position(posed, sk.Find(p + "phalanx-proximal")),
          Position(posed, sk.Find(p + "phalanx-distal")), Position(posed, sk.Find(p + "tip"))};
    } else {
      lf.joints_m = {Position(posed, sk.Find(p + "metacarpal")),
                     Position(posed, sk.Find(p + "phalanx-proximal")),
                     Position(posed, sk.Find(p + "phalanx-intermediate")),
                     Position(posed, sk.Find(p + "phalanx-distal")),
                     Position(posed, sk.Find(p + "tip"))};
    }
  }
  return h;
}

}  // namespace handcast::test
