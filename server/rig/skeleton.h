// A skeleton: named joints, their parents and the bind pose. Frames: "world" is the rig's
// model space (metres, the space the mesh's rest positions are in); `bind_world[j]` is
// world_from_joint at bind time, and `inverse_bind[j]` its inverse (glTF's inverseBindMatrices).
#pragma once

#include <glm/gtc/quaternion.hpp>
#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace handcast {

struct Skeleton {
  std::vector<std::string> names;
  // The WebXR joint each joint plays (rig/joint_roles.h; "" for none): found by Finalize() from
  // the names and hierarchy unless a loader set them (a rig JSON's joint_map).
  std::vector<std::string> roles;
  std::vector<int> parents;             // -1 for a root
  std::vector<glm::mat4> bind_world;    // world_from_joint in the bind pose
  std::vector<glm::mat4> inverse_bind;  // joint_from_world in the bind pose
  // Filled by Finalize(): parents before children; the rigid bind-local transform of each joint
  // relative to its parent (world for a root).
  std::vector<int> eval_order;
  std::vector<glm::quat> bind_local_rotation;
  std::vector<glm::vec3> bind_local_translation_m;
  std::vector<int> child_count;
  bool has_scale = false;  // a bind matrix whose columns are not unit length (DQS refuses it)

  int joint_count() const { return static_cast<int>(names.size()); }
  // Index of the joint called `name`, else of the joint playing the WebXR joint `name`, or -1.
  int Find(std::string_view name) const;
  // Checks sizes, parent indices and cycles; derives the fields above.
  Status Finalize();
};

// Builds a rigid transform from a rotation and a translation.
glm::mat4 RigidTransform(const glm::quat& rotation, const glm::vec3& translation_m);

}  // namespace handcast
