#include "rig/webxr_joints.h"

#include <array>

namespace handcast {
namespace {

constexpr std::array<std::string_view, 25> kNames = {
    "wrist",
    "thumb-metacarpal",
    "thumb-phalanx-proximal",
    "thumb-phalanx-distal",
    "thumb-tip",
    "index-finger-metacarpal",
    "index-finger-phalanx-proximal",
    "index-finger-phalanx-intermediate",
    "index-finger-phalanx-distal",
    "index-finger-tip",
    "middle-finger-metacarpal",
    "middle-finger-phalanx-proximal",
    "middle-finger-phalanx-intermediate",
    "middle-finger-phalanx-distal",
    "middle-finger-tip",
    "ring-finger-metacarpal",
    "ring-finger-phalanx-proximal",
    "ring-finger-phalanx-intermediate",
    "ring-finger-phalanx-distal",
    "ring-finger-tip",
    "pinky-finger-metacarpal",
    "pinky-finger-phalanx-proximal",
    "pinky-finger-phalanx-intermediate",
    "pinky-finger-phalanx-distal",
    "pinky-finger-tip",
};
// Parent of kNames[i], as an index into kNames (-1 for the wrist). Each finger is a chain whose
// first joint hangs from the wrist.
constexpr std::array<int, 25> kParents = {-1, 0,  1, 2,  3,  0,  5,  6, 7,  8,  0,  10, 11,
                                          12, 13, 0, 15, 16, 17, 18, 0, 20, 21, 22, 23};

}  // namespace

std::span<const std::string_view> WebXrJointNames() { return kNames; }

bool IsWebXrJointName(std::string_view name) {
  for (auto n : kNames)
    if (n == name) return true;
  return false;
}

std::string_view WebXrParentName(std::string_view name) {
  for (std::size_t i = 0; i < kNames.size(); ++i)
    if (kNames[i] == name)
      return kParents[i] < 0 ? std::string_view() : kNames[static_cast<std::size_t>(kParents[i])];
  return "?";
}

}  // namespace handcast
