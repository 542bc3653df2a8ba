// Wrinkle curve files (`handcast-wrinkle-curves`, version 1; configs/wrinkles/README.md): the
// creases placed in advance (the seed report's modification 2 of Rohmer et al. 2010: no curve
// integration, curves designed in Blender and exported).
//
// Safe for untrusted input (fuzzed): never throws, bounds every count and value, and returns an
// error that names the file and the field ("finger.json: curves[3].points[1]: expected
// [x, y, z] finite numbers"). A file that loads may still describe nonsense geometry; binding
// copes with that (BindWrinkleCurves).
#pragma once

#include <glm/vec3.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace handcast {

enum class WrinkleSide { kPalmar, kDorsal };
const char* WrinkleSideName(WrinkleSide side);

struct WrinkleCurve {
  std::string name;  // "" when the file gives none
  WrinkleSide side = WrinkleSide::kPalmar;
  std::string joint;                // "" when the file gives none
  std::vector<glm::vec3> points_m;  // rig model space, metres; ≥ 2 (≥ 3 when closed)
  bool closed = false;              // the last point joins the first
  float width_m = 0.0f;             // influence half-width across the wrinkle, > 0
  float max_height_m = 0.0f;        // fold height cap, ≥ 0
  float r_min_m = 0.0f;             // R_min of the arc model, ≥ 0 (0: no clamp)
};

struct WrinkleCurveSet {
  std::string rig;  // informational
  std::vector<WrinkleCurve> curves;
};

// Limits of the format (also in the README). Beyond them a file is refused.
inline constexpr std::size_t kMaxWrinkleCurves = 1024;
inline constexpr std::size_t kMaxWrinkleCurvePoints = 4096;
inline constexpr float kMaxWrinkleCoordinateM = 100.0f;  // |x|, |y|, |z|
inline constexpr float kMaxWrinkleWidthM = 0.05f;
inline constexpr float kMaxWrinkleHeightM = 0.02f;
inline constexpr float kMaxWrinkleRMinM = 0.05f;

// `source_name` prefixes every message (the file name, e.g. "finger.json").
StatusOr<WrinkleCurveSet> ParseWrinkleCurves(std::string_view json_text,
                                             const std::string& source_name);
// Reads and parses a file; messages name `path`.
StatusOr<WrinkleCurveSet> LoadWrinkleCurves(const std::string& path);

}  // namespace handcast
