// Leap Motion hands to canonical joint samples for a hand rig mapped onto the WebXR joints.
//
// Joint correspondence (../shared/data/leap-recordings/README.md): per finger k = index ... pinky,
// Leap carp -> k-metacarpal, mcp -> k-phalanx-proximal, pip -> k-phalanx-intermediate,
// dip -> k-phalanx-distal, btip/tip -> k-tip; thumb (Leap's thumb metacarpal has zero length):
// mcp -> thumb-metacarpal, pip -> thumb-phalanx-proximal, dip -> thumb-phalanx-distal,
// tip -> thumb-tip. The bone of a rig joint runs from it to its child; its Leap direction is the
// difference of the two corresponding Leap joint positions. Rig joints are found by their WebXR
// role (rig/joint_roles.h: a rig keeps its own names).
//
// Rigs without finger metacarpals (most production rigs): a finger whose metacarpal role no
// joint plays starts at its proximal phalanx, whose parent is the wrist (or whatever joint the
// rig has above it, kept at rest under the wrist); the proximal bone is then solved under that
// posed parent to point along Leap's proximal bone (mcp -> pip), so the knuckle takes the
// metacarpal's share of the motion (retargeting by bone directions: no local rotation is
// copied). The thumb's metacarpal is always needed (it is the thumb's first bone).
//
// Device -> rig (DeviceToRig, the default documented there): a rigid map from the Leap device frame
// (millimetres; +y up, +z toward the user) to the rig's model space (metres). The default keeps
// the axes (a WebXR/glTF scene is +y up and its viewer looks down -z, so the hand appears as its
// owner sees it over the device) and puts the device point (0, 200, 0) mm, the centre of Leap's
// interaction box, at the rig's origin.
//
// Handedness: the Leap hand of the rig's own side (RigHandedness) drives it. The other side's
// is refused with both hands named, unless `mirror` asks for its mirror image: the hand's
// positions, directions and bases mirrored across the device's x = 0 plane (the plane between
// a user's hands over the device) before anything else, so a left hand drives a right rig as the
// right hand mirroring it would.
//
// Root motion: the rotation maps the rig's bind wrist frame onto the Leap palm frame, using the
// WebXR joint convention for both (-Z toward the fingers = Leap `direction`, +Y out of the back
// of the hand = -`palmNormal`, X = Y x Z); the translation puts the rig's palm centre (the middle
// of the middle-finger metacarpal bone, OpenXR's palm joint; for a rig without that metacarpal,
// the point two thirds of the way from the wrist to the middle finger's proximal joint, where
// that point lies in the WebXR hand) at Leap's palmPosition. The wrist's own angles stay 0: root
// motion carries the whole hand.
//
// Fingers, parent before child: each bone's Leap direction is expressed in the joint's rest frame
// under its already posed parent, and (flex, abduction) are solved in closed form so that the
// joint's bone (the bind offset to its child) points along it (two rotations about perpendicular
// axes: Paden-Kahan subproblem 2, the branch that stays inside the limits with the least
// abduction). Twist, the roll about the bone: for a joint whose child is a hinge (abduction range
// of at most 20 degrees: PIP, DIP, the thumb's MCP), the roll that puts the child's Leap
// direction into the child's flexion plane, faded out as the finger straightens (then the plane is
// undefined); otherwise the roll of Leap's bone basis where the recording has bases (format 2),
// else 0. Angles are clamped to rig.limits (counted); children then compensate for a clamped
// parent as far as their own limits allow. A finger or bone that Leap does not give (no carp in
// formats 0.1 and 1: the metacarpals stay in the bind pose; a zero-length bone: it takes the
// direction to the next distinct joint) keeps its bind angles.
//
// Accuracy (tests/unit/source/leap_to_angles_test.cpp, WebXR hands of configs/rigs): the angle
// between each FK-posed bone and its Leap bone is median < 0.01 degree and p95 0.02 on every
// recording tried; the maximum is 0.03 degrees on finger-tap and most others, 3.6 on grab and
// 6.1 on three-claps' left hand, 12 where tracking confidence drops (confidence2, left hand).
// What the limits still clamp (tests/unit/source/leap_limits_test.cpp counts it) is mostly the
// twist of a hinge's parent (the roll that would put a slightly sideways child into its
// flexion plane): it moves no bone, the child's own abduction takes the rest.
#pragma once

#include <glm/gtc/quaternion.hpp>
#include <glm/vec3.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/status.h"
#include "pose/joint_sample.h"
#include "rig/rig.h"
#include "source/leap_recording.h"

namespace handcast {

// p_rig_m = rotation * (p_device_m - origin_mm / 1000); directions turn by `rotation` only.
struct DeviceToRig {
  glm::quat rotation{1.0f, 0.0f, 0.0f, 0.0f};  // rig_from_device
  glm::vec3 origin_mm{0.0f, 200.0f, 0.0f};     // the device point put at the rig's origin

  glm::vec3 Point(const glm::vec3& device_m) const;
  glm::vec3 Direction(const glm::vec3& device) const;
};

struct LeapConversionOptions {
  DeviceToRig device_to_rig;
  bool root_position = true;  // off: the rig stays at its bind position
  bool root_rotation = true;  // off: the wrist keeps its bind orientation
  // Which Leap hand drives the rig; default: the rig's own handedness (RigHandedness), or the
  // other one with `mirror`. The other hand than the rig's is refused, naming both, unless
  // `mirror` is set.
  std::optional<LeapHandType> hand;
  // The other side's hand drives the rig as its mirror image: its positions, directions and
  // bone bases mirrored across the device's x = 0 plane (x -> -x) before the conversion, which
  // makes a left hand a right one (Leap's left-handed bases become right-handed ones) and the
  // other way round. Mirroring the rig's own side is refused (it would make the wrong hand).
  bool mirror = false;
};

struct LeapConversionReport {
  int frames = 0;        // frames in the recording
  int converted = 0;     // frames that had the hand and became samples
  int without_hand = 0;  // frames without a hand of that type (no sample)
  int clamped = 0;       // angles clamped to the rig's limits, over all samples
};

// Right or left, from the bind pose: the thumb lies on the wrist's -X side (WebXR joint frame)
// for a right hand. Fails for a rig without the WebXR wrist and thumb joints.
StatusOr<LeapHandType> RigHandedness(const Rig& rig);

// Prepared once per rig and options (joint indices, bind bone directions, palm frame); Convert
// then reads it only.
class LeapToAngles {
 public:
  // Needs joints playing the WebXR wrist and the five fingers (thumb-metacarpal .. thumb-tip;
  // per finger phalanx-proximal .. tip, the metacarpal optional) and mutually perpendicular rig
  // axes.
  static StatusOr<LeapToAngles> Create(const Rig& rig, const LeapConversionOptions& options = {});

  // The Leap hand read (the other side than the rig's when mirroring).
  LeapHandType hand_type() const { return hand_type_; }
  const LeapConversionOptions& options() const { return options_; }

  // One hand (of hand_type(); another type is refused) to a sample of the rig with t_s = `t_s`.
  // Adds the angles it clamped to `*clamped` when given.
  StatusOr<JointSample> Convert(const LeapHand& hand, double t_s, int* clamped = nullptr) const;
  // The same into `out`, reusing its storage (no allocation once it has the joint count), for a
  // live source converting every frame. On error `out` is unspecified.
  Status ConvertInto(const LeapHand& hand, double t_s, JointSample* out,
                     int* clamped = nullptr) const;

  // The Leap direction of the bone of rig joint `joint` (rig frame, unit; mirrored as Convert
  // mirrors), or nullopt where Leap has none (not a finger joint, a tip, no carp, zero length).
  // For checks and tests.
  std::optional<glm::vec3> LeapBoneDirection(const LeapHand& hand, int joint) const;

 private:
  struct ChainJoint {
    int joint = -1;                         // rig joint index
    int child = -1;                         // the next joint of the chain (the bone's end)
    int from = 0, to = 0;                   // Leap joints (LeapJoint) of the bone
    int basis = 0;                          // Leap bone basis index
    glm::dvec3 bone_local{0.0, 0.0, -1.0};  // unit, bind offset to the child in the joint's frame
    bool child_is_hinge = false;
  };
  struct Chain {
    int leap_finger = 0;
    int parent = -1;                 // the first joint's parent (the wrist)
    std::vector<ChainJoint> joints;  // metacarpal (where the rig has it) first
  };

  LeapToAngles() = default;
  // LeapBoneDirection of a hand of the rig's side, as it is.
  std::optional<glm::vec3> BoneDirectionOf(const LeapHand& hand, int joint) const;

  int joint_count_ = 0;
  LeapHandType hand_type_ = LeapHandType::kRight;  // the Leap hand read
  bool mirror_ = false;                            // it is the other side's: mirrored
  LeapConversionOptions options_;
  std::vector<JointAxes> axes_;  // per joint, the rig's joint_axes (unit, perpendicular)
  std::vector<JointLimitsDeg> limits_;
  std::vector<glm::dquat> bind_local_rotation_;
  std::vector<glm::dquat> bind_world_rotation_;
  int wrist_ = -1;
  glm::dvec3 palm_centre_bind_m_{0.0};
  std::vector<Chain> chains_;
};

// Loads a Leap recording and converts the rig's hand in every frame that has it (t_s from the
// recording's first frame, so the left and right hands of one file stay in step). An error when
// no frame has that hand.
StatusOr<std::vector<JointSample>> ConvertLeapRecording(const std::string& path, const Rig& rig,
                                                        const LeapConversionOptions& options = {},
                                                        LeapConversionReport* report = nullptr);
// The same for a recording already loaded.
StatusOr<std::vector<JointSample>> ConvertLeapFrames(const LeapRecording& recording,
                                                     const LeapToAngles& converter,
                                                     LeapConversionReport* report = nullptr);

}  // namespace handcast
