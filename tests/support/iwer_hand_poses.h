// Real headset hand poses for tests: npm iwer's Meta-recorded poses (pinch, point, relaxed),
// node_modules/iwer/lib/device/configs/hand/<name>.js. Each gives per WebXR joint
// `jointTransforms.<joint>.offsetMatrix`, a column-major 4x4 (rotation and position in metres)
// in the input source's target-ray space.
//
// The recorded hand is a LEFT hand: iwer's XRHandInput.js mirrors every matrix for the right
// hand (`mirrorMatrixToRight`: M -> S M S with S = diag(-1, 1, 1), a reflection across x = 0),
// so IwerHandPose(name, right = true) applies the same mirror. A reflection keeps the frames
// right-handed (S R S is a rotation) and maps a left hand's positions onto a right hand's.
//
// Placed(pose, at, turn): the pose turned by `turn` about its wrist and moved so that the wrist
// is at `at` (a room-sized local-floor space: the hand where a headset would report it).
#pragma once

#include <cstdlib>
#include <fstream>
#include <glm/gtc/quaternion.hpp>
#include <glm/mat3x3.hpp>
#include <glm/vec3.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "pose/joint_poses.h"
#include "rig/webxr_joints.h"

namespace handcast::test {

inline std::string IwerHandPosePath(const std::string& name) {
  return std::string(HANDCAST_SOURCE_DIR) + "/node_modules/iwer/lib/device/configs/hand/" + name +
         ".js";
}

inline constexpr const char* kIwerPoseNames[3] = {"pinch", "point", "relaxed"};

// The 25 joints of the pose, in the WebXR order, or nullopt when the file is missing or a joint
// (or its 16 numbers) is not found.
inline std::optional<std::vector<JointPoseInput>> IwerHandPose(const std::string& name,
                                                               bool right) {
  std::ifstream in(IwerHandPosePath(name));
  if (!in) return std::nullopt;
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  std::vector<JointPoseInput> out;
  const auto names = WebXrJointNames();
  for (std::size_t i = 0; i < names.size(); ++i) {
    const std::string n(names[i]);
    // `'thumb-tip': {` or, for names that are JS identifiers, `wrist: {`.
    std::size_t at = text.find("'" + n + "':");
    if (at == std::string::npos) at = text.find(" " + n + ":");
    if (at == std::string::npos) return std::nullopt;
    at = text.find("offsetMatrix", at);
    if (at == std::string::npos) return std::nullopt;
    at = text.find('[', at);
    if (at == std::string::npos) return std::nullopt;
    const char* p = text.c_str() + at + 1;
    float m[16];
    for (float& v : m) {
      while (*p == ' ' || *p == ',' || *p == '\n' || *p == '\r' || *p == '\t') ++p;
      char* end = nullptr;
      v = std::strtof(p, &end);
      if (end == p) return std::nullopt;
      p = end;
    }
    if (right) {  // iwer's mirrorMatrixToRight, element by element
      static constexpr float kMirror[16] = {1, -1, -1, 0, -1, 1, 1, 0, -1, 1, 1, 0, -1, 1, 1, 1};
      for (int k = 0; k < 16; ++k) m[k] *= kMirror[k];
    }
    glm::mat3 r(glm::vec3(m[0], m[1], m[2]), glm::vec3(m[4], m[5], m[6]),
                glm::vec3(m[8], m[9], m[10]));
    JointPoseInput j;
    j.index = static_cast<int>(i);
    j.position_m = {m[12], m[13], m[14]};
    j.orientation = glm::normalize(glm::quat_cast(r));
    out.push_back(j);
  }
  return out;
}

inline std::vector<JointPoseInput> Placed(std::vector<JointPoseInput> pose, const glm::vec3& at,
                                          const glm::quat& turn) {
  const glm::vec3 wrist = pose.front().position_m;
  for (JointPoseInput& j : pose) {
    j.position_m = at + turn * (j.position_m - wrist);
    j.orientation = glm::normalize(turn * j.orientation);
  }
  return pose;
}

}  // namespace handcast::test
