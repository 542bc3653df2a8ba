// handcast-log files are replayed from disk and may be cut short or damaged: any bytes must give
// a log or an error naming the line, never a crash, a non-finite angle or time going backwards.
#include <cmath>
#include <cstdint>
#include <string_view>

#include "rig/builtin_finger.h"
#include "source/sample_log.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const handcast::Rig rig = [] {
    handcast::Rig r = handcast::MakeBuiltinFinger();
    for (auto& l : r.limits) {
      l.min = glm::vec3(-120.0f);
      l.max = glm::vec3(120.0f);
    }
    return r;
  }();
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  for (bool clamp : {true, false}) {
    handcast::SampleLogReadOptions options;
    options.parse.clamp_to_limits = clamp;
    auto log = handcast::ParseSampleLog(bytes, "fuzz.jsonl", rig, options);
    if (!log.ok()) continue;
    double last_t = 0.0;
    for (const auto& s : log->samples) {
      if (!std::isfinite(s.t_s) || s.t_s < last_t) __builtin_trap();
      last_t = s.t_s;
      for (const auto& a : s.angles_rad)
        if (!std::isfinite(a.x) || !std::isfinite(a.y) || !std::isfinite(a.z) ||
            std::fabs(a.x) > 2.1f)
          __builtin_trap();
    }
    if (log->truncated && log->dropped_bytes == 0) __builtin_trap();
  }
  return 0;
}
