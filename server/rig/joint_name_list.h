// A skeleton's joint names for messages (the unknown-joint errors of rig JSON limits and of
// samples list the rig's own joints).
#pragma once

#include <string>

#include "rig/skeleton.h"

namespace handcast {

// In joint order: "'wrist', 'thumb-metacarpal', ..."; a joint with a WebXR role other than its
// name is followed by it: "'mixamorig:RightHandIndex1' (index-finger-phalanx-proximal)".
std::string JointNameList(const Skeleton& skeleton);

}  // namespace handcast
