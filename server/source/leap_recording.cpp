#include "source/leap_recording.h"

#include <cmath>
#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>
#include <utility>

#include "core/file_io.h"
#include "core/json.h"
#include "source/lz_string.h"

namespace handcast {
namespace {

using nlohmann::json;

constexpr float kMmToM = 0.001f;
constexpr int kMaxKeyDepth = 4;  // format 2 key structures nest two levels deep in practice

StatusOr<double> Number(const json& j, const std::string& field) {
  if (!j.is_number()) return InvalidArgument(field + ": expected a number");
  const double d = j.get<double>();
  if (!std::isfinite(d)) return InvalidArgument(field + ": expected a finite number");
  return d;
}

StatusOr<glm::vec3> Vec3(const json& j, const std::string& field) {
  if (!j.is_array() || j.size() != 3)
    return InvalidArgument(field + ": expected [x, y, z] of finite numbers");
  glm::vec3 v;
  for (int k = 0; k < 3; ++k) {
    const json& e = j[static_cast<std::size_t>(k)];
    if (!e.is_number() || !std::isfinite(e.get<double>()))
      return InvalidArgument(field + ": expected [x, y, z] of finite numbers");
    const double d = e.get<double>();
    // Millimetres of a hand tracker: anything beyond 100 m is not a position but garbage.
    if (std::fabs(d) > 1e5)
      return InvalidArgument(field + ": value " + std::to_string(d) + " out of range");
    v[k] = static_cast<float>(d);
  }
  return v;
}

StatusOr<glm::vec3> UnitVec3(const json& j, const std::string& field) {
  HANDCAST_ASSIGN_OR_RETURN(glm::vec3 v, Vec3(j, field));
  const float len = glm::length(v);
  if (!(len > 1e-6f)) return InvalidArgument(field + ": expected a non-zero direction");
  return v / len;
}

const json* Member(const json& obj, const char* key) {
  const auto it = obj.find(key);
  return it == obj.end() || it->is_null() ? nullptr : &*it;
}

StatusOr<glm::mat3> Basis(const json& j, const std::string& field) {
  if (!j.is_array() || j.size() != 3)
    return InvalidArgument(field + ": expected [xBasis, yBasis, zBasis]");
  glm::mat3 m;
  for (int c = 0; c < 3; ++c) {
    HANDCAST_ASSIGN_OR_RETURN(
        m[c], UnitVec3(j[static_cast<std::size_t>(c)], field + "[" + std::to_string(c) + "]"));
  }
  return m;
}

struct Pointable {
  std::int64_t hand_id = -1;
  int type = -1;
  LeapFinger finger;
};

StatusOr<Pointable> ParsePointable(const json& p, const std::string& field) {
  if (!p.is_object()) return InvalidArgument(field + ": expected an object");
  Pointable out;
  const json* hand_id = Member(p, "handId");
  if (!hand_id || !hand_id->is_number_integer())
    return InvalidArgument(field + ".handId: expected an integer");
  out.hand_id = hand_id->get<std::int64_t>();
  if (const json* id = Member(p, "id")) {
    if (!id->is_number_integer()) return InvalidArgument(field + ".id: expected an integer");
    out.finger.id = id->get<std::int64_t>();
  }
  if (const json* type = Member(p, "type")) {
    if (!type->is_number_integer() || type->get<std::int64_t>() < 0 ||
        type->get<std::int64_t>() >= kLeapFingerCount)
      return InvalidArgument(field + ".type: expected 0 (thumb) ... 4 (pinky)");
    out.type = static_cast<int>(type->get<std::int64_t>());
  } else if (out.finger.id >= 0 && out.hand_id >= 0 && out.finger.id / 10 == out.hand_id &&
             out.finger.id % 10 < kLeapFingerCount) {
    out.type = static_cast<int>(out.finger.id % 10);  // Leap v2 ids: handId * 10 + type
  }
  LeapFinger& f = out.finger;
  static constexpr const char* kNames[] = {"mcpPosition", "pipPosition", "dipPosition"};
  for (int k = 0; k < 3; ++k) {
    const json* v = Member(p, kNames[k]);
    if (!v) return InvalidArgument(field + "." + kNames[k] + ": missing");
    HANDCAST_ASSIGN_OR_RETURN(glm::vec3 mm, Vec3(*v, field + "." + kNames[k]));
    f.joints_m[static_cast<std::size_t>(kLeapMcp + k)] = mm * kMmToM;
  }
  const char* tip_name = Member(p, "btipPosition") ? "btipPosition" : "tipPosition";
  const json* tip = Member(p, tip_name);
  if (!tip) return InvalidArgument(field + ".tipPosition: missing");
  HANDCAST_ASSIGN_OR_RETURN(glm::vec3 tip_mm, Vec3(*tip, field + "." + tip_name));
  f.joints_m[kLeapTip] = tip_mm * kMmToM;
  if (const json* carp = Member(p, "carpPosition")) {
    HANDCAST_ASSIGN_OR_RETURN(glm::vec3 mm, Vec3(*carp, field + ".carpPosition"));
    f.joints_m[kLeapCarp] = mm * kMmToM;
    f.has_carp = true;
  } else {
    f.joints_m[kLeapCarp] = f.joints_m[kLeapMcp];
  }
  if (const json* bases = Member(p, "bases")) {
    if (!bases->is_array() || bases->size() != kLeapBoneCount)
      return InvalidArgument(field + ".bases: expected four bone bases");
    for (int b = 0; b < kLeapBoneCount; ++b) {
      HANDCAST_ASSIGN_OR_RETURN(f.bases[static_cast<std::size_t>(b)],
                                Basis((*bases)[static_cast<std::size_t>(b)],
                                      field + ".bases[" + std::to_string(b) + "]"));
    }
    f.has_bases = true;
  }
  f.present = true;
  return out;
}

StatusOr<LeapHand> ParseHand(const json& h, const std::string& field) {
  if (!h.is_object()) return InvalidArgument(field + ": expected an object");
  LeapHand hand;
  const json* id = Member(h, "id");
  if (!id || !id->is_number_integer()) return InvalidArgument(field + ".id: expected an integer");
  hand.id = id->get<std::int64_t>();
  const json* type = Member(h, "type");
  if (!type || !type->is_string() || (*type != "left" && *type != "right"))
    return InvalidArgument(field + ".type: expected \"left\" or \"right\"");
  hand.type = *type == "left" ? LeapHandType::kLeft : LeapHandType::kRight;
  const json* palm = Member(h, "palmPosition");
  if (!palm) return InvalidArgument(field + ".palmPosition: missing");
  HANDCAST_ASSIGN_OR_RETURN(glm::vec3 palm_mm, Vec3(*palm, field + ".palmPosition"));
  hand.palm_position_m = palm_mm * kMmToM;
  const json* normal = Member(h, "palmNormal");
  if (!normal) return InvalidArgument(field + ".palmNormal: missing");
  HANDCAST_ASSIGN_OR_RETURN(hand.palm_normal, UnitVec3(*normal, field + ".palmNormal"));
  const json* direction = Member(h, "direction");
  if (!direction) return InvalidArgument(field + ".direction: missing");
  HANDCAST_ASSIGN_OR_RETURN(hand.direction, UnitVec3(*direction, field + ".direction"));
  if (std::fabs(glm::dot(hand.palm_normal, hand.direction)) > 0.9f)
    return InvalidArgument(field + ": palmNormal and direction are nearly parallel");
  if (const json* wrist = Member(h, "wrist")) {
    HANDCAST_ASSIGN_OR_RETURN(glm::vec3 mm, Vec3(*wrist, field + ".wrist"));
    hand.wrist_m = mm * kMmToM;
  }
  if (const json* confidence = Member(h, "confidence")) {
    HANDCAST_ASSIGN_OR_RETURN(double c, Number(*confidence, field + ".confidence"));
    hand.confidence = static_cast<float>(c);
  }
  return hand;
}

// Turns one packed format 2 value into the object its key describes.
StatusOr<json> Unpack(const json& key, const json& value, const std::string& field, int depth) {
  if (depth > kMaxKeyDepth) return InvalidArgument(field + ": key structure nested too deeply");
  if (!key.is_array()) return InvalidArgument("frames[0]: key structure: expected an array");
  if (!value.is_array() || value.size() != key.size()) {
    return InvalidArgument(field + ": expected an array of " + std::to_string(key.size()) +
                           " values (the frames[0] key structure)");
  }
  json out = json::object();
  for (std::size_t i = 0; i < key.size(); ++i) {
    const json& k = key[i];
    const json& v = value[i];
    if (k.is_string()) {
      out[k.get<std::string>()] = v;
      continue;
    }
    if (!k.is_object() || k.size() != 1)
      return InvalidArgument("frames[0][" + std::to_string(i) +
                             "]: expected a name or {name: [keys]}");
    const std::string name = k.begin().key();
    const json& spec = k.begin().value();
    const std::string sub = field + "." + name;
    if (v.is_null()) continue;
    if (spec.is_array() && spec.size() == 1 && spec[0].is_array()) {
      // {"hands": [[keys]]}: a list of objects.
      if (!v.is_array()) return InvalidArgument(sub + ": expected an array");
      json list = json::array();
      for (std::size_t e = 0; e < v.size(); ++e) {
        HANDCAST_ASSIGN_OR_RETURN(
            json obj, Unpack(spec[0], v[e], sub + "[" + std::to_string(e) + "]", depth + 1));
        list.push_back(std::move(obj));
      }
      out[name] = std::move(list);
    } else if (spec.is_array()) {
      HANDCAST_ASSIGN_OR_RETURN(json obj, Unpack(spec, v, sub, depth + 1));
      out[name] = std::move(obj);
    } else {
      return InvalidArgument("frames[0]." + name + ": expected [keys] or [[keys]]");
    }
  }
  return out;
}

double FrameRate(const json& metadata) {
  const json* rate = Member(metadata, "frameRate");
  if (!rate) return 0.0;
  double hz = 0.0;
  if (rate->is_number()) {
    hz = rate->get<double>();
  } else if (rate->is_string()) {
    const std::string& s = rate->get_ref<const std::string&>();
    char* end = nullptr;
    hz = std::strtod(s.c_str(), &end);
    if (end == s.c_str()) hz = 0.0;
  }
  return std::isfinite(hz) && hz > 0.0 && hz < 1e5 ? hz : 0.0;
}

}  // namespace

const char* LeapHandTypeName(LeapHandType type) {
  return type == LeapHandType::kLeft ? "left" : "right";
}

const LeapHand* LeapFrame::FindHand(LeapHandType type) const {
  for (const LeapHand& h : hands)
    if (h.type == type) return &h;
  return nullptr;
}

StatusOr<LeapFrame> ParseLeapFrameJson(const json& frame, const std::string& what,
                                       const LeapLoadLimits& limits) {
  if (!frame.is_object()) return InvalidArgument(what + ": expected a frame object");
  LeapFrame out;
  if (const json* id = Member(frame, "id")) {
    if (!id->is_number_integer()) return InvalidArgument(what + ".id: expected an integer");
    out.id = id->get<std::int64_t>();
  }
  const json* timestamp = Member(frame, "timestamp");
  if (!timestamp) return InvalidArgument(what + ".timestamp: missing");
  HANDCAST_ASSIGN_OR_RETURN(out.timestamp_us, Number(*timestamp, what + ".timestamp"));
  if (const json* hands = Member(frame, "hands")) {
    if (!hands->is_array()) return InvalidArgument(what + ".hands: expected an array");
    if (hands->size() > limits.max_hands_per_frame)
      return InvalidArgument(what + ".hands: " + std::to_string(hands->size()) + " hands, limit " +
                             std::to_string(limits.max_hands_per_frame));
    for (std::size_t i = 0; i < hands->size(); ++i) {
      HANDCAST_ASSIGN_OR_RETURN(LeapHand hand,
                                ParseHand((*hands)[i], what + ".hands[" + std::to_string(i) + "]"));
      for (const LeapHand& other : out.hands)
        if (other.id == hand.id)
          return InvalidArgument(what + ".hands[" + std::to_string(i) +
                                 "].id: " + std::to_string(hand.id) + " appears twice");
      out.hands.push_back(std::move(hand));
    }
  }
  if (const json* pointables = Member(frame, "pointables")) {
    if (!pointables->is_array()) return InvalidArgument(what + ".pointables: expected an array");
    if (pointables->size() > limits.max_pointables_per_frame)
      return InvalidArgument(what + ".pointables: " + std::to_string(pointables->size()) +
                             " entries, limit " + std::to_string(limits.max_pointables_per_frame));
    std::vector<int> order(out.hands.size(), 0);
    for (std::size_t i = 0; i < pointables->size(); ++i) {
      const std::string field = what + ".pointables[" + std::to_string(i) + "]";
      const json& p = (*pointables)[i];
      if (p.is_object()) {
        const json* tool = Member(p, "tool");
        if (tool && tool->is_boolean() && tool->get<bool>()) continue;
      }
      HANDCAST_ASSIGN_OR_RETURN(Pointable pointable, ParsePointable(p, field));
      std::size_t h = 0;
      while (h < out.hands.size() && out.hands[h].id != pointable.hand_id) ++h;
      if (h == out.hands.size())
        return InvalidArgument(field + ".handId: " + std::to_string(pointable.hand_id) +
                               " names no hand of this frame");
      const int type = pointable.type >= 0 ? pointable.type : order[h];
      ++order[h];
      if (type >= kLeapFingerCount)
        return InvalidArgument(field + ": more than five fingers on one hand");
      LeapFinger& slot = out.hands[h].fingers[static_cast<std::size_t>(type)];
      if (slot.present)
        return InvalidArgument(field + ".type: a second finger of type " + std::to_string(type));
      slot = pointable.finger;
    }
  }
  return out;
}

namespace {

// ParseLeapRecording, and the kept frames as v6 frame objects when `objects` is given.
StatusOr<LeapRecording> ParseRecording(std::string_view bytes, const std::string& what,
                                       const LeapLoadLimits& limits, std::vector<json>* objects) {
  std::size_t first = 0;
  while (first < bytes.size() && (bytes[first] == ' ' || bytes[first] == '\t' ||
                                  bytes[first] == '\r' || bytes[first] == '\n'))
    ++first;
  json doc;
  if (first < bytes.size() && (bytes[first] == '{' || bytes[first] == '[')) {
    HANDCAST_ASSIGN_OR_RETURN(doc, ParseJson(bytes, what));
  } else {
    auto text = LzStringDecompressFromBase64(bytes, limits.max_json_units);
    if (!text.ok()) return text.status().WithContext(what);
    HANDCAST_ASSIGN_OR_RETURN(doc, ParseJson(*text, what + " (decompressed)"));
  }

  LeapRecording rec;
  const json* frames = nullptr;
  if (doc.is_array()) {
    frames = &doc;  // a bare list of v6 frames
    rec.format_version = "0.1";
  } else if (doc.is_object()) {
    frames = Member(doc, "frames");
    if (!frames || !frames->is_array())
      return InvalidArgument(what + ": frames: expected an array");
    const json* metadata = Member(doc, "metadata");
    if (metadata && !metadata->is_object())
      return InvalidArgument(what + ": metadata: expected an object");
    const json* version = metadata ? Member(*metadata, "formatVersion") : nullptr;
    if (version) {
      if (!version->is_number())
        return InvalidArgument(what + ": metadata.formatVersion: expected a number");
      const double v = version->get<double>();
      if (v == 0.1)
        rec.format_version = "0.1";
      else if (v == 1.0)
        rec.format_version = "1";
      else if (v == 2.0)
        rec.format_version = "2";
      else
        return Unsupported(what + ": metadata.formatVersion " + version->dump() +
                           " (this program reads 0.1, 1 and 2)");
    } else {
      rec.format_version = !frames->empty() && (*frames)[0].is_array() ? "2" : "1";
    }
    if (metadata) rec.frame_rate_hz = FrameRate(*metadata);
  } else {
    return InvalidArgument(what + ": expected {\"metadata\": ..., \"frames\": [...]}");
  }

  const bool packed = rec.format_version == "2";
  const std::size_t begin = packed ? 1 : 0;
  if (packed && (frames->empty() || !(*frames)[0].is_array()))
    return InvalidArgument(what + ": frames[0]: format 2 expects the key structure (an array)");
  if (frames->size() - begin > limits.max_frames)
    return InvalidArgument(what + ": " + std::to_string(frames->size() - begin) +
                           " frames, limit " + std::to_string(limits.max_frames));
  rec.frames.reserve(frames->size() - begin);
  for (std::size_t i = begin; i < frames->size(); ++i) {
    const std::string field = what + ": frames[" + std::to_string(i) + "]";
    StatusOr<LeapFrame> frame = Status(StatusCode::kInternal, "unset");
    json unpacked;
    if (packed) {
      HANDCAST_ASSIGN_OR_RETURN(unpacked, Unpack((*frames)[0], (*frames)[i], field, 0));
      frame = ParseLeapFrameJson(unpacked, field, limits);
    } else {
      frame = ParseLeapFrameJson((*frames)[i], field, limits);
    }
    if (!frame.ok()) return frame.status();
    if (!rec.frames.empty() && !(frame->timestamp_us > rec.frames.back().timestamp_us)) {
      ++rec.skipped_frames;
      continue;
    }
    rec.frames.push_back(std::move(frame).value());
    if (objects) objects->push_back(packed ? std::move(unpacked) : (*frames)[i]);
  }
  if (rec.frames.empty()) return InvalidArgument(what + ": the recording has no frames");
  const double t0 = rec.frames.front().timestamp_us;
  for (LeapFrame& f : rec.frames) f.t_s = (f.timestamp_us - t0) * 1e-6;
  return rec;
}

}  // namespace

StatusOr<LeapRecording> ParseLeapRecording(std::string_view bytes, const std::string& what,
                                           const LeapLoadLimits& limits) {
  return ParseRecording(bytes, what, limits, nullptr);
}

StatusOr<LeapFrameObjects> LoadLeapFrameObjects(const std::string& path,
                                                const LeapLoadLimits& limits) {
  HANDCAST_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(path, limits.max_file_bytes));
  LeapFrameObjects out;
  HANDCAST_ASSIGN_OR_RETURN(out.recording, ParseRecording(bytes, path, limits, &out.objects));
  return out;
}

StatusOr<LeapRecording> LoadLeapRecording(const std::string& path, const LeapLoadLimits& limits) {
  HANDCAST_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(path, limits.max_file_bytes));
  return ParseLeapRecording(bytes, path, limits);
}

}  // namespace handcast
