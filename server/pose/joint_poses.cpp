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

StatusOr<JointPoseConverter> JointPoseConverter::Create(const Rig& rig) {
  const Skeleton& sk = rig.skeleton;
  const int n = sk.joint_count();
  if (sk.eval_order.size() != static_cast<std::size_t>(n) ||
      sk.bind_local_rotation.size() != static_cast<std::size_t>(n))
    return InvalidArgument("rig '" + rig.name + "': skeleton not finalised");
  const glm::vec3 a = glm::normalize(rig.axes.abduction), f = glm::normalize(rig.axes.flex),
                  t = glm::normalize(rig.axes.twist);
  if (std::fabs(glm::dot(a, f)) > 1e-3f || std::fabs(glm::dot(a, t)) > 1e-3f ||
      std::fabs(glm::dot(f, t)) > 1e-3f)
    return Unsupported("rig '" + rig.name +
                       "': joint poses need perpendicular flex, abduction and twist axes");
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
    const glm::dquat q =
        glm::normalize(glm::dquat(joints[static_cast<std::size_t>(given)].orientation));
    const glm::dquat delta = glm::conjugate(rest) * q;
    const JointLimitsDeg limits = ju < rig.limits.size() ? rig.limits[ju] : JointLimitsDeg{};
    s.angles_rad[ju] = AnglesFromDelta(rig.axes, delta, limits, clamped);
    posed[ju] = rest * glm::dquat(JointDelta(rig.axes, s.angles_rad[ju]));
  }
  return Status::Ok();
}

StatusOr<std::vector<JointPoseInput>> WebXrJointPosesOf(const Rig& rig, const JointSample& sample) {
  std::vector<glm::mat4> world(static_cast<std::size_t>(rig.skeleton.joint_count()));
  PoseJob job;
  job.skeleton = &rig.skeleton;
  job.axes = &rig.axes;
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
