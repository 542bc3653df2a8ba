// Anatomical frames per joint: the axes each joint's three angles turn about (Rig::joint_axes),
// derived from the rig's own bind pose so that +flex bends toward the palm, +abduction spreads
// the same way and twist turns about the bone on any rig, left or right, whatever its bone
// frames (issue 13).
//
// Rules, per joint j, in j's bind frame (all from the bind pose; right-hand rule, as JointAxes):
// - twist: the bone, from j to its child (the child on the way to the middle finger when j has
//   several, e.g. the wrist; else the mean of its children), pointing to the child. The WebXR
//   default (0,0,-1) is this for bones along local -Z.
// - abduction: out of the back of the hand, made perpendicular to the bone. The back of the hand
//   is the normal of the palm: (wrist -> middle proximal) x (pinky proximal -> index proximal),
//   negated for a left hand (the side from the joint names, else "left"/"right" in the file's
//   name, else right, said in a problem).
// - thumb (joints playing thumb-*): its own back, in the flexion plane of its bind chain
//   (metacarpal .. tip: the plane whose normal is n = sum of b_k x b_(k+1) over consecutive
//   bones), perpendicular to the bone (+-bone x n), signed to lean out of the back of the hand
//   (a rest thumb may curl either way: the WebXR hands' is slightly hyperextended); so +flex
//   turns the thumb in that plane toward the palm. Where the chain is straight (under 5 degrees
//   of bend) the hand's back, as for the fingers.
// - flex = abduction x twist (a right-handed (flex, abduction, twist); +flex turns the bone toward
//   the palm, -abduction).
// - snapped: when twist and abduction are each within 25 degrees of one of the joint frame's
//   +-X/+-Y/+-Z (rig frames are axis-aligned by convention; the palm estimate is not exact), they
//   are replaced by those axes, so the WebXR hands give exactly the WebXR axes.
// - a joint with no child (a tip) copies its parent's axes (the same directions, in its frame).
// - rigs without the joints the palm needs (wrist, index, middle and pinky proximal: e.g.
//   builtin:finger) get the rig-wide `Rig::axes` for every joint.
// A rig JSON's "axes" replaces all of this (every joint gets that triple) and "joint_axes"
// overrides single joints (rig/rig_config.cpp).
#pragma once

#include <glm/vec3.hpp>
#include <string>
#include <vector>

#include "core/status.h"
#include "rig/joint_roles.h"
#include "rig/rig.h"

namespace handcast {

struct DerivedJointFrames {
  std::vector<JointAxes> axes;  // one per joint
  std::vector<bool> snapped;    // per joint: on the joint frame's principal axes
  HandSide side = HandSide::kUnknown;
  std::vector<std::string> problems;
};

// The hand's side: from the joint names, else "left"/"right" in `asset_path`'s file name.
HandSide RigHandSide(const Skeleton& skeleton, const std::string& asset_path);

// The unit normal out of the back of the hand in the rig's space (from the wrist and the index,
// middle and pinky proximal joints; turned for a left hand). Fails naming what is missing, or
// when they lie on a line.
StatusOr<glm::dvec3> BackOfHand(const Skeleton& skeleton, HandSide side);

// The per-joint axes of the rules above. Fails (naming what is missing) when the rig has not the
// joints the palm needs or they lie on a line.
StatusOr<DerivedJointFrames> DeriveJointFrames(const Skeleton& skeleton, HandSide side);

// Fills `rig.joint_axes` for a loaded rig (skeleton finalised): derived where the rig has a
// palm, else `rig.axes` for every joint. Called by every loader.
void AssignDerivedJointAxes(Rig& rig, const std::string& asset_path);

}  // namespace handcast
