#include "pose/forward_kinematics.h"

#include <glm/gtc/quaternion.hpp>

namespace handcast {

glm::quat JointDelta(const JointAxes& axes, const glm::vec3& a) {
  return glm::angleAxis(a.y, axes.abduction) * glm::angleAxis(a.x, axes.flex) *
         glm::angleAxis(a.z, axes.twist);
}

Status PoseJob::Validate() const {
  if (!skeleton || !sample) return InvalidArgument("pose job: missing skeleton or sample");
  const std::size_t n = static_cast<std::size_t>(skeleton->joint_count());
  if (axes.size() != n)
    return InvalidArgument("pose job: " + std::to_string(axes.size()) + " joint axes, skeleton " +
                           std::to_string(n) + " joints");
  if (skeleton->eval_order.size() != n) return InvalidArgument("pose job: skeleton not finalised");
  if (sample->angles_rad.size() != n)
    return InvalidArgument("pose job: sample has " + std::to_string(sample->angles_rad.size()) +
                           " joints, skeleton " + std::to_string(n));
  if (posed_world.size() < n) return InvalidArgument("pose job: posed_world too small");
  if (!skin_transforms.empty() && skin_transforms.size() < n)
    return InvalidArgument("pose job: skin_transforms too small");
  return Status::Ok();
}

void PoseJob::Run() const {
  // Computed as skin transforms first: skin_j = skin_parent * (bind_world_j * R(delta_j) *
  // inverse_bind_j), which equals posed_world_j * inverse_bind_j. A joint at rest contributes an
  // exact identity factor, so the bind pose reproduces the rest mesh bit for bit.
  const Skeleton& sk = *skeleton;
  const glm::quat identity(1.0f, 0.0f, 0.0f, 0.0f);
  const bool root_moves =
      sample->root_rotation != identity || sample->root_position_m != glm::vec3(0.0f);
  const glm::mat4 root_motion = RigidTransform(sample->root_rotation, sample->root_position_m);
  std::span<glm::mat4> skin = skin_transforms.empty() ? posed_world : skin_transforms;
  for (int j : sk.eval_order) {
    const auto ju = static_cast<std::size_t>(j);
    const glm::quat delta = JointDelta(axes[ju], sample->angles_rad[ju]);
    glm::mat4 factor(1.0f);
    if (delta != identity) {
      // Rotation about the joint's bind-pose origin, expressed in world.
      factor = sk.bind_world[ju] * glm::mat4_cast(delta) * sk.inverse_bind[ju];
    }
    const int p = sk.parents[ju];
    if (p >= 0) {
      skin[ju] = skin[static_cast<std::size_t>(p)] * factor;
    } else {
      skin[ju] = root_moves ? root_motion * factor : factor;
    }
  }
  if (!skin_transforms.empty())
    for (std::size_t j = 0; j < sk.names.size(); ++j)
      posed_world[j] = skin_transforms[j] * sk.bind_world[j];
  else
    for (std::size_t j = 0; j < sk.names.size(); ++j)
      posed_world[j] = posed_world[j] * sk.bind_world[j];
}

}  // namespace handcast
