// Forward kinematics from joint angles relative to the bind pose.
//
// Per joint j with angles (flex, abd, twist) about j's own joint-local axes (Rig::joint_axes):
//   delta_j        = R(abduction_axis, abd) * R(flex_axis, flex) * R(twist_axis, twist)
//   posed_local_j  = T(bind_local_translation_j) * R(bind_local_rotation_j * delta_j)
//   posed_world_j  = posed_world_parent * posed_local_j      (root: root_motion * bind_local)
//   skin_j         = posed_world_j * inverse_bind_j
// All transforms rigid. Allocates nothing: outputs are spans of joint_count.
#pragma once

#include <glm/mat4x4.hpp>
#include <span>

#include "core/status.h"
#include "pose/joint_sample.h"
#include "rig/rig.h"

namespace handcast {

struct PoseJob {
  const Skeleton* skeleton = nullptr;
  std::span<const JointAxes> axes;  // joint_count: Rig::joint_axes
  const JointSample* sample = nullptr;
  std::span<glm::mat4> posed_world;      // out, joint_count
  std::span<glm::mat4> skin_transforms;  // out, joint_count (may be empty)

  Status Validate() const;
  void Run() const;  // requires Validate().ok()
};

// The local rotation delta for angles (flex, abd, twist) in radians about one joint's axes.
glm::quat JointDelta(const JointAxes& axes, const glm::vec3& angles_rad);

}  // namespace handcast
