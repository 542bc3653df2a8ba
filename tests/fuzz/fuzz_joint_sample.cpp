// Joint samples arrive from publishers over the network: any bytes must give a sample or an
// error, never a crash, a hang or a non-finite angle.
#include <cmath>
#include <cstdint>
#include <string_view>

#include "pose/joint_sample.h"
#include "rig/builtin_finger.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const handcast::Rig rig = [] {
    handcast::Rig r = handcast::MakeBuiltinFinger();
    for (auto& l : r.limits) {
      l.min = glm::vec3(-120.0f);
      l.max = glm::vec3(120.0f);
    }
    return r;
  }();
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  for (bool clamp : {true, false}) {
    handcast::SampleParseOptions options;
    options.clamp_to_limits = clamp;
    auto s = handcast::ParseJointSample(text, rig, options);
    if (!s.ok()) continue;
    for (const auto& a : s->angles_rad)
      if (!std::isfinite(a.x) || !std::isfinite(a.y) || !std::isfinite(a.z) ||
          std::fabs(a.x) > 2.1f)
        __builtin_trap();
    if (!std::isfinite(s->root_rotation.w) || !std::isfinite(s->t_s)) __builtin_trap();
  }
  return 0;
}
