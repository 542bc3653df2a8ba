// Joint poses (PUBLISH_SAMPLE format joint_poses) arrive from publishers over the network: any
// poses must give a sample or an error, never a crash, a hang or a non-finite angle, and the
// angles stay inside the rig's limits. Input: 30-byte records as on the wire (u16 index, f32 x3
// position, f32 x4 orientation x, y, z, w), for the builtin finger (a WebXR wrist and index).
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "pose/joint_poses.h"
#include "rig/builtin_finger.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const handcast::Rig rig = handcast::MakeBuiltinFinger();
  static const auto converter = handcast::JointPoseConverter::Create(rig);
  if (!converter.ok()) __builtin_trap();
  std::vector<handcast::JointPoseInput> poses;
  for (std::size_t at = 0; at + 30 <= size && poses.size() < 256; at += 30) {
    std::uint16_t index;
    float f[7];
    std::memcpy(&index, data + at, 2);
    std::memcpy(f, data + at + 2, sizeof f);
    // Mostly valid WebXR indices, and (top bit of the index) orientations normalised here, so
    // that the conversion itself runs often, not only the checks.
    glm::quat q(f[6], f[3], f[4], f[5]);
    if (index & 0x8000) {
      const float n = std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
      if (std::isfinite(n) && n > 1e-3f) q = q / n;
    }
    poses.push_back({index % 32, {f[0], f[1], f[2]}, q});
  }
  handcast::JointSample s;
  int clamped = 0;
  if (!converter->Convert(poses, &s, &clamped).ok()) return 0;
  for (std::size_t j = 0; j < s.angles_rad.size(); ++j)
    for (int k = 0; k < 3; ++k) {
      const float a = s.angles_rad[j][k];
      if (!std::isfinite(a)) __builtin_trap();
      const float deg = a * 57.29577951308232f;
      if (deg < rig.limits[j].min[k] - 1e-3f || deg > rig.limits[j].max[k] + 1e-3f)
        __builtin_trap();
    }
  if (!std::isfinite(s.root_rotation.w) || !std::isfinite(s.root_position_m.x)) __builtin_trap();
  return 0;
}
