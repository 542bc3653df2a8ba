// Leap Motion recordings saved by LeapJS Playback (.json.lz), and single Leap WebSocket v6 frames.
//
// A recording file is LZString.compressToBase64(JSON.stringify({metadata, frames})) (or that JSON
// itself, uncompressed). metadata.formatVersion says how `frames` is laid out:
//   0.1 and 1: an array of v6 frame objects, as the Leap service sent them on /v6.json:
//              {"id", "timestamp" (µs), "hands": [{"id", "type", "palmPosition", "palmNormal",
//              "direction", ...}], "pointables": [{"handId", "type", "mcpPosition", ...}]}
//   2 (packed): frames[0] is the key structure, e.g. ["id", "timestamp", {"hands": [["id", ...]]},
//              {"pointables": [[...]]}, {"interactionBox": ["center", "size"]}], and every later
//              entry is an array of values in that order ({"k": [[keys]]}: an array of objects
//              with those keys; {"k": [keys]}: one object). Adds carpPosition, btipPosition,
//              per-finger `bases` (four 3x3 bone bases) and, in later files, wrist/elbow.
//
// What is kept, per frame and hand: palm position, normal and direction; per finger (Leap type 0
// thumb ... 4 pinky) the joint positions carp, mcp, pip, dip, tip (btip when present) and the bone
// bases when present. Units: metres (the file's millimetres x 0.001). Frame: the Leap device frame
// as recorded (right-handed, +y up from the device, +z toward the user); no transform is applied
// here (leap_to_angles.h maps device to rig).
//
// Finger type: the pointable's "type" when present; otherwise (pinch-57fps has none) from the id,
// which Leap v2 makes handId * 10 + type; otherwise the pointable's order within its hand.
// Tools (tool: true) are skipped. Frames whose timestamp is not after the previous kept frame's are
// skipped and counted (`skipped_frames`). Safe for untrusted input: sizes are bounded
// (LeapLoadLimits), every field is type- and range-checked, errors name the field
// ("grab.json.lz: frames[12].hands[0].palmNormal: expected [x, y, z] of finite numbers").
#pragma once

#include <array>
#include <cstdint>
#include <glm/mat3x3.hpp>
#include <glm/vec3.hpp>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace handcast {

enum class LeapHandType { kLeft, kRight };
const char* LeapHandTypeName(LeapHandType type);  // "left" / "right"

inline constexpr int kLeapFingerCount = 5;  // thumb, index, middle, ring, pinky
inline constexpr int kLeapJointCount = 5;   // carp, mcp, pip, dip, tip
inline constexpr int kLeapBoneCount = 4;    // metacarpal, proximal, intermediate, distal
enum LeapJoint { kLeapCarp = 0, kLeapMcp = 1, kLeapPip = 2, kLeapDip = 3, kLeapTip = 4 };

struct LeapFinger {
  bool present = false;
  std::int64_t id = -1;
  // Device frame, metres. joints_m[kLeapCarp] is meaningful only when has_carp (formats 0.1 and 1
  // have no carpPosition); for the thumb Leap gives carp == mcp (zero-length metacarpal).
  std::array<glm::vec3, kLeapJointCount> joints_m{};
  bool has_carp = false;
  // Bone bases in the device frame, one per bone (metacarpal ... distal): columns are Leap's
  // xBasis, yBasis, zBasis. zBasis = -bone direction, yBasis out of the back of the finger, xBasis
  // to the hand's right for a right hand and to its left for a left hand (left-handed basis).
  std::array<glm::mat3, kLeapBoneCount> bases{};
  bool has_bases = false;
};

struct LeapHand {
  std::int64_t id = -1;
  LeapHandType type = LeapHandType::kRight;
  glm::vec3 palm_position_m{0.0f};
  glm::vec3 palm_normal{0.0f, -1.0f, 0.0f};  // unit, out of the palm
  glm::vec3 direction{0.0f, 0.0f, -1.0f};    // unit, from the palm toward the fingers
  std::optional<glm::vec3> wrist_m;          // format 2 files of service 2.1 and later
  float confidence = 1.0f;
  std::array<LeapFinger, kLeapFingerCount> fingers;
};

struct LeapFrame {
  std::int64_t id = 0;
  double timestamp_us = 0.0;  // the tracker's clock
  double t_s = 0.0;           // seconds since the recording's first frame
  std::vector<LeapHand> hands;

  // The first hand of that type, or nullptr.
  const LeapHand* FindHand(LeapHandType type) const;
};

struct LeapRecording {
  std::string format_version;  // "0.1", "1" or "2"
  double frame_rate_hz = 0.0;  // metadata.frameRate, 0 when absent
  std::vector<LeapFrame> frames;
  int skipped_frames = 0;  // timestamps not after the previous frame's
};

struct LeapLoadLimits {
  std::uint64_t max_file_bytes = std::uint64_t{64} << 20;
  std::size_t max_json_units = std::size_t{256} << 20;  // decompressed size, UTF-16 units
  std::size_t max_frames = 1'000'000;
  std::size_t max_hands_per_frame = 16;
  std::size_t max_pointables_per_frame = 128;
};

// Reads a .json.lz (or plain .json) recording. Errors name the file and the field.
StatusOr<LeapRecording> LoadLeapRecording(const std::string& path,
                                          const LeapLoadLimits& limits = {});
// The same from the file's bytes; `what` names them in messages. Plain JSON is recognised by its
// first non-blank character '{' or '['; anything else is taken as lz-string base64.
StatusOr<LeapRecording> ParseLeapRecording(std::string_view bytes, const std::string& what,
                                           const LeapLoadLimits& limits = {});
// A recording and its kept frames as Leap WebSocket v6 frame objects (format 2 unpacked into the
// objects its key structure describes; 0.1 and 1 as they are): objects[i] is the frame the
// service sent for recording.frames[i]. For a publisher that sends a recording's frames as the
// Leap service would (handcast-send --format leap).
struct LeapFrameObjects {
  LeapRecording recording;
  std::vector<nlohmann::json> objects;
};
StatusOr<LeapFrameObjects> LoadLeapFrameObjects(const std::string& path,
                                                const LeapLoadLimits& limits = {});

// One unpacked v6 frame object (a format 0.1/1 entry, or a frame the Leap service sends).
// t_s is left 0. `what` prefixes field names in messages ("frames[3]").
StatusOr<LeapFrame> ParseLeapFrameJson(const nlohmann::json& frame, const std::string& what,
                                       const LeapLoadLimits& limits = {});

}  // namespace handcast
