#include "rig/skeleton.h"

#include <cmath>
#include <glm/geometric.hpp>
#include <glm/gtc/matrix_inverse.hpp>

#include "rig/joint_name_list.h"
#include "rig/joint_roles.h"

namespace handcast {

int Skeleton::Find(std::string_view name) const {
  for (int i = 0; i < joint_count(); ++i)
    if (names[static_cast<std::size_t>(i)] == name) return i;
  for (int i = 0; i < static_cast<int>(roles.size()); ++i)
    if (roles[static_cast<std::size_t>(i)] == name) return i;
  return -1;
}

glm::mat4 RigidTransform(const glm::quat& rotation, const glm::vec3& translation_m) {
  glm::mat4 m = glm::mat4_cast(glm::normalize(rotation));
  m[3] = glm::vec4(translation_m, 1.0f);
  return m;
}

Status Skeleton::Finalize() {
  const std::size_t n = names.size();
  if (n == 0) return InvalidArgument("skeleton has no joints");
  if (n > 65535) return Unsupported("skeleton has more than 65535 joints");
  if (parents.size() != n || bind_world.size() != n)
    return Internal("skeleton arrays differ in length");
  if (inverse_bind.size() != n) {
    inverse_bind.resize(n);
    for (std::size_t j = 0; j < n; ++j) inverse_bind[j] = glm::inverse(bind_world[j]);
  }
  child_count.assign(n, 0);
  for (std::size_t j = 0; j < n; ++j) {
    const int p = parents[j];
    if (p < -1 || p >= static_cast<int>(n) || p == static_cast<int>(j))
      return InvalidArgument("joint '" + names[j] + "' has an invalid parent index " +
                             std::to_string(p));
    if (p >= 0) ++child_count[static_cast<std::size_t>(p)];
    for (std::size_t k = 0; k < j; ++k)
      if (names[k] == names[j]) return InvalidArgument("joint name '" + names[j] + "' repeats");
  }
  // Depth-first order from the roots; a joint never reached sits on a cycle.
  eval_order.clear();
  std::vector<char> placed(n, 0);
  for (std::size_t pass = 0; pass < n && eval_order.size() < n; ++pass) {
    for (std::size_t j = 0; j < n; ++j) {
      if (placed[j]) continue;
      const int p = parents[j];
      if (p < 0 || placed[static_cast<std::size_t>(p)]) {
        placed[j] = 1;
        eval_order.push_back(static_cast<int>(j));
      }
    }
  }
  if (eval_order.size() != n) return InvalidArgument("skeleton parents form a cycle");

  has_scale = false;
  bind_local_rotation.resize(n);
  bind_local_translation_m.resize(n);
  for (std::size_t j = 0; j < n; ++j) {
    const glm::mat4& w = bind_world[j];
    for (int c = 0; c < 3; ++c) {
      const float len = glm::length(glm::vec3(w[c]));
      if (!std::isfinite(len))
        return InvalidArgument("joint '" + names[j] + "': non-finite bind matrix");
      if (std::fabs(len - 1.0f) > 1e-3f) has_scale = true;
    }
    const int p = parents[j];
    const glm::mat4 local = p < 0 ? w : inverse_bind[static_cast<std::size_t>(p)] * w;
    // Orthonormalise before taking the quaternion: float noise (|s - 1| ~ 1e-7 in the WebXR
    // asset) must not leak into the rotation.
    glm::mat3 r(local);
    r[0] = glm::normalize(r[0]);
    r[1] = glm::normalize(r[1] - glm::dot(r[1], r[0]) * r[0]);
    r[2] = glm::cross(r[0], r[1]);
    bind_local_rotation[j] = glm::normalize(glm::quat_cast(r));
    bind_local_translation_m[j] = glm::vec3(local[3]);
  }
  if (roles.size() != n) roles = FindJointRoles(*this).role;
  return Status::Ok();
}

std::string JointNameList(const Skeleton& skeleton) {
  std::string out;
  for (std::size_t j = 0; j < skeleton.names.size(); ++j) {
    out += (out.empty() ? "'" : ", '") + skeleton.names[j] + "'";
    // A joint with its own name: the WebXR joint it plays, the name samples use for it.
    if (j < skeleton.roles.size() && !skeleton.roles[j].empty() &&
        skeleton.roles[j] != skeleton.names[j])
      out += " (" + skeleton.roles[j] + ")";
  }
  return out;
}

}  // namespace handcast
