// Unit dual quaternions for rigid motions (Kavan, Collins, Zara, O'Sullivan 2008).
// q̂ = q0 + ε qε with qε = ½ t q0: q0 the rotation, t the translation as a pure quaternion.
#pragma once

#include <glm/gtc/quaternion.hpp>
#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

namespace handcast {

struct DualQuat {
  glm::quat real{1.0f, 0.0f, 0.0f, 0.0f};
  glm::quat dual{0.0f, 0.0f, 0.0f, 0.0f};

  // From a rigid 4x4 transform (rotation part orthonormal to float precision).
  static DualQuat FromRigid(const glm::mat4& m);
  static DualQuat FromRotationTranslation(const glm::quat& r, const glm::vec3& t);

  glm::vec3 Translation() const;  // 2 qε q0*
  // Applies the (unit) dual quaternion to a point.
  glm::vec3 TransformPoint(const glm::vec3& p) const;
  glm::vec3 RotateVector(const glm::vec3& v) const;
};

}  // namespace handcast
