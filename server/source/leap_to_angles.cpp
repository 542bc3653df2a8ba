#include "source/leap_to_angles.h"

#include <algorithm>
#include <cmath>
#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/mat3x3.hpp>
#include <limits>
#include <numbers>

#include "rig/joint_name_list.h"

namespace handcast {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDegToRad = kPi / 180.0;
constexpr double kMinBoneLengthM = 1e-4;
// A child whose abduction range is at most this is a hinge: its flexion plane is fixed in its
// parent, so the parent's twist has to put the finger's bend into that plane.
constexpr double kHingeAbductionSpanDeg = 20.0;
// Bend (degrees) between a bone and its child below which the finger's plane is taken as
// undefined, and the span over which the plane fit fades in above it.
constexpr double kPlaneFitStartDeg = 4.0;
constexpr double kPlaneFitRampDeg = 10.0;
constexpr int kSolveIterations = 4;
// Without a middle-finger metacarpal, the palm centre's place from the wrist to the middle
// finger's knuckle (the WebXR hand's middle of that metacarpal bone: 0.66 of the way).
constexpr double kPalmCentreFraction = 2.0 / 3.0;

glm::dvec3 D(const glm::vec3& v) { return glm::dvec3(v); }

double WrapAngle(double a) {
  a = std::remainder(a, 2.0 * kPi);
  return a;
}

// Signed angle about unit `axis` that turns `from` onto `to`, both projected onto the plane
// perpendicular to `axis`; 0 when either projection vanishes.
double SignedAngleAbout(const glm::dvec3& axis, const glm::dvec3& from, const glm::dvec3& to) {
  const glm::dvec3 f = from - glm::dot(from, axis) * axis;
  const glm::dvec3 t = to - glm::dot(to, axis) * axis;
  if (glm::dot(f, f) < 1e-18 || glm::dot(t, t) < 1e-18) return 0.0;
  return std::atan2(glm::dot(axis, glm::cross(f, t)), glm::dot(f, t));
}

// Solutions x of A cos x + B sin x = C (the nearest one when there is none exactly).
int SolveHarmonic(double a, double b, double c, double out[2]) {
  const double r = std::hypot(a, b);
  if (r < 1e-12) return 0;
  const double phi = std::atan2(b, a);
  const double spread = std::acos(std::clamp(c / r, -1.0, 1.0));
  out[0] = WrapAngle(phi + spread);
  out[1] = WrapAngle(phi - spread);
  return 2;
}

double Excess(double a, double lo, double hi) { return a < lo ? lo - a : (a > hi ? a - hi : 0.0); }

struct Axes {
  glm::dvec3 flex, abduction, twist;
};

glm::dquat Rot(const glm::dvec3& axis, double angle) { return glm::angleAxis(angle, axis); }

glm::dquat Delta(const Axes& axes, double flex, double abd, double twist) {
  return Rot(axes.abduction, abd) * Rot(axes.flex, flex) * Rot(axes.twist, twist);
}

struct Limits {
  double lo[3], hi[3];  // radians: flex, abduction, twist
};

// (flex, abd) with R(abd_axis, abd) * R(flex_axis, flex) * u = v for unit u, v (Paden-Kahan
// subproblem 2; the axes are perpendicular). Of the two branches, the one inside the limits
// with the least abduction; when v is out of reach, the closest direction.
void SolveSwing(const Axes& axes, const Limits& lim, const glm::dvec3& u, const glm::dvec3& v,
                double* flex, double* abd) {
  const glm::dvec3& af = axes.flex;
  const glm::dvec3& aa = axes.abduction;
  const glm::dvec3 u_perp = u - glm::dot(u, af) * af;
  // Rotation about aa keeps the component along aa: (R(af, flex) u) . aa must equal v . aa.
  const double a = glm::dot(u_perp, aa);
  const double b = glm::dot(glm::cross(af, u_perp), aa);
  const double c = glm::dot(v, aa) - glm::dot(u - u_perp, aa);
  double candidates[2];
  const int n = SolveHarmonic(a, b, c, candidates);
  if (n == 0) candidates[0] = 0.0;
  double best_cost = std::numeric_limits<double>::infinity();
  for (int i = 0; i < std::max(n, 1); ++i) {
    const double f = candidates[i];
    const glm::dvec3 w = Rot(af, f) * u;
    const double ab = SignedAngleAbout(aa, w, v);
    const double cost =
        Excess(f, lim.lo[0], lim.hi[0]) + Excess(ab, lim.lo[1], lim.hi[1]) + 0.01 * std::fabs(ab);
    if (cost < best_cost) {
      best_cost = cost;
      *flex = f;
      *abd = ab;
    }
  }
}

glm::dquat RotationOf(const glm::mat4& m) {
  glm::dmat3 r{glm::dvec3(m[0]), glm::dvec3(m[1]), glm::dvec3(m[2])};
  for (int c = 0; c < 3; ++c) r[c] = glm::normalize(r[c]);
  return glm::normalize(glm::quat_cast(r));
}

// An orthonormal right-handed frame from a matrix whose columns are nearly that.
glm::dmat3 Orthonormalize(const glm::dmat3& m) {
  const glm::dvec3 z = glm::normalize(m[2]);
  const glm::dvec3 y = glm::normalize(m[1] - glm::dot(m[1], z) * z);
  return glm::dmat3(glm::cross(y, z), y, z);
}

glm::vec3 MirroredX(const glm::vec3& v) { return {-v.x, v.y, v.z}; }

// The hand's mirror image across the device's x = 0 plane, as the other side's hand: positions
// and directions x -> -x, each basis column too (Leap's left-handed bases of a left hand become
// right-handed ones of a right hand, and back).
LeapHand MirroredHand(const LeapHand& h) {
  LeapHand m = h;
  m.type = h.type == LeapHandType::kRight ? LeapHandType::kLeft : LeapHandType::kRight;
  m.palm_position_m = MirroredX(h.palm_position_m);
  m.palm_normal = MirroredX(h.palm_normal);
  m.direction = MirroredX(h.direction);
  if (h.wrist_m) m.wrist_m = MirroredX(*h.wrist_m);
  for (LeapFinger& f : m.fingers) {
    for (glm::vec3& p : f.joints_m) p = MirroredX(p);
    for (glm::mat3& b : f.bases)
      for (int c = 0; c < 3; ++c) b[c] = MirroredX(b[c]);
  }
  return m;
}

const char* const kFingerNames[kLeapFingerCount] = {"thumb", "index-finger", "middle-finger",
                                                    "ring-finger", "pinky-finger"};

}  // namespace

glm::vec3 DeviceToRig::Point(const glm::vec3& device_m) const {
  return rotation * (device_m - origin_mm * 0.001f);
}

glm::vec3 DeviceToRig::Direction(const glm::vec3& device) const { return rotation * device; }

StatusOr<LeapHandType> RigHandedness(const Rig& rig) {
  const Skeleton& sk = rig.skeleton;
  const int wrist = sk.Find("wrist");
  const int thumb = sk.Find("thumb-phalanx-proximal");
  if (wrist < 0 || thumb < 0 || sk.bind_world.size() != sk.names.size())
    return InvalidArgument("rig '" + rig.name +
                           "': no WebXR wrist and thumb joints to tell its hand by");
  const glm::mat4& w = sk.bind_world[static_cast<std::size_t>(wrist)];
  const glm::vec3 offset =
      glm::vec3(sk.bind_world[static_cast<std::size_t>(thumb)][3]) - glm::vec3(w[3]);
  // The wrist's WebXR-convention x (-flex: toward the thumb on a left hand).
  const glm::vec3 x_axis =
      static_cast<std::size_t>(wrist) < rig.joint_axes.size()
          ? glm::mat3(w) * -rig.joint_axes[static_cast<std::size_t>(wrist)].flex
          : glm::vec3(w[0]);
  const float x = glm::dot(offset, glm::normalize(x_axis));
  return x < 0.0f ? LeapHandType::kRight : LeapHandType::kLeft;
}

StatusOr<LeapToAngles> LeapToAngles::Create(const Rig& rig, const LeapConversionOptions& options) {
  const Skeleton& sk = rig.skeleton;
  const int n = sk.joint_count();
  if (sk.bind_local_rotation.size() != static_cast<std::size_t>(n) ||
      sk.bind_world.size() != static_cast<std::size_t>(n))
    return InvalidArgument("rig '" + rig.name + "': skeleton not finalised");
  LeapToAngles c;
  c.joint_count_ = n;
  c.options_ = options;
  if (rig.joint_axes.size() != static_cast<std::size_t>(n))
    return InvalidArgument("rig '" + rig.name + "': no axes per joint");
  c.axes_ = rig.joint_axes;
  for (int j = 0; j < n; ++j) {
    const JointAxes& ax = rig.joint_axes[static_cast<std::size_t>(j)];
    const glm::dvec3 af = glm::normalize(D(ax.flex)), aa = glm::normalize(D(ax.abduction)),
                     at = glm::normalize(D(ax.twist));
    if (std::fabs(glm::dot(af, aa)) > 1e-3 || std::fabs(glm::dot(af, at)) > 1e-3 ||
        std::fabs(glm::dot(aa, at)) > 1e-3)
      return Unsupported("rig '" + rig.name + "': Leap conversion needs perpendicular flex, " +
                         "abduction and twist axes ('" + sk.names[static_cast<std::size_t>(j)] +
                         "' has not)");
  }
  c.limits_ = rig.limits;
  c.limits_.resize(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) {
    c.bind_local_rotation_.push_back(
        glm::normalize(glm::dquat(sk.bind_local_rotation[static_cast<std::size_t>(j)])));
    c.bind_world_rotation_.push_back(RotationOf(sk.bind_world[static_cast<std::size_t>(j)]));
  }
  HANDCAST_ASSIGN_OR_RETURN(const LeapHandType rig_hand, RigHandedness(rig));
  const LeapHandType other =
      rig_hand == LeapHandType::kRight ? LeapHandType::kLeft : LeapHandType::kRight;
  c.hand_type_ = options.hand ? *options.hand : (options.mirror ? other : rig_hand);
  c.mirror_ = c.hand_type_ != rig_hand;
  if (c.mirror_ && !options.mirror)
    return InvalidArgument(std::string("rig '") + rig.name + "' is a " +
                           LeapHandTypeName(rig_hand) + " hand and the " +
                           LeapHandTypeName(c.hand_type_) +
                           " Leap hand was chosen to drive it: refused (mirror mirrors the " +
                           LeapHandTypeName(c.hand_type_) + " hand onto it)");
  if (!c.mirror_ && options.mirror)
    return InvalidArgument(std::string("rig '") + rig.name + "': mirror asks for the other " +
                           "hand's mirror image, and the " + LeapHandTypeName(c.hand_type_) +
                           " Leap hand chosen is the rig's own side (mirrored it would be a " +
                           LeapHandTypeName(other) + " hand)");
  c.wrist_ = sk.Find("wrist");
  if (c.wrist_ < 0)
    return NotFound("rig '" + rig.name + "': no joint 'wrist' (a WebXR hand rig is needed)");
  auto position = [&](int j) { return glm::dvec3(sk.bind_world[static_cast<std::size_t>(j)][3]); };

  for (int f = 0; f < kLeapFingerCount; ++f) {
    const std::string finger = kFingerNames[f];
    // (rig joint suffix, Leap from, Leap to, Leap basis)
    struct Bone {
      const char* suffix;
      int from, to, basis;
    };
    std::vector<Bone> bones;
    if (f == 0) {
      bones = {{"metacarpal", kLeapMcp, kLeapPip, 1},
               {"phalanx-proximal", kLeapPip, kLeapDip, 2},
               {"phalanx-distal", kLeapDip, kLeapTip, 3}};
    } else {
      bones = {{"metacarpal", kLeapCarp, kLeapMcp, 0},
               {"phalanx-proximal", kLeapMcp, kLeapPip, 1},
               {"phalanx-intermediate", kLeapPip, kLeapDip, 2},
               {"phalanx-distal", kLeapDip, kLeapTip, 3}};
    }
    Chain chain;
    chain.leap_finger = f;
    chain.parent = -1;
    for (std::size_t b = 0; b < bones.size(); ++b) {
      const std::string name = finger + "-" + bones[b].suffix;
      const std::string child_name =
          b + 1 < bones.size() ? finger + "-" + bones[b + 1].suffix : finger + "-tip";
      ChainJoint cj;
      cj.joint = sk.Find(name);
      // A finger metacarpal the rig lacks (most production rigs have none): the chain starts at
      // the proximal phalanx, whose parent is whatever the rig has above it.
      if (cj.joint < 0 && f > 0 && b == 0) continue;
      cj.child = sk.Find(child_name);
      if (cj.joint < 0 || cj.child < 0)
        return NotFound("rig '" + rig.name + "': no joint plays '" +
                        (cj.joint < 0 ? name : child_name) +
                        "' (Leap frames need the WebXR roles wrist, thumb-metacarpal .. "
                        "thumb-tip and, per finger, phalanx-proximal .. tip; its joints: " +
                        JointNameList(sk) + ")");
      if (sk.parents[static_cast<std::size_t>(cj.child)] != cj.joint)
        return InvalidArgument("rig '" + rig.name + "': '" + child_name + "' is not a child of '" +
                               name + "'");
      if (!chain.joints.empty() &&
          sk.parents[static_cast<std::size_t>(cj.joint)] != chain.joints.back().joint)
        return InvalidArgument("rig '" + rig.name + "': '" + name + "' breaks the finger chain");
      const glm::dvec3 offset = D(sk.bind_local_translation_m[static_cast<std::size_t>(cj.child)]);
      if (glm::length(offset) < 1e-6)
        return InvalidArgument("rig '" + rig.name + "': '" + name + "' has a zero-length bone");
      cj.bone_local = glm::normalize(offset);
      cj.from = bones[b].from;
      cj.to = bones[b].to;
      cj.basis = bones[b].basis;
      if (b + 1 < bones.size()) {
        const JointLimitsDeg& cl = c.limits_[static_cast<std::size_t>(cj.child)];
        cj.child_is_hinge = cl.max.y - cl.min.y <= kHingeAbductionSpanDeg;
      }
      chain.joints.push_back(cj);
    }
    chain.parent = sk.parents[static_cast<std::size_t>(chain.joints[0].joint)];
    if (chain.parent < 0)
      return InvalidArgument("rig '" + rig.name + "': '" +
                             sk.names[static_cast<std::size_t>(chain.joints[0].joint)] + "' (the " +
                             finger + "'s first joint) has no parent (the wrist)");
    c.chains_.push_back(std::move(chain));
  }
  // The palm centre: the middle of the middle-finger metacarpal bone, or, without that joint,
  // two thirds of the way from the wrist to the middle finger's knuckle (where the WebXR hand
  // has it: 0.66).
  const int mid_meta = sk.Find("middle-finger-metacarpal"),
            mid_prox = sk.Find("middle-finger-phalanx-proximal");
  c.palm_centre_bind_m_ =
      mid_meta >= 0
          ? 0.5 * (position(mid_meta) + position(mid_prox))
          : position(c.wrist_) + kPalmCentreFraction * (position(mid_prox) - position(c.wrist_));
  return c;
}

std::optional<glm::vec3> LeapToAngles::LeapBoneDirection(const LeapHand& hand, int joint) const {
  // The hand read, mirrored onto the rig's side where the converter mirrors (ConvertInto passes
  // its mirrored copy: the rig's side).
  if (mirror_ && hand.type == hand_type_) return BoneDirectionOf(MirroredHand(hand), joint);
  return BoneDirectionOf(hand, joint);
}

std::optional<glm::vec3> LeapToAngles::BoneDirectionOf(const LeapHand& hand, int joint) const {
  for (const Chain& chain : chains_) {
    const LeapFinger& finger = hand.fingers[static_cast<std::size_t>(chain.leap_finger)];
    for (const ChainJoint& cj : chain.joints) {
      if (cj.joint != joint) continue;
      if (!finger.present || (cj.from == kLeapCarp && !finger.has_carp)) return std::nullopt;
      const glm::vec3 from = finger.joints_m[static_cast<std::size_t>(cj.from)];
      // A zero-length bone takes the direction to the next distinct joint.
      for (int to = cj.to; to < kLeapJointCount; ++to) {
        const glm::vec3 d = finger.joints_m[static_cast<std::size_t>(to)] - from;
        const float len = glm::length(d);
        if (len >= kMinBoneLengthM) return options_.device_to_rig.Direction(d / len);
      }
      return std::nullopt;
    }
  }
  return std::nullopt;
}

StatusOr<JointSample> LeapToAngles::Convert(const LeapHand& hand, double t_s, int* clamped) const {
  JointSample s;
  HANDCAST_RETURN_IF_ERROR(ConvertInto(hand, t_s, &s, clamped));
  return s;
}

Status LeapToAngles::ConvertInto(const LeapHand& given, double t_s, JointSample* out,
                                 int* clamped) const {
  if (given.type != hand_type_)
    return InvalidArgument(std::string("leap hand: a ") + LeapHandTypeName(given.type) +
                           " hand for a converter of " + LeapHandTypeName(hand_type_) + " hands" +
                           (mirror_ ? " (mirrored onto the rig)" : " (the rig's side)"));
  LeapHand mirrored;
  if (mirror_) mirrored = MirroredHand(given);
  const LeapHand& hand = mirror_ ? mirrored : given;
  JointSample& s = *out;
  s.angles_rad.assign(static_cast<std::size_t>(joint_count_), glm::vec3(0.0f));
  s.t_s = t_s;
  const DeviceToRig& d2r = options_.device_to_rig;
  auto axes_of = [&](int j) {
    const JointAxes& a = axes_[static_cast<std::size_t>(j)];
    return Axes{glm::normalize(D(a.flex)), glm::normalize(D(a.abduction)),
                glm::normalize(D(a.twist))};
  };

  // Root: the bind wrist frame onto the Leap palm frame (WebXR convention for both).
  glm::dquat root_rotation(1.0, 0.0, 0.0, 0.0);
  if (options_.root_rotation) {
    const glm::dvec3 z = -glm::normalize(D(d2r.Direction(hand.direction)));
    glm::dvec3 y = -D(d2r.Direction(hand.palm_normal));
    y = glm::normalize(y - glm::dot(y, z) * z);
    const glm::dmat3 palm(glm::cross(y, z), y, z);
    // The wrist's WebXR-convention frame (x = -flex, y = abduction, z = -twist) in its bind frame.
    const Axes w = axes_of(wrist_);
    const glm::dquat convention = glm::quat_cast(glm::dmat3(-w.flex, w.abduction, -w.twist));
    root_rotation = glm::normalize(
        glm::quat_cast(palm) *
        glm::conjugate(bind_world_rotation_[static_cast<std::size_t>(wrist_)] * convention));
  }
  glm::dvec3 root_position(0.0);
  if (options_.root_position)
    root_position = D(d2r.Point(hand.palm_position_m)) - root_rotation * palm_centre_bind_m_;
  s.root_position_m = glm::vec3(root_position);
  s.root_rotation = glm::normalize(glm::quat(root_rotation));

  for (const Chain& chain : chains_) {
    const LeapFinger& finger = hand.fingers[static_cast<std::size_t>(chain.leap_finger)];
    if (!finger.present) continue;
    // The chain's parent (the wrist) and its ancestors are at rest: posed rotation root * bind.
    glm::dquat parent_posed =
        root_rotation * bind_world_rotation_[static_cast<std::size_t>(chain.parent)];
    for (std::size_t b = 0; b < chain.joints.size(); ++b) {
      const ChainJoint& cj = chain.joints[b];
      const auto ju = static_cast<std::size_t>(cj.joint);
      const Axes axes = axes_of(cj.joint);
      const glm::dquat rest = parent_posed * bind_local_rotation_[ju];
      const std::optional<glm::vec3> target = BoneDirectionOf(hand, cj.joint);
      if (!target) {
        parent_posed = rest;
        continue;
      }
      const JointLimitsDeg& ld = limits_[ju];
      Limits lim;
      for (int k = 0; k < 3; ++k) {
        lim.lo[k] = ld.min[k] * kDegToRad;
        lim.hi[k] = ld.max[k] * kDegToRad;
      }
      const glm::dvec3 v = glm::conjugate(rest) * D(*target);
      std::optional<glm::vec3> child_target;
      if (cj.child_is_hinge) child_target = BoneDirectionOf(hand, chain.joints[b + 1].joint);
      double plane_weight = 0.0;
      if (child_target) {
        const double bend =
            std::acos(std::clamp(glm::dot(D(*target), D(*child_target)), -1.0, 1.0)) / kDegToRad;
        plane_weight = std::clamp((bend - kPlaneFitStartDeg) / kPlaneFitRampDeg, 0.0, 1.0);
      }
      glm::dvec3 leap_dorsal(0.0);
      if (finger.has_bases) {
        glm::dmat3 basis(D(d2r.Direction(finger.bases[static_cast<std::size_t>(cj.basis)][0])),
                         D(d2r.Direction(finger.bases[static_cast<std::size_t>(cj.basis)][1])),
                         D(d2r.Direction(finger.bases[static_cast<std::size_t>(cj.basis)][2])));
        if (hand.type == LeapHandType::kLeft)
          basis[0] = -basis[0];  // Leap's left bases are left-handed
        leap_dorsal = Orthonormalize(basis)[1];
      }

      double flex = 0.0, abd = 0.0, twist = 0.0;
      bool twist_clamped = false;
      for (int it = 0; it < kSolveIterations; ++it) {
        SolveSwing(axes, lim, Rot(axes.twist, twist) * cj.bone_local, v, &flex, &abd);
        const glm::dquat swing = rest * Rot(axes.abduction, abd) * Rot(axes.flex, flex);
        double twist_ref = 0.0;
        if (finger.has_bases) {
          // The roll that turns the joint's abduction axis (back of the finger) onto Leap's
          // yBasis.
          twist_ref =
              SignedAngleAbout(axes.twist, axes.abduction, glm::conjugate(swing) * leap_dorsal);
        }
        double next = twist_ref;
        if (plane_weight > 0.0) {
          // Roll that puts the child's Leap direction into the child's flexion plane:
          // g . R(twist_axis, psi) m = bone_child . flex_axis, with m the child's flex axis here.
          const ChainJoint& child = chain.joints[b + 1];
          const glm::dvec3 g = glm::conjugate(swing) * D(*child_target);
          const Axes child_axes = axes_of(child.joint);
          const glm::dvec3 m =
              bind_local_rotation_[static_cast<std::size_t>(child.joint)] * child_axes.flex;
          const glm::dvec3 m_par = glm::dot(m, axes.twist) * axes.twist;
          const glm::dvec3 m_perp = m - m_par;
          double roots[2];
          const int nr = SolveHarmonic(
              glm::dot(g, m_perp), glm::dot(g, glm::cross(axes.twist, m_perp)),
              glm::dot(child.bone_local, child_axes.flex) - glm::dot(g, m_par), roots);
          if (nr == 2) {
            const double d0 = WrapAngle(roots[0] - twist_ref), d1 = WrapAngle(roots[1] - twist_ref);
            const double fit = std::fabs(d0) <= std::fabs(d1) ? d0 : d1;
            next = twist_ref + plane_weight * fit;
          }
        }
        next = WrapAngle(next);
        twist = std::clamp(next, lim.lo[2], lim.hi[2]);
        twist_clamped = twist != next;
      }
      // Final swing for the (clamped) twist, then clamp all three as the sample stores them.
      SolveSwing(axes, lim, Rot(axes.twist, twist) * cj.bone_local, v, &flex, &abd);
      glm::vec3& angles = s.angles_rad[ju];
      angles.x = ClampAngleToLimit(flex, ld.min.x, ld.max.x, clamped);
      angles.y = ClampAngleToLimit(abd, ld.min.y, ld.max.y, clamped);
      angles.z =
          ClampAngleToLimit(twist, ld.min.z, ld.max.z, nullptr);  // clamped in the loop above
      if (twist_clamped && clamped) ++*clamped;
      parent_posed = rest * Delta(axes, angles.x, angles.y, angles.z);
    }
  }
  return Status::Ok();
}

StatusOr<std::vector<JointSample>> ConvertLeapFrames(const LeapRecording& recording,
                                                     const LeapToAngles& converter,
                                                     LeapConversionReport* report) {
  LeapConversionReport r;
  r.frames = static_cast<int>(recording.frames.size());
  std::vector<JointSample> samples;
  samples.reserve(recording.frames.size());
  int other_hand = 0;
  for (const LeapFrame& frame : recording.frames) {
    const LeapHand* hand = frame.FindHand(converter.hand_type());
    if (!hand) {
      ++r.without_hand;
      if (!frame.hands.empty()) ++other_hand;
      continue;
    }
    HANDCAST_ASSIGN_OR_RETURN(JointSample s, converter.Convert(*hand, frame.t_s, &r.clamped));
    samples.push_back(std::move(s));
    ++r.converted;
  }
  if (report) *report = r;
  if (samples.empty()) {
    return NotFound(std::string("no ") + LeapHandTypeName(converter.hand_type()) +
                    " hand in any of the " + std::to_string(r.frames) + " frames (" +
                    std::to_string(other_hand) + " frames have only other hands)");
  }
  return samples;
}

StatusOr<std::vector<JointSample>> ConvertLeapRecording(const std::string& path, const Rig& rig,
                                                        const LeapConversionOptions& options,
                                                        LeapConversionReport* report) {
  HANDCAST_ASSIGN_OR_RETURN(LeapToAngles converter, LeapToAngles::Create(rig, options));
  HANDCAST_ASSIGN_OR_RETURN(LeapRecording recording, LoadLeapRecording(path));
  auto samples = ConvertLeapFrames(recording, converter, report);
  if (!samples.ok()) return samples.status().WithContext(path);
  return samples;
}

}  // namespace handcast
