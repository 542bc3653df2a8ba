// Joint poses (WebXR / OpenXR hand tracking: per joint a position and an orientation in the
// publisher's reference space) to the canonical joint sample of a rig.
//
// Why angles, not local rotations: the pipeline, the recordings (handcast-log), the replay's
// interpolation and the limits all speak joint angles (joint_sample.h), so a joint-pose stream
// becomes the same kind of sample as every other source: it is clamped to the rig's limits,
// recorded and replayed like the others, and nothing downstream has a second input form.
//
// Method, per rig joint in evaluation order (parents first), in double precision:
//   posed_j = posed_parent * bind_local_j * delta_j          (forward_kinematics.h)
// so the observed orientation Q_j gives delta_j = (posed_parent * bind_local_j)^-1 * Q_j, with
// posed_parent the parent as already converted (after its clamping: a child compensates for a
// clamped parent as far as its own limits allow). delta_j is split into (flex, abd, twist) for
// delta = R(abd_axis, abd) * R(flex_axis, flex) * R(twist_axis, twist): an Euler decomposition in
// the frame of the rig's (perpendicular) axes; of its two solutions, the one inside the limits
// (then the one with the least abduction and twist). At flexion +-90 degrees abduction and twist
// turn about the same axis and only their sum is defined: twist takes it up to its limits.
// Angles outside the rig's limits are clamped (counted).
//
// Root: the wrist's pose places the hand: root_rotation = Q_wrist * bind_wrist^-1 and
// root_position = p_wrist - root_rotation * bind_position_wrist; the wrist's own angles stay 0.
// Positions of the other joints give the bones' directions (JointPoseChecks::
// bone_directions_from_positions): each observed orientation is first turned by the least
// rotation that puts its bone (the rig's, in the joint's frame) along the input's bone, from the
// joint's position to its child's; the rig keeps its bone lengths. The publisher's
// space is taken as the rig's model space (metres, right-handed, +Y up: WebXR's and glTF's
// convention); the rig's joint frames are WebXR's (bones along -Z, +Y out of the back of the
// hand), as the WebXR hand rigs of configs/rigs are.
//
// Rig joints are found by their WebXR role (rig/joint_roles.h). A rig without finger
// metacarpals (most production rigs) works as it is: a finger's proximal joint then sits under
// the wrist (or under joints with no role, kept at rest), its orientation is taken under the
// posed wrist and its bone turned onto the input's proximal bone, so the knuckle takes the
// metacarpal's share; the input's metacarpal poses are ignored, and the size and order checks
// measure that joint's bone to the wrist.
//
// Contacts (checks.close_contacts): after the angles above, for each finger (index .. pinky) whose
// tip is within kContactFar of the thumb's tip in the input, the contact's weight w (1 within
// kContactNear, 0 from kContactFar, a smoothstep between: no jump as a gap crosses them) sets the
// rig's wanted tip-to-tip vector: r = (1 - w) * (rig's finger tip - rig's thumb tip) + w *
// (input's finger tip - input's thumb tip). A few damped Gauss-Newton steps on the rig's tips
// (forward kinematics, analytic Jacobian) then move the flexion and abduction of the thumb's
// three joints and the touching fingers' proximal (little: a knuckle's direction is what the
// eye follows), intermediate and distal joints, minimising |tip-to-tip - r|^2 plus a small
// weighted |angles - the angles above|^2 (the least change that makes the contact), each step
// projected into the joints' limits. A joint angle already clamped above stays as it is; an
// angle the contact pushes onto a limit is a clamp (counted): the limit stopped the contact.
// Continuous in the input (fixed steps from the angles above), so a closing pinch closes
// smoothly. Cost: see tests/bench/bench_pose.cpp.
//
// Checks (errors name the field): index < 25 (the WebXR joint order, webxr_joints.h), no index
// twice, finite numbers, unit quaternions (|norm - 1| <= 1e-3; the orientation is then
// normalised), the wrist present. Joints the rig does not have are ignored; rig joints not in
// the sample keep their bind angles.
//
// Semantic checks (issue 15: a real headset's stream wrong in ways the wire cannot see), on the
// joints present, against the rig's own bind pose (so the same code serves both hands), in this
// order, each refusing the sample with what is wrong:
//   bound       every position within ±bound_m of the publisher's origin (per axis);
//   size        the hand's scale, the median over the bones of length / the rig's, in 0.5..2
//               (not metres, or not a hand);
//   order       each bone (a joint and its WebXR parent) within 1/2.5..2.5 times the rig's
//               bone times that scale (± 10 mm): joint indices reversed, shuffled or
//               renumbered (real hands differ from the rig by up to ~2x bone by bone);
//   handedness  the thumb's side of the palm: the sign of the volume spanned, from the wrist,
//               by the rigid points thumb-metacarpal, index and pinky metacarpals and knuckles
//               (positions only; a mirror flips it, no motion does) against the rig's;
//   frames      bones along each joint's -Z (within 40° more than the rig's own frames), and
//               the palm's normal from the positions against the wrist's and metacarpals' +Y
//               (out of the back of the hand): frames flipped so that +Y faces the palm.
#pragma once

#include <array>
#include <cstdint>
#include <glm/gtc/quaternion.hpp>
#include <glm/vec3.hpp>
#include <span>
#include <vector>

#include "core/status.h"
#include "pose/joint_sample.h"
#include "rig/rig.h"

namespace handcast {

inline constexpr int kWebXrJointCount = 25;
inline constexpr float kUnitQuaternionTolerance = 1e-3f;
inline constexpr double kContactNear = 0.010;  // m: input tip gap below which a contact is whole
inline constexpr double kContactFar = 0.030;   // m: input tip gap from which there is none

struct JointPoseInput {
  int index = 0;  // WebXR joint order: wrist 0 ... pinky-finger-tip 24
  glm::vec3 position_m{0.0f};
  glm::quat orientation{1.0f, 0.0f, 0.0f, 0.0f};
};

// (flex, abd, twist) in radians with JointDelta(axes, angles) == delta, chosen as above and
// clamped to `limits` (the number of clamped angles is added to *clamped). Needs perpendicular
// axes.
glm::vec3 AnglesFromDelta(const JointAxes& axes, const glm::dquat& delta,
                          const JointLimitsDeg& limits, int* clamped = nullptr);

struct JointPoseChecks {
  bool semantic = true;   // the semantic checks above (off: the wire checks only)
  float bound_m = 10.0f;  // positions beyond ±bound_m per axis are refused
  // Retarget by positions as well as orientations: each joint's bone is turned (the least
  // rotation) onto the direction from its position to its child's, keeping the orientation's
  // twist about the bone. Headsets' metacarpal frames point 14-21 degrees away from their own
  // bones; the positions are what the fingertips and contacts follow.
  bool bone_directions_from_positions = true;
  // Contacts survive (issue 15): when the input's thumb tip is near another fingertip, the rig's
  // thumb and that finger bend (within their limits) until their tips are as the input's are;
  // a rig whose bones are not the input's otherwise leaves a real pinch open (npm iwer's 2 mm
  // pinch: 15-17 mm on the WebXR rig). See "Contacts" above.
  bool close_contacts = true;
  // The other hand than the rig's, as its mirror image: every position mirrored across the
  // publisher's x = 0 plane (x -> -x) and every orientation R by S R S (S = diag(-1, 1, 1), as
  // npm iwer makes its right hand from its left), before the semantic checks; a left hand then
  // drives a right rig (and the other way round). The handedness check still applies, to the
  // mirrored hand: the rig's own side mirrored is refused.
  bool mirror = false;
};

class JointPoseConverter {
 public:
  // Needs a rig with the WebXR wrist and perpendicular axes.
  static StatusOr<JointPoseConverter> Create(const Rig& rig, const JointPoseChecks& checks = {});

  // One sample from the poses; `out` reuses its storage. t_s is left as it is.
  Status Convert(std::span<const JointPoseInput> joints, JointSample* out,
                 int* clamped = nullptr) const;

 private:
  JointPoseConverter() = default;
  // The contact step (above) on the converted angles; adds the clamps it makes to *clamped.
  void CloseContacts(std::span<const JointPoseInput> joints,
                     const std::array<int, kWebXrJointCount>& slot, JointSample* s,
                     int* clamped) const;
  Status CheckSemantics(std::span<const JointPoseInput> joints,
                        const std::array<int, kWebXrJointCount>& slot) const;
  const Rig* rig_ = nullptr;
  JointPoseChecks checks_;
  bool right_handed_ = true;     // the rig: thumb on the wrist's -X side
  bool semantic_ready_ = false;  // the rig has the joints the handedness and palm checks use
  // The rig's bind pose per WebXR joint (present_: the rig has it).
  std::array<bool, kWebXrJointCount> present_{};
  std::array<glm::dvec3, kWebXrJointCount> bind_position_{};
  std::array<glm::dquat, kWebXrJointCount> bind_rotation_{};
  std::array<double, kWebXrJointCount> bone_length_{};     // to bone_parent_; 0: none
  std::array<int, kWebXrJointCount> bone_parent_{};        // the nearest WebXR ancestor the rig has
  std::array<double, kWebXrJointCount> bone_angle_{};      // rig: -Z from the bone to the child
  std::array<glm::dvec3, kWebXrJointCount> bone_local_{};  // rig: unit bone to the child, local
  double chirality_ = 0.0;                                 // rig: signed, normalised volume
  std::array<glm::dvec3, kWebXrJointCount> palm_local_{};  // rig: palm normal in joint frames
  std::vector<int> rig_joint_of_webxr_;                    // -1: the rig has no such joint
  std::vector<int> webxr_of_rig_joint_;                    // -1: not a WebXR joint
  std::vector<glm::dquat> bind_local_rotation_;
  glm::dquat bind_wrist_rotation_{1.0, 0.0, 0.0, 0.0};
  glm::dvec3 bind_wrist_position_m_{0.0};
};

// The world poses of the rig's WebXR joints for a sample (forward kinematics): what a headset
// would report for the rig in that pose. For tests and publishers (handcast-send).
StatusOr<std::vector<JointPoseInput>> WebXrJointPosesOf(const Rig& rig, const JointSample& sample);

}  // namespace handcast
