#include "skin/dual_quaternion.h"

#include <glm/geometric.hpp>

namespace handcast {

DualQuat DualQuat::FromRotationTranslation(const glm::quat& r, const glm::vec3& t) {
  DualQuat d;
  d.real = glm::normalize(r);
  d.dual = glm::quat(0.0f, t.x, t.y, t.z) * d.real * 0.5f;
  return d;
}

DualQuat DualQuat::FromRigid(const glm::mat4& m) {
  return FromRotationTranslation(glm::quat_cast(glm::mat3(m)), glm::vec3(m[3]));
}

glm::vec3 DualQuat::Translation() const {
  const glm::quat t = dual * glm::conjugate(real) * 2.0f;
  return {t.x, t.y, t.z};
}

glm::vec3 DualQuat::RotateVector(const glm::vec3& v) const { return real * v; }

glm::vec3 DualQuat::TransformPoint(const glm::vec3& p) const { return real * p + Translation(); }

}  // namespace handcast
