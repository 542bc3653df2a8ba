// Leap recordings and Leap v6 frames come from users' files and from publishers: any bytes must
// give frames or an error, and every hand that parses must convert to finite angles inside the
// rig's limits. The rig is a synthetic WebXR hand skeleton (no asset needed).
#include <cmath>
#include <cstdint>
#include <glm/gtc/matrix_transform.hpp>
#include <string>
#include <string_view>

#include "rig/webxr_joints.h"
#include "source/leap_recording.h"
#include "source/leap_to_angles.h"

namespace {

handcast::Rig SyntheticHand() {
  handcast::Rig rig;
  rig.name = "synthetic-right";
  handcast::Skeleton& sk = rig.skeleton;
  const auto names = handcast::WebXrJointNames();
  for (std::string_view name : names) {
    sk.names.emplace_back(name);
    const std::string_view parent = handcast::WebXrParentName(name);
    sk.parents.push_back(parent.empty() ? -1 : sk.Find(parent));
  }
  // Fingers side by side along +X (thumb at -X: a right hand), bones along -Z, 2-4 cm each.
  for (std::size_t j = 0; j < sk.names.size(); ++j) {
    const std::string& n = sk.names[j];
    glm::vec3 p(0.0f);
    if (n != "wrist") {
      const int finger = n.rfind("thumb", 0) == 0    ? 0
                         : n.rfind("index", 0) == 0  ? 1
                         : n.rfind("middle", 0) == 0 ? 2
                         : n.rfind("ring", 0) == 0   ? 3
                                                     : 4;
      int depth = 0;
      for (int a = sk.parents[j]; a > 0; a = sk.parents[static_cast<std::size_t>(a)]) ++depth;
      p = glm::vec3(0.02f * static_cast<float>(finger - 2), 0.0f,
                    -0.01f - 0.03f * static_cast<float>(depth));
    }
    sk.bind_world.push_back(glm::translate(glm::mat4(1.0f), p));
    sk.inverse_bind.push_back(glm::translate(glm::mat4(1.0f), -p));
  }
  if (!sk.Finalize().ok()) __builtin_trap();
  rig.limits.resize(sk.names.size());
  rig.SetAxesForEveryJoint(rig.axes);
  for (auto& l : rig.limits) {
    l.min = glm::vec3(-30.0f, -20.0f, -10.0f);
    l.max = glm::vec3(100.0f, 20.0f, 10.0f);
  }
  return rig;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const handcast::Rig rig = SyntheticHand();
  static const auto right = handcast::LeapToAngles::Create(rig);
  static const auto left = [] {  // the left hand, mirrored onto the right rig
    handcast::LeapConversionOptions o;
    o.hand = handcast::LeapHandType::kLeft;
    o.mirror = true;
    return handcast::LeapToAngles::Create(rig, o);
  }();
  if (!right.ok() || !left.ok()) __builtin_trap();
  handcast::LeapLoadLimits limits;
  limits.max_json_units = 1 << 20;
  limits.max_frames = 2000;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  auto rec = handcast::ParseLeapRecording(bytes, "fuzz.json.lz", limits);
  if (!rec.ok()) return 0;
  double last_t = -1.0;
  for (const auto& frame : rec->frames) {
    if (!(frame.t_s > last_t) && last_t >= 0.0) __builtin_trap();
    last_t = frame.t_s;
    for (const auto& hand : frame.hands) {
      const auto& conv = hand.type == handcast::LeapHandType::kRight ? *right : *left;
      auto s = conv.Convert(hand, frame.t_s);
      if (!s.ok()) __builtin_trap();  // a parsed hand always converts
      for (std::size_t j = 0; j < s->angles_rad.size(); ++j)
        for (int k = 0; k < 3; ++k) {
          const double deg = static_cast<double>(s->angles_rad[j][k]) * 57.295779513082320876798;
          if (!std::isfinite(deg) || deg < rig.limits[j].min[k] || deg > rig.limits[j].max[k])
            __builtin_trap();
        }
      if (!std::isfinite(s->root_position_m.x) || !std::isfinite(s->root_rotation.w))
        __builtin_trap();
    }
  }
  return 0;
}
