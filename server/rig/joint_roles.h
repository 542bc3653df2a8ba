// Joint roles: which WebXR hand joint (server/rig/webxr_joints.h) each joint of a rig plays.
//
// WebXR joint names stay the one vocabulary of samples, logs and the wire; a rig keeps its own
// joint names and gets a role per joint, found from the naming conventions hand rigs come with:
//
//   WebXR          index-finger-phalanx-proximal
//   Mixamo         mixamorig:RightHandIndex1 .. 4       (1 proximal, 4 the end: the tip)
//   Blender Rigify f_index.01.R, thumb.01.R, palm.01.R  (DEF-/ORG-/MCH- prefixes too)
//   Unity/Unreal   index_01_r, thumb_01_r, index_metacarpal_r, hand_r
//   Ultraleap      R_index_meta, R_index_a .. c, R_index_end, R_Wrist
//   Leap           Finger_10 .. Finger_13               (finger digit, then bone 0 metacarpal)
//   plain          Index1 .. Index3, Thumb1, Hand, Wrist
//
// A name gives a finger (thumb, index, middle, ring, pinky/little) and a segment: an explicit
// one (metacarpal/meta/palm, proximal, intermediate, distal, tip/end/nub) or an ordinal (a
// number or a letter). Ordinals are placed by the finger's chain in the hierarchy, from the
// wrist out: a thumb's three are metacarpal, proximal and distal; another finger's three are
// proximal, intermediate and distal (most rigs have no finger metacarpals); a fourth that is a
// leaf is the tip. The wrist is the joint above every finger (the nearest common ancestor of
// their first joints). Roles are unique: a role two joints claim goes to neither, and that is a
// problem reported. Joints with no role (forearm, twist helpers, props) are kept and deformed as
// they are, but no sample moves them.
#pragma once

#include <string>
#include <vector>

namespace handcast {

struct Skeleton;

enum class HandSide { kUnknown, kLeft, kRight };

struct JointRoles {
  std::vector<std::string> role;  // per joint: a WebXR joint name, or "" for none
  std::vector<std::string> how;   // per joint: how it was found ("WebXR name", "Mixamo name", ...)
  HandSide side = HandSide::kUnknown;  // from the names (L/R, left/right), when they say
  std::vector<std::string> problems;   // roles not found, conflicts, both sides in one rig
};

// The roles of a skeleton's joints from their names and hierarchy (parents must be set).
JointRoles FindJointRoles(const Skeleton& skeleton);

const char* HandSideName(HandSide side);

}  // namespace handcast
