#include "pose/joint_poses.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <glm/geometric.hpp>
#include <glm/mat3x3.hpp>
#include <numbers>
#include <string>

#include "pose/forward_kinematics.h"
#include "rig/webxr_joints.h"

namespace handcast {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDegToRad = kPi / 180.0;
constexpr double kBoneFactor = 2.5;  // a bone against the rig's times the hand's scale

double Wrap(double a) { return std::remainder(a, 2.0 * kPi); }

double Excess(double a, double lo, double hi) { return a < lo ? lo - a : (a > hi ? a - hi : 0.0); }

glm::dquat RotationOf(const glm::mat4& m) {
  glm::dmat3 r{glm::dvec3(m[0]), glm::dvec3(m[1]), glm::dvec3(m[2])};
  for (int c = 0; c < 3; ++c) r[c] = glm::normalize(r[c]);
  return glm::normalize(glm::quat_cast(r));
}

bool Finite(const glm::vec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

// The WebXR hierarchy by index: parent (-1 for the wrist) and the child the joint's bone runs to
// (-1 for the wrist, whose children fan out, and the tips).
int WebXrParent(int i) {
  if (i == 0) return -1;
  if (i == 1 || i == 5 || i == 10 || i == 15 || i == 20) return 0;
  return i - 1;
}
int WebXrChild(int i) {
  if (i == 0 || i == 4 || i == 9 || i == 14 || i == 19 || i == 24) return -1;
  return i + 1;
}
std::string JointName(int i) { return std::string(WebXrJointNames()[static_cast<std::size_t>(i)]); }

// Points that stay rigid with the wrist in any hand pose (the metacarpals' bases, and nearly the
// knuckles): their signed volume tells a hand from its mirror image.
constexpr int kChiralityPoints[4] = {0, 6, 21, 1};  // wrist, index and pinky knuckles, thumb base
// The palm's normal from positions: (index knuckle - wrist) x (pinky knuckle - wrist).
constexpr int kPalmJoints[5] = {0, 5, 10, 15, 20};  // frames that turn little with the palm

template <typename P>
double SignedVolume(const P& p) {
  const glm::dvec3 o = p(kChiralityPoints[0]);
  const glm::dvec3 a = p(kChiralityPoints[1]) - o, b = p(kChiralityPoints[2]) - o,
                   c = p(kChiralityPoints[3]) - o;
  const double scale = glm::length(a) * glm::length(b) * glm::length(c);
  return scale > 0.0 ? glm::dot(glm::cross(a, b), c) / scale : 0.0;
}
template <typename P>
glm::dvec3 PalmNormal(const P& p) {
  const glm::dvec3 n = glm::cross(p(6) - p(0), p(21) - p(0));
  const double l = glm::length(n);
  return l > 0.0 ? n / l : glm::dvec3(0.0);
}

std::string Mm(double m) {
  return std::to_string(static_cast<int>(std::lround(m * 1000.0))) + " mm";
}
std::string Deg(double rad) {
  return std::to_string(static_cast<int>(std::lround(rad * 180.0 / kPi))) + " degrees";
}

}  // namespace

glm::vec3 AnglesFromDelta(const JointAxes& axes, const glm::dquat& delta,
                          const JointLimitsDeg& limits, int* clamped) {
  // The frame whose x, y, z are the abduction, flex and twist axes (twist negated when that
  // frame would be left-handed): there delta = Rx(abd) Ry(flex) Rz(twist * sign).
  const glm::dvec3 a = glm::normalize(glm::dvec3(axes.abduction));
  const glm::dvec3 f = glm::normalize(glm::dvec3(axes.flex));
  glm::dvec3 t = glm::normalize(glm::dvec3(axes.twist));
  double twist_sign = 1.0;
  if (glm::dot(glm::cross(a, f), t) < 0.0) {
    t = -t;
    twist_sign = -1.0;
  }
  const glm::dmat3 m(a, f, t);
  const glm::dmat3 r = glm::transpose(m) * glm::mat3_cast(glm::normalize(delta)) * m;
  // glm is column-major: r[col][row]. Rx(α) Ry(β) Rz(γ) has row 0 = (cβcγ, -cβsγ, sβ),
  // column 2 = (sβ, -sαcβ, cαcβ).
  const double r02 = std::clamp(r[2][0], -1.0, 1.0);
  double alpha, beta, gamma;
  const double cb = std::hypot(r[0][0], r[1][0]);
  beta = std::atan2(r02, cb);
  // Below cb = 1e-5 (flexion within 0.0006 degrees of +-90) alpha and gamma alone are float
  // noise (of the order of 1e-7 / cb), and treating the pose as locked moves it by at most
  // abduction * cb: 1e-5 of a radian.
  if (cb > 1e-5) {
    alpha = std::atan2(-r[2][1], r[2][2]);
    gamma = std::atan2(-r[1][0], r[0][0]);
  } else {
    // Gimbal lock: at β = +90° row 1 is (sin(α+γ), cos(α+γ), 0); at -90°, (sin(γ-α), cos(γ-α), 0).
    // Only φ is defined: twist takes it up to its limits, abduction the rest.
    const double phi = std::atan2(r[0][1], r[1][1]);
    const double tlo = (twist_sign > 0 ? limits.min.z : -limits.max.z) * kDegToRad;
    const double thi = (twist_sign > 0 ? limits.max.z : -limits.min.z) * kDegToRad;
    gamma = std::clamp(phi, std::min(tlo, thi), std::max(tlo, thi));
    alpha = beta > 0 ? phi - gamma : gamma - phi;
  }
  struct Candidate {
    double abd, flex, twist;
  };
  const Candidate cands[2] = {{alpha, beta, gamma},
                              {Wrap(alpha + kPi), Wrap(kPi - beta), Wrap(gamma + kPi)}};
  const double lo[3] = {limits.min.x * kDegToRad, limits.min.y * kDegToRad,
                        limits.min.z * kDegToRad};
  const double hi[3] = {limits.max.x * kDegToRad, limits.max.y * kDegToRad,
                        limits.max.z * kDegToRad};
  Candidate best = cands[0];
  double best_cost = 1e300;
  for (const Candidate& c : cands) {
    const double tw = c.twist * twist_sign;
    const double cost =
        (Excess(c.flex, lo[0], hi[0]) + Excess(c.abd, lo[1], hi[1]) + Excess(tw, lo[2], hi[2])) *
            1e3 +
        std::fabs(c.abd) + std::fabs(tw);
    if (cost < best_cost) {
      best_cost = cost;
      best = c;
    }
  }
  return {ClampAngleToLimit(best.flex, limits.min.x, limits.max.x, clamped),
          ClampAngleToLimit(best.abd, limits.min.y, limits.max.y, clamped),
          ClampAngleToLimit(best.twist * twist_sign, limits.min.z, limits.max.z, clamped)};
}

StatusOr<JointPoseConverter> JointPoseConverter::Create(const Rig& rig,
                                                        const JointPoseChecks& checks) {
  const Skeleton& sk = rig.skeleton;
  const int n = sk.joint_count();
  if (sk.eval_order.size() != static_cast<std::size_t>(n) ||
      sk.bind_local_rotation.size() != static_cast<std::size_t>(n))
    return InvalidArgument("rig '" + rig.name + "': skeleton not finalised");
  if (rig.joint_axes.size() != static_cast<std::size_t>(n))
    return InvalidArgument("rig '" + rig.name + "': no axes per joint");
  for (int j = 0; j < n; ++j) {
    const JointAxes& ax = rig.joint_axes[static_cast<std::size_t>(j)];
    const glm::vec3 a = glm::normalize(ax.abduction), f = glm::normalize(ax.flex),
                    t = glm::normalize(ax.twist);
    if (std::fabs(glm::dot(a, f)) > 1e-3f || std::fabs(glm::dot(a, t)) > 1e-3f ||
        std::fabs(glm::dot(f, t)) > 1e-3f)
      return Unsupported("rig '" + rig.name + "': joint poses need perpendicular flex, " +
                         "abduction and twist axes ('" + sk.names[static_cast<std::size_t>(j)] +
                         "' has not)");
  }
  JointPoseConverter c;
  c.rig_ = &rig;
  const auto names = WebXrJointNames();
  c.rig_joint_of_webxr_.assign(names.size(), -1);
  c.webxr_of_rig_joint_.assign(static_cast<std::size_t>(n), -1);
  for (std::size_t i = 0; i < names.size(); ++i) {
    const int j = sk.Find(names[i]);
    c.rig_joint_of_webxr_[i] = j;
    if (j >= 0) c.webxr_of_rig_joint_[static_cast<std::size_t>(j)] = static_cast<int>(i);
  }
  const int wrist = c.rig_joint_of_webxr_.empty() ? -1 : c.rig_joint_of_webxr_[0];
  if (wrist < 0)
    return InvalidArgument("rig '" + rig.name +
                           "' has no WebXR 'wrist' joint (joint poses need a WebXR hand rig)");
  for (int j = 0; j < n; ++j)
    c.bind_local_rotation_.push_back(
        glm::normalize(glm::dquat(sk.bind_local_rotation[static_cast<std::size_t>(j)])));
  c.bind_wrist_rotation_ = RotationOf(sk.bind_world[static_cast<std::size_t>(wrist)]);
  c.bind_wrist_position_m_ = glm::dvec3(sk.bind_world[static_cast<std::size_t>(wrist)][3]);
  c.checks_ = checks;
  for (int i = 0; i < kWebXrJointCount; ++i) {
    const int j = c.rig_joint_of_webxr_[static_cast<std::size_t>(i)];
    const auto iu = static_cast<std::size_t>(i);
    c.present_[iu] = j >= 0;
    if (j < 0) continue;
    c.bind_position_[iu] = glm::dvec3(sk.bind_world[static_cast<std::size_t>(j)][3]);
    c.bind_rotation_[iu] = RotationOf(sk.bind_world[static_cast<std::size_t>(j)]);
  }
  for (int i = 0; i < kWebXrJointCount; ++i) {
    const auto iu = static_cast<std::size_t>(i);
    const int ch = WebXrChild(i);
    // The bone to the nearest WebXR ancestor the rig has (a finger's proximal joint to the
    // wrist on a rig without finger metacarpals).
    int pa = WebXrParent(i);
    while (pa >= 0 && !c.present_[static_cast<std::size_t>(pa)]) pa = WebXrParent(pa);
    c.bone_parent_[iu] = pa;
    if (c.present_[iu] && pa >= 0)
      c.bone_length_[iu] =
          glm::distance(c.bind_position_[iu], c.bind_position_[static_cast<std::size_t>(pa)]);
    c.bone_angle_[iu] = -1.0;
    if (c.present_[iu] && ch >= 0 && c.present_[static_cast<std::size_t>(ch)]) {
      const glm::dvec3 bone = c.bind_position_[static_cast<std::size_t>(ch)] - c.bind_position_[iu];
      const glm::dvec3 minus_z = c.bind_rotation_[iu] * glm::dvec3(0.0, 0.0, -1.0);
      if (glm::length(bone) > 1e-6) {
        c.bone_angle_[iu] =
            std::acos(std::clamp(glm::dot(glm::normalize(bone), minus_z), -1.0, 1.0));
        c.bone_local_[iu] = glm::normalize(glm::conjugate(c.bind_rotation_[iu]) * bone);
      }
    }
  }
  // The handedness and palm checks need the wrist, the thumb's first two joints and the index
  // and pinky knuckles (finger metacarpals are optional: most rigs have none).
  bool all = true;
  for (int i : {0, 1, 2, 6, 21}) all = all && c.present_[static_cast<std::size_t>(i)];
  c.semantic_ready_ = all;
  if (all) {
    auto bind = [&](int i) { return c.bind_position_[static_cast<std::size_t>(i)]; };
    c.chirality_ = SignedVolume(bind);
    const glm::dvec3 palm = PalmNormal(bind);
    for (int i : kPalmJoints)
      if (c.present_[static_cast<std::size_t>(i)])
        c.palm_local_[static_cast<std::size_t>(i)] =
            glm::conjugate(c.bind_rotation_[static_cast<std::size_t>(i)]) * palm;
    // Right or left: the thumb's proximal joint on the wrist's -X side (as leap_to_angles.h).
    const glm::dvec3 thumb = glm::conjugate(c.bind_rotation_[0]) * (bind(2) - bind(0));
    c.right_handed_ = thumb.x < 0.0;
  }
  return c;
}

Status JointPoseConverter::Convert(std::span<const JointPoseInput> joints, JointSample* out,
                                   int* clamped) const {
  const Rig& rig = *rig_;
  const Skeleton& sk = rig.skeleton;
  const auto n = static_cast<std::size_t>(sk.joint_count());
  // Checks first, in wire order, naming the field.
  std::array<int, kWebXrJointCount> slot;
  slot.fill(-1);
  for (std::size_t i = 0; i < joints.size(); ++i) {
    const JointPoseInput& p = joints[i];
    const std::string field = "joints[" + std::to_string(i) + "]";
    if (p.index < 0 || p.index >= kWebXrJointCount)
      return InvalidArgument(field + ".index: " + std::to_string(p.index) +
                             ", WebXR hands have 25 joints (0..24)");
    if (slot[static_cast<std::size_t>(p.index)] >= 0)
      return InvalidArgument(field + ".index: " + std::to_string(p.index) + " (" +
                             std::string(WebXrJointNames()[static_cast<std::size_t>(p.index)]) +
                             ") appears twice (first as joints[" +
                             std::to_string(slot[static_cast<std::size_t>(p.index)]) + "])");
    slot[static_cast<std::size_t>(p.index)] = static_cast<int>(i);
    if (!Finite(p.position_m))
      return InvalidArgument(field + ".position_m: expected finite numbers");
    const glm::quat& q = p.orientation;
    if (!std::isfinite(q.x) || !std::isfinite(q.y) || !std::isfinite(q.z) || !std::isfinite(q.w))
      return InvalidArgument(field + ".orientation: expected finite numbers");
    const float norm = std::sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
    if (std::fabs(norm - 1.0f) > kUnitQuaternionTolerance)
      return InvalidArgument(field + ".orientation: not a unit quaternion (norm " +
                             std::to_string(norm) + ")");
  }
  if (slot[0] < 0)
    return InvalidArgument("joints: the wrist (index 0) is required: it places the hand");
  std::array<JointPoseInput, kWebXrJointCount> mirrored;
  if (checks_.mirror) {
    // Across x = 0: p -> S p, R -> S R S (quaternion (w, x, y, z) -> (w, x, -y, -z)).
    for (std::size_t i = 0; i < joints.size(); ++i) {
      JointPoseInput m = joints[i];
      m.position_m.x = -m.position_m.x;
      m.orientation =
          glm::quat(m.orientation.w, m.orientation.x, -m.orientation.y, -m.orientation.z);
      mirrored[i] = m;
    }
    joints = std::span<const JointPoseInput>(mirrored.data(), joints.size());
  }
  if (checks_.semantic) HANDCAST_RETURN_IF_ERROR(CheckSemantics(joints, slot));

  JointSample& s = *out;
  s.angles_rad.assign(n, glm::vec3(0.0f));
  const JointPoseInput& wrist = joints[static_cast<std::size_t>(slot[0])];
  const glm::dquat wrist_q = glm::normalize(glm::dquat(wrist.orientation));
  const glm::dquat root_rotation = glm::normalize(wrist_q * glm::conjugate(bind_wrist_rotation_));
  const glm::dvec3 root_position =
      glm::dvec3(wrist.position_m) - root_rotation * bind_wrist_position_m_;
  s.root_rotation = glm::normalize(glm::quat(root_rotation));
  s.root_position_m = glm::vec3(root_position);

  const int wrist_joint = rig_joint_of_webxr_[0];
  std::vector<glm::dquat> posed(n);
  for (int j : sk.eval_order) {
    const auto ju = static_cast<std::size_t>(j);
    const int p = sk.parents[ju];
    const glm::dquat rest = p >= 0 ? posed[static_cast<std::size_t>(p)] * bind_local_rotation_[ju]
                                   : root_rotation * bind_local_rotation_[ju];
    const int w = webxr_of_rig_joint_[ju];
    const int given = w >= 0 ? slot[static_cast<std::size_t>(w)] : -1;
    if (j == wrist_joint || given < 0) {
      posed[ju] = rest;
      continue;
    }
    glm::dquat q = glm::normalize(glm::dquat(joints[static_cast<std::size_t>(given)].orientation));
    if (checks_.bone_directions_from_positions) {
      // The bone along the input's, from this joint's position to its child's (least rotation).
      const int child = WebXrChild(w);
      const int child_given = child >= 0 ? slot[static_cast<std::size_t>(child)] : -1;
      const glm::dvec3 local = bone_local_[static_cast<std::size_t>(w)];
      if (child_given >= 0 && glm::length(local) > 0.5) {
        const glm::dvec3 to = glm::dvec3(joints[static_cast<std::size_t>(child_given)].position_m) -
                              glm::dvec3(joints[static_cast<std::size_t>(given)].position_m);
        if (glm::length(to) > 1e-5) {
          const glm::dvec3 from = q * local, want = glm::normalize(to);
          const double c = glm::dot(from, want);
          const double angle = std::acos(std::clamp(c, -1.0, 1.0));
          // Below ~0.02 degrees the orientation is finer than float positions can say (1e-7 m
          // at 1 m over a 1 cm bone is 1e-5 rad): the swing fades in from 0.01 to 0.02 degrees.
          constexpr double kFadeFrom = 0.01 * kDegToRad, kFadeTo = 0.02 * kDegToRad;
          if (c > -0.999 && angle > kFadeFrom) {  // (-0.999: the frames check refuses those)
            const glm::dvec3 axis = glm::cross(from, want);
            const glm::dquat swing = glm::normalize(glm::dquat(1.0 + c, axis.x, axis.y, axis.z));
            const double f = std::min(1.0, (angle - kFadeFrom) / (kFadeTo - kFadeFrom));
            q = glm::normalize(glm::slerp(glm::dquat(1.0, 0.0, 0.0, 0.0), swing, f) * q);
          }
        }
      }
    }
    const glm::dquat delta = glm::conjugate(rest) * q;
    const JointLimitsDeg limits = ju < rig.limits.size() ? rig.limits[ju] : JointLimitsDeg{};
    s.angles_rad[ju] = AnglesFromDelta(rig.joint_axes[ju], delta, limits, clamped);
    posed[ju] = rest * glm::dquat(JointDelta(rig.joint_axes[ju], s.angles_rad[ju]));
  }
  if (checks_.close_contacts) CloseContacts(joints, slot, &s, clamped);
  return Status::Ok();
}

void JointPoseConverter::CloseContacts(std::span<const JointPoseInput> joints,
                                       const std::array<int, kWebXrJointCount>& slot,
                                       JointSample* s, int* clamped) const {
  constexpr int kThumbTip = 4;
  constexpr int kFingerTips[4] = {9, 14, 19, 24};
  constexpr double kKnuckleCost = 100.0;    // a finger's proximal joint moves little
  constexpr double kRegularisation = 1e-6;  // m^2 per rad^2: |angles - angles above|^2
  constexpr double kStepDamping = 1e-6;     // Levenberg-Marquardt, on each step
  constexpr double kTipAnchor = 0.02;       // |tip displacement|^2 against |contact error|^2
  constexpr int kSteps = 12;
  constexpr int kMaxVars = 5 + 4 * 4;
  const Skeleton& sk = rig_->skeleton;
  const auto n = static_cast<std::size_t>(sk.joint_count());
  auto input_at = [&](int i) {
    return glm::dvec3(
        joints[static_cast<std::size_t>(slot[static_cast<std::size_t>(i)])].position_m);
  };
  auto rig_joint = [&](int i) { return rig_joint_of_webxr_[static_cast<std::size_t>(i)]; };
  if (slot[kThumbTip] < 0 || rig_joint(kThumbTip) < 0) return;

  struct Contact {
    int finger_tip;     // WebXR index
    double w;           // 0..1
    glm::dvec3 input;   // the input's finger tip - thumb tip
    glm::dvec3 wanted;  // the rig's wanted finger tip - thumb tip (after the first FK)
  };
  std::array<Contact, 4> contacts{};
  int nc = 0;
  const glm::dvec3 thumb_in = input_at(kThumbTip);
  for (int tip : kFingerTips) {
    if (slot[static_cast<std::size_t>(tip)] < 0 || rig_joint(tip) < 0) continue;
    const glm::dvec3 v = input_at(tip) - thumb_in;
    const double gap = glm::length(v);
    if (gap >= kContactFar) continue;
    const double x = std::clamp((kContactFar - gap) / (kContactFar - kContactNear), 0.0, 1.0);
    contacts[static_cast<std::size_t>(nc++)] = {tip, x * x * (3.0 - 2.0 * x), v, glm::dvec3(0.0)};
  }
  if (nc == 0) return;

  // The angles the contacts move: flexion and abduction of the thumb's joints and the touching
  // fingers' proximal joints, flexion of their hinges (intermediate, distal); an angle already
  // clamped, or one without room, stays.
  struct Var {
    std::size_t joint;
    int axis;   // 0 flexion, 1 abduction
    int chain;  // -1 the thumb, else the contact
    double lo, hi, cost;
  };
  std::array<Var, kMaxVars> vars{};
  int nv = 0;
  auto add = [&](int webxr, int axis, int chain, double cost) {
    const int j = rig_joint(webxr);
    if (j < 0) return;
    const auto ju = static_cast<std::size_t>(j);
    const JointLimitsDeg limits = ju < rig_->limits.size() ? rig_->limits[ju] : JointLimitsDeg{};
    const float lo_deg = limits.min[axis], hi_deg = limits.max[axis];
    if (!(hi_deg > lo_deg)) return;
    const float angle = s->angles_rad[ju][axis];
    const double lo = lo_deg * kDegToRad, hi = hi_deg * kDegToRad;
    if (angle == ClampAngleToLimit(lo, lo_deg, hi_deg, nullptr) ||
        angle == ClampAngleToLimit(hi, lo_deg, hi_deg, nullptr))
      return;  // clamped by the conversion (counted there)
    vars[static_cast<std::size_t>(nv++)] = {ju, axis, chain, lo, hi, cost};
  };
  for (int thumb_joint : {1, 2}) {
    add(thumb_joint, 0, -1, 1.0);
    add(thumb_joint, 1, -1, 1.0);
  }
  add(3, 0, -1, 1.0);
  for (int c = 0; c < nc; ++c) {
    const int tip = contacts[static_cast<std::size_t>(c)].finger_tip;
    add(tip - 3, 0, c, kKnuckleCost);
    add(tip - 3, 1, c, kKnuckleCost);
    add(tip - 2, 0, c, 1.0);
    add(tip - 1, 0, c, 1.0);
  }
  if (nv == 0) return;

  std::vector<glm::dvec3> angles(n);
  for (std::size_t j = 0; j < n; ++j) angles[j] = glm::dvec3(s->angles_rad[j]);
  std::array<double, kMaxVars> theta0{};
  for (int v = 0; v < nv; ++v) {
    const Var& var = vars[static_cast<std::size_t>(v)];
    theta0[static_cast<std::size_t>(v)] = angles[var.joint][var.axis];
  }
  std::array<double, kMaxVars> theta = theta0;

  std::vector<glm::dvec3> ax_a(n), ax_f(n), ax_t(n);  // per joint, rig_->joint_axes
  for (std::size_t j = 0; j < n; ++j) {
    const JointAxes& ax = rig_->joint_axes[j];
    ax_a[j] = glm::normalize(glm::dvec3(ax.abduction));
    ax_f[j] = glm::normalize(glm::dvec3(ax.flex));
    ax_t[j] = glm::normalize(glm::dvec3(ax.twist));
  }
  const glm::dquat root_rotation = glm::normalize(glm::dquat(s->root_rotation));
  const glm::dvec3 root_position(s->root_position_m);
  std::vector<glm::dquat> rest(n), posed(n);
  std::vector<glm::dvec3> at(n);
  auto forward = [&] {  // forward_kinematics.h, in double
    for (int j : sk.eval_order) {
      const auto ju = static_cast<std::size_t>(j);
      const int p = sk.parents[ju];
      const glm::dvec3 t(sk.bind_local_translation_m[ju]);
      if (p >= 0) {
        const auto pu = static_cast<std::size_t>(p);
        rest[ju] = posed[pu] * bind_local_rotation_[ju];
        at[ju] = at[pu] + posed[pu] * t;
      } else {
        rest[ju] = root_rotation * bind_local_rotation_[ju];
        at[ju] = root_position + root_rotation * t;
      }
      const glm::dvec3& a = angles[ju];
      posed[ju] = rest[ju] * glm::angleAxis(a.y, ax_a[ju]) * glm::angleAxis(a.x, ax_f[ju]) *
                  glm::angleAxis(a.z, ax_t[ju]);
    }
  };
  const auto thumb_tip = static_cast<std::size_t>(rig_joint(kThumbTip));
  auto finger_tip = [&](int c) {
    return static_cast<std::size_t>(rig_joint(contacts[static_cast<std::size_t>(c)].finger_tip));
  };
  forward();
  for (int c = 0; c < nc; ++c) {
    Contact& k = contacts[static_cast<std::size_t>(c)];
    // The input's gap, along the rig's own tip-to-tip line (the least the tips must move), or
    // the input's where the rig's tips nearly meet: the direction of the sum of the two.
    const glm::dvec3 own = at[finger_tip(c)] - at[thumb_tip];
    const glm::dvec3 sum = own + k.input;
    const double len = glm::length(sum);
    const glm::dvec3 contact = len > 1e-9 ? glm::length(k.input) / len * sum : k.input;
    k.wanted = (1.0 - k.w) * own + k.w * contact;
  }

  // Rows: per contact its tip-to-tip vector (weighted by w: a contact fades in and out), then
  // each tip's displacement (weighted by sqrt(kTipAnchor): the tips share the correction).
  constexpr int kMaxRows = 3 * 4 + 3 * 5;
  const int rows = 3 * nc + 3 * (1 + nc);
  std::array<std::array<double, kMaxVars>, kMaxRows> jac{};
  std::array<double, kMaxRows> err{};
  std::array<std::array<double, kMaxVars>, kMaxVars> normal{};
  std::array<double, kMaxVars> b{};
  std::array<bool, kMaxVars> on_limit{};
  const double anchor = std::sqrt(kTipAnchor);
  std::array<glm::dvec3, 5> tip0{};  // the thumb's, then each contact's finger's, before
  tip0[0] = at[thumb_tip];
  for (int c = 0; c < nc; ++c) tip0[static_cast<std::size_t>(c + 1)] = at[finger_tip(c)];
  // d tip / d angle for the tip of chain `chain` (-1 the thumb): zero for another chain's angle.
  auto dtip = [&](const Var& var, int chain) {
    if (var.chain != chain) return glm::dvec3(0.0);
    const glm::dvec3 axis =
        var.axis == 1 ? rest[var.joint] * ax_a[var.joint]
                      : rest[var.joint] * (glm::angleAxis(angles[var.joint].y, ax_a[var.joint]) *
                                           ax_f[var.joint]);
    const std::size_t tip = chain == -1 ? thumb_tip : finger_tip(chain);
    return glm::cross(axis, at[tip] - at[var.joint]);
  };
  auto set_rows = [&](int row, const glm::dvec3& e, const auto& derivative) {
    for (int r = 0; r < 3; ++r) err[static_cast<std::size_t>(row + r)] = e[r];
    for (int v = 0; v < nv; ++v) {
      const glm::dvec3 d = derivative(vars[static_cast<std::size_t>(v)]);
      for (int r = 0; r < 3; ++r)
        jac[static_cast<std::size_t>(row + r)][static_cast<std::size_t>(v)] = d[r];
    }
  };
  for (int step = 0; step < kSteps; ++step) {
    for (int c = 0; c < nc; ++c) {
      const Contact& k = contacts[static_cast<std::size_t>(c)];
      set_rows(3 * c, k.w * ((at[finger_tip(c)] - at[thumb_tip]) - k.wanted),
               [&](const Var& var) { return k.w * (dtip(var, c) - dtip(var, -1)); });
      set_rows(3 * nc + 3 * (c + 1),
               anchor * (at[finger_tip(c)] - tip0[static_cast<std::size_t>(c + 1)]),
               [&](const Var& var) { return anchor * dtip(var, c); });
    }
    set_rows(3 * nc, anchor * (at[thumb_tip] - tip0[0]),
             [&](const Var& var) { return anchor * dtip(var, -1); });
    // (J^T J + (mu + lambda) C) step = -J^T e - mu C (theta - theta0), C the costs.
    for (int i = 0; i < nv; ++i) {
      const auto iu = static_cast<std::size_t>(i);
      double bi = 0.0;
      for (int r = 0; r < rows; ++r)
        bi -= jac[static_cast<std::size_t>(r)][iu] * err[static_cast<std::size_t>(r)];
      b[iu] = bi - kRegularisation * vars[iu].cost * (theta[iu] - theta0[iu]);
      for (int k = 0; k <= i; ++k) {
        double sum = 0.0;
        for (int r = 0; r < rows; ++r)
          sum += jac[static_cast<std::size_t>(r)][iu] *
                 jac[static_cast<std::size_t>(r)][static_cast<std::size_t>(k)];
        normal[iu][static_cast<std::size_t>(k)] = sum;
      }
      normal[iu][iu] += (kRegularisation + kStepDamping) * vars[iu].cost;
    }
    // Cholesky (the matrix is symmetric positive definite: the diagonal terms above).
    for (int i = 0; i < nv; ++i) {
      const auto iu = static_cast<std::size_t>(i);
      for (int k = 0; k <= i; ++k) {
        const auto ku = static_cast<std::size_t>(k);
        double sum = normal[iu][ku];
        for (int m = 0; m < k; ++m)
          sum -= normal[iu][static_cast<std::size_t>(m)] * normal[ku][static_cast<std::size_t>(m)];
        normal[iu][ku] = i == k ? std::sqrt(std::max(sum, 1e-30)) : sum / normal[ku][ku];
      }
    }
    for (int i = 0; i < nv; ++i) {  // L y = b
      const auto iu = static_cast<std::size_t>(i);
      double sum = b[iu];
      for (int m = 0; m < i; ++m)
        sum -= normal[iu][static_cast<std::size_t>(m)] * b[static_cast<std::size_t>(m)];
      b[iu] = sum / normal[iu][iu];
    }
    for (int i = nv - 1; i >= 0; --i) {  // L^T x = y
      const auto iu = static_cast<std::size_t>(i);
      double sum = b[iu];
      for (int m = i + 1; m < nv; ++m)
        sum -= normal[static_cast<std::size_t>(m)][iu] * b[static_cast<std::size_t>(m)];
      b[iu] = sum / normal[iu][iu];
    }
    double largest = 0.0;
    for (int v = 0; v < nv; ++v) {
      const auto vu = static_cast<std::size_t>(v);
      const Var& var = vars[vu];
      const double next = std::clamp(theta[vu] + b[vu], var.lo, var.hi);
      on_limit[vu] = next == var.lo || next == var.hi;
      largest = std::max(largest, std::fabs(next - theta[vu]));
      theta[vu] = next;
      angles[var.joint][var.axis] = next;
    }
    if (largest < 1e-7) break;  // radians: 0.01 um at a 10 cm lever
    forward();
  }
  int pushed = 0;  // angles the contact pushed onto a limit
  for (int v = 0; v < nv; ++v) {
    const auto vu = static_cast<std::size_t>(v);
    const Var& var = vars[vu];
    const JointLimitsDeg limits =
        var.joint < rig_->limits.size() ? rig_->limits[var.joint] : JointLimitsDeg{};
    s->angles_rad[var.joint][var.axis] =
        ClampAngleToLimit(theta[vu], limits.min[var.axis], limits.max[var.axis], nullptr);
    if (on_limit[vu]) ++pushed;
  }
  if (clamped) *clamped += pushed;
}

Status JointPoseConverter::CheckSemantics(std::span<const JointPoseInput> joints,
                                          const std::array<int, kWebXrJointCount>& slot) const {
  const std::string order_hint =
      " (WebXR XRHand order: wrist 0, thumb-metacarpal 1 .. thumb-tip 4, index-finger-metacarpal "
      "5 .. pinky-finger-tip 24)";
  auto given = [&](int i) { return slot[static_cast<std::size_t>(i)]; };
  auto at = [&](int i) {
    return glm::dvec3(joints[static_cast<std::size_t>(given(i))].position_m);
  };
  auto field = [&](int i) {
    return "joints[" + std::to_string(given(i)) + "] (" + JointName(i) + ")";
  };
  // Bound.
  for (std::size_t k = 0; k < joints.size(); ++k) {
    const glm::vec3& p = joints[k].position_m;
    if (std::fabs(p.x) > checks_.bound_m || std::fabs(p.y) > checks_.bound_m ||
        std::fabs(p.z) > checks_.bound_m)
      return InvalidArgument("joints[" + std::to_string(k) + "].position_m: (" +
                             std::to_string(p.x) + ", " + std::to_string(p.y) + ", " +
                             std::to_string(p.z) + ") m is beyond the stream's bound of +-" +
                             std::to_string(checks_.bound_m) +
                             " m per axis about the publisher's origin (bound_m)");
  }
  // Size, then each bone against the rig's times the hand's scale.
  std::vector<double> ratios;
  for (int i = 1; i < kWebXrJointCount; ++i) {
    const double rig_len = bone_length_[static_cast<std::size_t>(i)];
    const int pa = bone_parent_[static_cast<std::size_t>(i)];
    if (rig_len < 1e-4 || given(i) < 0 || given(pa) < 0) continue;
    ratios.push_back(glm::distance(at(i), at(pa)) / rig_len);
  }
  if (ratios.size() >= 3) {
    std::nth_element(ratios.begin(), ratios.begin() + static_cast<long>(ratios.size() / 2),
                     ratios.end());
    const double scale = ratios[ratios.size() / 2];
    if (!(scale >= 0.5 && scale <= 2.0))
      return InvalidArgument("joints: the bone lengths give a hand " + std::to_string(scale) +
                             " times the rig's (expected 0.5..2): joint order or identity wrong, "
                             "or positions not in metres" +
                             order_hint);
    for (int i = 1; i < kWebXrJointCount; ++i) {
      const double rig_len = bone_length_[static_cast<std::size_t>(i)];
      const int pa = bone_parent_[static_cast<std::size_t>(i)];
      if (rig_len < 1e-4 || given(i) < 0 || given(pa) < 0) continue;
      const double len = glm::distance(at(i), at(pa)), want = rig_len * scale;
      // Real hands (and headsets' joint placements, e.g. the fingertip joint) differ from the
      // rig bone by bone by up to ~2x (npm iwer's index tip bone: 22 mm, the rig's 12 mm);
      // joint mix-ups are 3x and more (or the hand's scale above).
      if (len > kBoneFactor * want + 0.010 || len < want / kBoneFactor - 0.010)
        return InvalidArgument(field(i) + ": " + Mm(len) + " from its parent " + JointName(pa) +
                               " (joints[" + std::to_string(given(pa)) + "]); the rig's bone is " +
                               Mm(rig_len) + " (the hand is " + std::to_string(scale) +
                               " times the rig): joint order or identity wrong" + order_hint);
    }
  }
  if (!semantic_ready_) return Status::Ok();
  bool all = true;
  for (int i : {0, 1, 6, 21}) all = all && given(i) >= 0;
  if (all) {
    // Handedness: positions only (a mirror flips the volume's sign, no motion does).
    const double v = SignedVolume(at);
    if (std::fabs(v) > 0.25 * std::fabs(chirality_) && (v > 0) != (chirality_ > 0))
      return InvalidArgument(
          std::string("joints: a ") + (right_handed_ ? "left" : "right") + " hand" +
          (checks_.mirror ? " once mirrored" : "") +
          " (the thumb's side of the palm, from the positions) on a stream whose rig '" +
          rig_->name + "' is a " + (right_handed_ ? "right" : "left") + " hand" +
          (checks_.mirror ? " (mirror is on: send the other hand)"
                          : " (mirror mirrors the other hand onto it)"));
  }
  // Frames: bones along -Z.
  for (int i = 0; i < kWebXrJointCount; ++i) {
    const int ch = WebXrChild(i);
    const double rig_angle = bone_angle_[static_cast<std::size_t>(i)];
    if (ch < 0 || rig_angle < 0.0 || given(i) < 0 || given(ch) < 0) continue;
    const glm::dvec3 bone = at(ch) - at(i);
    if (glm::length(bone) < 1e-5) continue;
    const glm::dquat q =
        glm::normalize(glm::dquat(joints[static_cast<std::size_t>(given(i))].orientation));
    const double angle = std::acos(
        std::clamp(glm::dot(glm::normalize(bone), q * glm::dvec3(0.0, 0.0, -1.0)), -1.0, 1.0));
    if (angle > rig_angle + 40.0 * kDegToRad)
      return InvalidArgument(field(i) + ".orientation: its -Z axis is " + Deg(angle) +
                             " from the bone to " + JointName(ch) +
                             "; WebXR joint frames run along the bone (-Z), +Y out of the back "
                             "of the hand");
  }
  // Frames: +Y out of the back of the hand (the palm's normal from the positions).
  if (all && given(6) >= 0 && given(21) >= 0) {
    const glm::dvec3 n = PalmNormal(at);
    for (int i : kPalmJoints) {
      if (given(i) < 0 || !present_[static_cast<std::size_t>(i)]) continue;
      const glm::dquat q =
          glm::normalize(glm::dquat(joints[static_cast<std::size_t>(given(i))].orientation));
      const double c = glm::dot(glm::conjugate(q) * n, palm_local_[static_cast<std::size_t>(i)]);
      if (c < -0.3)
        return InvalidArgument(field(i) +
                               ".orientation: its +Y axis faces the palm (the palm's "
                               "normal from the positions is " +
                               Deg(std::acos(std::clamp(c, -1.0, 1.0))) +
                               " from where the frame puts it); WebXR joint frames have +Y out of "
                               "the back of the hand");
    }
  }
  return Status::Ok();
}

StatusOr<std::vector<JointPoseInput>> WebXrJointPosesOf(const Rig& rig, const JointSample& sample) {
  std::vector<glm::mat4> world(static_cast<std::size_t>(rig.skeleton.joint_count()));
  PoseJob job;
  job.skeleton = &rig.skeleton;
  job.axes = rig.joint_axes;
  job.sample = &sample;
  job.posed_world = world;
  HANDCAST_RETURN_IF_ERROR(job.Validate());
  job.Run();
  std::vector<JointPoseInput> out;
  const auto names = WebXrJointNames();
  for (std::size_t i = 0; i < names.size(); ++i) {
    const int j = rig.skeleton.Find(names[i]);
    if (j < 0) continue;
    const glm::mat4& m = world[static_cast<std::size_t>(j)];
    JointPoseInput p;
    p.index = static_cast<int>(i);
    p.position_m = glm::vec3(m[3]);
    p.orientation = glm::quat(RotationOf(m));
    out.push_back(p);
  }
  return out;
}

}  // namespace handcast
