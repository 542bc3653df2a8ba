#include "wrinkle/wrinkle_curves.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <glm/geometric.hpp>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <optional>

#include "core/file_io.h"
#include "core/json.h"

namespace handcast {
namespace {

using nlohmann::json;

// Wrinkle curve files are small; a larger one is a mistake (or an attack).
constexpr std::uint64_t kMaxFileBytes = 16ull << 20;

std::string FormatNumber(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%g", v);
  return buf;
}

// Every key of `object` must be one of `known` (or "comment"): a misspelt optional field would
// otherwise silently fall back to its default.
Status CheckKeys(const json& object, std::initializer_list<const char*> known,
                 const std::string& where) {
  for (auto it = object.begin(); it != object.end(); ++it) {
    bool ok = it.key() == "comment";
    for (const char* k : known) ok = ok || it.key() == k;
    if (!ok) return InvalidArgument(where + it.key() + ": unknown field");
  }
  return Status::Ok();
}

const json* Find(const json& object, const char* key) {
  const auto it = object.find(key);
  return it == object.end() ? nullptr : &*it;
}

// A length in metres within [min_m, max_m] (min exclusive when `positive`).
StatusOr<float> ReadLength(const json& j, const std::string& field, bool positive, float max_m) {
  if (!j.is_number()) return InvalidArgument(field + ": expected a number (metres)");
  const double v = j.get<double>();
  const bool low_ok = positive ? v > 0.0 : v >= 0.0;
  if (!std::isfinite(v) || !low_ok || v > max_m)
    return InvalidArgument(field + ": expected a finite number in " + (positive ? "(0, " : "[0, ") +
                           FormatNumber(max_m) + "] metres, got " + FormatNumber(v));
  return static_cast<float>(v);
}

StatusOr<WrinkleSide> ReadSide(const json& j, const std::string& field) {
  if (j.is_string()) {
    const auto& s = j.get_ref<const std::string&>();
    if (s == "palmar") return WrinkleSide::kPalmar;
    if (s == "dorsal") return WrinkleSide::kDorsal;
  }
  return InvalidArgument(field + ": expected \"palmar\" or \"dorsal\"");
}

StatusOr<glm::vec3> ReadPoint(const json& j, const std::string& field) {
  const std::string expected = field + ": expected [x, y, z] finite numbers (metres, within ±" +
                               FormatNumber(kMaxWrinkleCoordinateM) + ")";
  if (!j.is_array() || j.size() != 3) return InvalidArgument(expected);
  glm::vec3 p;
  for (std::size_t i = 0; i < 3; ++i) {
    if (!j[i].is_number()) return InvalidArgument(expected);
    const double v = j[i].get<double>();
    if (!std::isfinite(v) || std::abs(v) > kMaxWrinkleCoordinateM) return InvalidArgument(expected);
    p[static_cast<int>(i)] = static_cast<float>(v);
  }
  return p;
}

struct Defaults {
  std::optional<float> width_m, max_height_m, r_min_m;
  std::optional<WrinkleSide> side;
};

StatusOr<Defaults> ReadDefaults(const json& j, const std::string& where) {
  Defaults d;
  if (!j.is_object()) return InvalidArgument(where + "defaults: expected an object");
  HANDCAST_RETURN_IF_ERROR(
      CheckKeys(j, {"width_m", "max_height_m", "r_min_m", "side"}, where + "defaults."));
  if (const json* v = Find(j, "width_m")) {
    HANDCAST_ASSIGN_OR_RETURN(d.width_m,
                              ReadLength(*v, where + "defaults.width_m", true, kMaxWrinkleWidthM));
  }
  if (const json* v = Find(j, "max_height_m")) {
    HANDCAST_ASSIGN_OR_RETURN(
        d.max_height_m, ReadLength(*v, where + "defaults.max_height_m", false, kMaxWrinkleHeightM));
  }
  if (const json* v = Find(j, "r_min_m")) {
    HANDCAST_ASSIGN_OR_RETURN(d.r_min_m,
                              ReadLength(*v, where + "defaults.r_min_m", false, kMaxWrinkleRMinM));
  }
  if (const json* v = Find(j, "side")) {
    HANDCAST_ASSIGN_OR_RETURN(d.side, ReadSide(*v, where + "defaults.side"));
  }
  return d;
}

// The curve's own value of a length field, else the default, else an error.
StatusOr<float> CurveLength(const json& curve, const char* key,
                            const std::optional<float>& fallback, const std::string& field,
                            bool positive, float max_m) {
  if (const json* v = Find(curve, key)) return ReadLength(*v, field + key, positive, max_m);
  if (fallback) return *fallback;
  return InvalidArgument(field + key + ": missing (and no defaults." + key + ")");
}

StatusOr<WrinkleCurve> ReadCurve(const json& j, const Defaults& defaults,
                                 const std::string& field) {
  if (!j.is_object()) return InvalidArgument(field + ": expected an object");
  const std::string f = field + ".";
  HANDCAST_RETURN_IF_ERROR(CheckKeys(
      j, {"name", "side", "joint", "points", "closed", "width_m", "max_height_m", "r_min_m"}, f));
  WrinkleCurve c;
  if (const json* v = Find(j, "name")) {
    if (!v->is_string()) return InvalidArgument(f + "name: expected a string");
    c.name = v->get<std::string>();
  }
  if (const json* v = Find(j, "joint")) {
    if (!v->is_string()) return InvalidArgument(f + "joint: expected a string");
    c.joint = v->get<std::string>();
  }
  if (const json* v = Find(j, "side")) {
    HANDCAST_ASSIGN_OR_RETURN(c.side, ReadSide(*v, f + "side"));
  } else if (defaults.side) {
    c.side = *defaults.side;
  } else {
    return InvalidArgument(f + "side: missing (and no defaults.side)");
  }
  if (const json* v = Find(j, "closed")) {
    if (!v->is_boolean()) return InvalidArgument(f + "closed: expected true or false");
    c.closed = v->get<bool>();
  }
  const json* points = Find(j, "points");
  if (points == nullptr) return InvalidArgument(f + "points: missing (expected [[x, y, z], ...])");
  if (!points->is_array()) return InvalidArgument(f + "points: expected an array of [x, y, z]");
  const std::size_t min_points = c.closed ? 3 : 2;
  if (points->size() < min_points)
    return InvalidArgument(f + "points: expected at least " + std::to_string(min_points) +
                           " points" + (c.closed ? " for a closed curve" : "") + ", got " +
                           std::to_string(points->size()));
  if (points->size() > kMaxWrinkleCurvePoints)
    return InvalidArgument(f + "points: more than " + std::to_string(kMaxWrinkleCurvePoints) +
                           " points");
  c.points_m.reserve(points->size());
  for (std::size_t i = 0; i < points->size(); ++i) {
    HANDCAST_ASSIGN_OR_RETURN(glm::vec3 p,
                              ReadPoint((*points)[i], f + "points[" + std::to_string(i) + "]"));
    c.points_m.push_back(p);
  }
  double length = 0.0;
  for (std::size_t i = 1; i < c.points_m.size(); ++i)
    length += glm::distance(c.points_m[i - 1], c.points_m[i]);
  if (!(length > 0.0)) return InvalidArgument(f + "points: the polyline has zero length");

  HANDCAST_ASSIGN_OR_RETURN(
      c.width_m, CurveLength(j, "width_m", defaults.width_m, f, true, kMaxWrinkleWidthM));
  HANDCAST_ASSIGN_OR_RETURN(c.max_height_m, CurveLength(j, "max_height_m", defaults.max_height_m, f,
                                                        false, kMaxWrinkleHeightM));
  HANDCAST_ASSIGN_OR_RETURN(
      c.r_min_m, CurveLength(j, "r_min_m", defaults.r_min_m, f, false, kMaxWrinkleRMinM));
  return c;
}

}  // namespace

const char* WrinkleSideName(WrinkleSide side) {
  return side == WrinkleSide::kDorsal ? "dorsal" : "palmar";
}

StatusOr<WrinkleCurveSet> ParseWrinkleCurves(std::string_view json_text,
                                             const std::string& source_name) {
  const std::string where = source_name + ": ";
  HANDCAST_ASSIGN_OR_RETURN(const json doc, ParseJson(json_text, source_name));
  if (!doc.is_object()) return InvalidArgument(where + "expected a JSON object");
  HANDCAST_RETURN_IF_ERROR(
      CheckKeys(doc, {"format", "version", "rig", "units", "defaults", "curves"}, where));

  const json* format = Find(doc, "format");
  if (format == nullptr || !format->is_string() ||
      format->get_ref<const std::string&>() != "handcast-wrinkle-curves")
    return InvalidArgument(where + "format: expected \"handcast-wrinkle-curves\"");
  const json* version = Find(doc, "version");
  if (version == nullptr || !version->is_number_integer())
    return InvalidArgument(where + "version: expected the integer 1");
  if (version->get<std::int64_t>() != 1)
    return Unsupported(where + "version: " + version->dump() + " is not supported (expected 1)");
  const json* units = Find(doc, "units");
  if (units == nullptr || !units->is_string() || units->get_ref<const std::string&>() != "m")
    return InvalidArgument(where + "units: expected \"m\" (coordinates and lengths in metres)");

  WrinkleCurveSet set;
  if (const json* rig = Find(doc, "rig")) {
    if (!rig->is_string()) return InvalidArgument(where + "rig: expected a string");
    set.rig = rig->get<std::string>();
  }
  Defaults defaults;
  if (const json* d = Find(doc, "defaults")) {
    HANDCAST_ASSIGN_OR_RETURN(defaults, ReadDefaults(*d, where));
  }
  const json* curves = Find(doc, "curves");
  if (curves == nullptr || !curves->is_array())
    return InvalidArgument(where + "curves: expected an array");
  if (curves->size() > kMaxWrinkleCurves)
    return InvalidArgument(where + "curves: more than " + std::to_string(kMaxWrinkleCurves) +
                           " curves");
  set.curves.reserve(curves->size());
  for (std::size_t i = 0; i < curves->size(); ++i) {
    HANDCAST_ASSIGN_OR_RETURN(
        WrinkleCurve c,
        ReadCurve((*curves)[i], defaults, where + "curves[" + std::to_string(i) + "]"));
    set.curves.push_back(std::move(c));
  }
  return set;
}

StatusOr<WrinkleCurveSet> LoadWrinkleCurves(const std::string& path) {
  HANDCAST_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path, kMaxFileBytes));
  return ParseWrinkleCurves(text, path);
}

}  // namespace handcast
