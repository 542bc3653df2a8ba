// Rig import: the rig JSON (configs/rigs/README.md) that makes a loaded asset (glTF/GLB, COLLADA,
// FBX) usable by the server with no hand-editing, and what was found on the way.
//
// Rules:
// - The asset path is written relative to the rig JSON's folder; nothing else about the asset
//   is copied (mesh, skeleton and weights stay in it). Joint roles are not written: the loader
//   finds them again from the names and hierarchy (rig/joint_roles.h), and the rig JSON has no
//   joint map; a rig whose roles cannot be found is reported, not patched.
// - Axes come from the rig's own bone frames, not from a convention: twist along the bone (the
//   mean, over the finger joints of index to pinky, of each joint's direction to its child in
//   its own frame), abduction out of the back of the hand (the palm's normal from the wrist and
//   the fingers' first joints, by the hand's side, in each joint's frame, made perpendicular to
//   the bone), flexion = abduction x twist (so +flex bends toward the palm). Each is snapped to
//   the joint frame's nearest ±X/±Y/±Z when within 25° of it (rig frames are axis-aligned by
//   convention, the palm estimate is not exact). "axes" is written only when every finger bone
//   runs within 15° of that common twist axis; else the rig JSON has no "axes" and each joint
//   gets its own, derived at load (rig/joint_frames.h), and that is no problem.
// - Limits: the WebXR rigs' joint limits (configs/rigs/webxr-right.json), by role, one entry per
//   joint under its own name (the limits keys match names, not roles).
// - Weights: "artist" when the asset has skin weights, else "heat". Subdivision level 2 and the
//   default heat options, as the WebXR rigs have. No wrinkle curves: they are placed in Blender
//   from the rig's own frames (clients/blender/place_wrinkle_curves.py, run by
//   scripts/import-rig.sh, which names them with handcast-rig import --wrinkle-curves).
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"
#include "rig/joint_roles.h"
#include "rig/rig.h"

namespace handcast {

// The WebXR rigs' limits for a joint playing `role` (a WebXR joint name); nullopt for the tips
// and for no role.
std::optional<JointLimitsDeg> DefaultLimitsForRole(std::string_view role);

struct DerivedAxes {
  JointAxes axes;
  bool snapped = false;           // all three on the joint frames' principal axes
  double max_bone_off_deg = 0.0;  // the largest angle of a finger bone from `axes.twist`
  bool one_triple = true;         // every finger bone within 15° of `axes.twist`
  std::string bones_off;          // else those that are not, with their angles
  int joints_used = 0;            // finger joints the axes were derived from
  std::vector<std::string> problems;
};

// Axes from the skeleton's bind frames (rules above). `side`: the hand's side (kUnknown: taken as
// right, said in a problem). Fails when the rig has no index..pinky joints with children.
StatusOr<DerivedAxes> DeriveJointAxes(const Skeleton& skeleton, HandSide side);

struct RigImport {
  nlohmann::ordered_json doc;  // the rig JSON, keys in the order of configs/rigs/README.md
  DerivedAxes axes;
  JointRoles roles;
  HandSide side = HandSide::kUnknown;
  int joints_mapped = 0;
  double hand_length_m = 0.0;  // wrist to the middle fingertip (else the mesh's longest side)
  std::vector<std::string> problems;  // roles and axes
};

// `asset_in_json`: the asset's path as the rig JSON names it (relative to the JSON's folder);
// `asset_path`: where it is now (for the side, when the names do not say: "left"/"right" in the
// file's name).
StatusOr<RigImport> MakeRigImport(const Rig& rig, const std::string& asset_in_json,
                                  const std::string& asset_path);

}  // namespace handcast
