// The 25 WebXR hand joints (WebXR Hand Input, "skeleton joints") and their parent chain:
// wrist -> <finger>-metacarpal -> -phalanx-proximal -> -phalanx-intermediate ->
// -phalanx-distal -> -tip; the thumb has no intermediate.
#pragma once

#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace handcast {

std::span<const std::string_view> WebXrJointNames();

// Name of the WebXR parent of `name` ("" for the wrist); nullopt-like "?" when `name` is not a
// WebXR joint.
std::string_view WebXrParentName(std::string_view name);
bool IsWebXrJointName(std::string_view name);

}  // namespace handcast
