// A joint sample: joint angles relative to the rig's bind pose, the canonical input of the
// pipeline (API, pose files, later the wire):
//
//   {"t": seconds, "angles": {"<joint name>": [flex_deg, abd_deg, twist_deg], ...},
//    "root": {"position": [x, y, z], "rotation": [x, y, z, w]}}
//
// Degrees at this boundary, radians inside. "root" is optional: a rigid motion of the whole
// rig, applied on top of its bind placement (position in metres, rotation a quaternion x,y,z,w).
// Joints not named stay in the bind pose. Unknown joint names and non-finite numbers are errors
// that name them. Safe for untrusted input.
#pragma once

#include <glm/gtc/quaternion.hpp>
#include <glm/vec3.hpp>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"
#include "rig/rig.h"

namespace handcast {

struct JointSample {
  double t_s = 0.0;
  std::vector<glm::vec3> angles_rad;  // per joint of the skeleton: (flex, abduction, twist)
  glm::vec3 root_position_m{0.0f};
  glm::quat root_rotation{1.0f, 0.0f, 0.0f, 0.0f};

  // All zero angles, no root motion.
  static JointSample Bind(int joint_count);
};

struct SampleParseOptions {
  // When set, angles outside the rig's limits are clamped and counted in `clamped`; otherwise
  // they are refused.
  bool clamp_to_limits = true;
};

struct SampleParseReport {
  int clamped = 0;  // angles clamped to the rig's limits
};

StatusOr<JointSample> ParseJointSample(std::string_view json_text, const Rig& rig,
                                       const SampleParseOptions& options = {},
                                       SampleParseReport* report = nullptr);
StatusOr<JointSample> ParseJointSampleJson(const nlohmann::json& doc, const Rig& rig,
                                           const SampleParseOptions& options = {},
                                           SampleParseReport* report = nullptr);

// The canonical JSON of a sample (only joints with non-zero angles are written).
nlohmann::json JointSampleToJson(const JointSample& sample, const Skeleton& skeleton);

// An angle in radians clamped to a rig limit [lo_deg, hi_deg], as the float a sample stores:
// read back in degrees it is inside the limits too, so a log written and parsed again is not
// clamped a second time. Counts a clamp in *clamped (when given). Used by every conversion that
// makes angles (Leap frames, joint poses).
float ClampAngleToLimit(double rad, float lo_deg, float hi_deg, int* clamped);

}  // namespace handcast
