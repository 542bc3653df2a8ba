// Wrinkle curve files come from users' Blender scenes: a curve set or an error, never a crash.
#include <cmath>
#include <cstdint>
#include <string_view>

#include "wrinkle/wrinkle_curves.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto r = handcast::ParseWrinkleCurves(text, "fuzz.json");
  if (r.ok())
    for (const auto& c : r->curves) {
      if (c.points_m.size() < 2 || !(c.width_m > 0.0f)) __builtin_trap();
      for (const auto& p : c.points_m)
        if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) __builtin_trap();
    }
  return 0;
}
