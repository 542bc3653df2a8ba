#include "rig/joint_frames.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <glm/geometric.hpp>
#include <glm/mat3x3.hpp>
#include <optional>

namespace handcast {
namespace {

constexpr double kSnapDeg = 25.0;
constexpr double kStraightThumbDeg = 5.0;
constexpr double kDeg = 180.0 / 3.14159265358979323846;

glm::dvec3 Position(const Skeleton& sk, int j) {
  return glm::dvec3(sk.bind_world[static_cast<std::size_t>(j)][3]);
}

// world_from_joint's rotation (bind frames are rigid after loading).
glm::dmat3 Rotation(const Skeleton& sk, int j) {
  const glm::dmat3 m(sk.bind_world[static_cast<std::size_t>(j)]);
  return glm::dmat3(glm::normalize(m[0]), glm::normalize(m[1]), glm::normalize(m[2]));
}

std::optional<glm::dvec3> Snap(const glm::dvec3& v) {
  int axis = 0;
  for (int k = 1; k < 3; ++k)
    if (std::fabs(v[k]) > std::fabs(v[axis])) axis = k;
  if (std::acos(std::min(1.0, std::fabs(v[axis]))) * kDeg > kSnapDeg) return std::nullopt;
  glm::dvec3 out(0.0);
  out[axis] = v[axis] < 0.0 ? -1.0 : 1.0;
  return out;
}

const std::string& RoleOf(const Skeleton& sk, int j) {
  static const std::string kNone;
  const auto ju = static_cast<std::size_t>(j);
  return ju < sk.roles.size() ? sk.roles[ju] : kNone;
}

std::vector<int> Children(const Skeleton& sk, int j) {
  std::vector<int> out;
  for (int c = 0; c < sk.joint_count(); ++c)
    if (sk.parents[static_cast<std::size_t>(c)] == j) out.push_back(c);
  return out;
}

// The bone direction (world) of joint j toward its child/children; zero when it has none.
glm::dvec3 BoneWorld(const Skeleton& sk, int j) {
  const std::vector<int> children = Children(sk, j);
  if (children.empty()) return glm::dvec3(0.0);
  for (const char* role : {"middle-finger-metacarpal", "middle-finger-phalanx-proximal"})
    for (int c : children)
      if (RoleOf(sk, c) == role) return Position(sk, c) - Position(sk, j);
  glm::dvec3 sum(0.0);
  for (int c : children) {
    const glm::dvec3 d = Position(sk, c) - Position(sk, j);
    if (glm::length(d) > 1e-9) sum += glm::normalize(d);
  }
  return sum;
}

// The thumb's flexion plane normal (world) from its bind chain, or zero when it is straight.
glm::dvec3 ThumbPlaneNormal(const Skeleton& sk) {
  std::vector<glm::dvec3> points;
  for (const char* role :
       {"thumb-metacarpal", "thumb-phalanx-proximal", "thumb-phalanx-distal", "thumb-tip"}) {
    const int j = sk.Find(role);
    if (j >= 0) points.push_back(Position(sk, j));
  }
  glm::dvec3 n(0.0);
  double bend = 0.0;
  for (std::size_t k = 0; k + 2 < points.size(); ++k) {
    const glm::dvec3 b0 = points[k + 1] - points[k], b1 = points[k + 2] - points[k + 1];
    if (!(glm::length(b0) > 1e-9) || !(glm::length(b1) > 1e-9)) continue;
    const glm::dvec3 c = glm::cross(glm::normalize(b0), glm::normalize(b1));
    n += c;
    bend += std::asin(std::min(1.0, glm::length(c))) * kDeg;
  }
  if (bend < kStraightThumbDeg || !(glm::length(n) > 1e-9)) return glm::dvec3(0.0);
  return glm::normalize(n);
}

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

HandSide RigHandSide(const Skeleton& skeleton, const std::string& asset_path) {
  const HandSide from_names = FindJointRoles(skeleton).side;
  if (from_names != HandSide::kUnknown) return from_names;
  const std::string file = Lower(std::filesystem::path(asset_path).filename().string());
  const bool right = file.find("right") != std::string::npos;
  const bool left = file.find("left") != std::string::npos;
  if (right != left) return right ? HandSide::kRight : HandSide::kLeft;
  return HandSide::kUnknown;
}

StatusOr<glm::dvec3> BackOfHand(const Skeleton& sk, HandSide side) {
  const int wrist = sk.Find("wrist");
  const int index = sk.Find("index-finger-phalanx-proximal");
  const int middle = sk.Find("middle-finger-phalanx-proximal");
  const int pinky = sk.Find("pinky-finger-phalanx-proximal");
  if (wrist < 0 || index < 0 || middle < 0 || pinky < 0)
    return NotFound(
        "the axes need the joints playing wrist and the index, middle and pinky proximal "
        "phalanges (rig/joint_roles.h); the rig has not all of them");
  // For a right hand forward x across (pinky to index) points out of the back of the hand.
  const glm::dvec3 forward = Position(sk, middle) - Position(sk, wrist);
  const glm::dvec3 across = Position(sk, index) - Position(sk, pinky);
  glm::dvec3 back = glm::cross(forward, across);
  if (!(glm::length(back) > 1e-9))
    return InvalidArgument("the fingers' first joints lie on one line with the wrist: no palm");
  back = glm::normalize(back);
  return side == HandSide::kLeft ? -back : back;
}

StatusOr<DerivedJointFrames> DeriveJointFrames(const Skeleton& sk, HandSide side) {
  DerivedJointFrames out;
  out.side = side;
  const int n = sk.joint_count();
  HANDCAST_ASSIGN_OR_RETURN(const glm::dvec3 back, BackOfHand(sk, side));
  if (side == HandSide::kUnknown)
    out.problems.push_back("the hand's side is not in its names or file name: taken as right");
  const glm::dvec3 thumb_normal = ThumbPlaneNormal(sk);

  out.axes.assign(static_cast<std::size_t>(n), JointAxes{});
  out.snapped.assign(static_cast<std::size_t>(n), false);
  std::vector<bool> done(static_cast<std::size_t>(n), false);
  for (int j : sk.eval_order) {  // parents first: a tip copies its parent's
    const auto ju = static_cast<std::size_t>(j);
    const glm::dmat3 r = Rotation(sk, j);
    const glm::dmat3 to_local = glm::transpose(r);
    const glm::dvec3 bone = BoneWorld(sk, j);
    glm::dvec3 twist(0.0), abd(0.0);
    if (glm::length(bone) > 1e-9) {
      twist = glm::normalize(to_local * bone);
      glm::dvec3 b = back;
      if (RoleOf(sk, j).rfind("thumb", 0) == 0 && glm::length(thumb_normal) > 0.5) {
        b = glm::cross(glm::normalize(bone), thumb_normal);
        if (glm::dot(b, back) < 0.0) b = -b;  // its back on the side of the hand's back
      }
      b = to_local * b;
      abd = b - glm::dot(b, twist) * twist;
    }
    const int p = sk.parents[ju];
    if (!(glm::length(abd) > 1e-6)) {
      // No bone (a tip) or one along the back of the hand: the parent's axes, in this frame.
      if (p < 0 || !done[static_cast<std::size_t>(p)]) {
        out.axes[ju] = JointAxes{};
        out.problems.push_back("'" + sk.names[ju] + "': no bone to derive axes from (WebXR's)");
        done[ju] = true;
        continue;
      }
      const glm::dmat3 m = to_local * Rotation(sk, p);
      const JointAxes& pa = out.axes[static_cast<std::size_t>(p)];
      twist = glm::normalize(m * glm::dvec3(pa.twist));
      abd = m * glm::dvec3(pa.abduction);
      abd = abd - glm::dot(abd, twist) * twist;
    }
    abd = glm::normalize(abd);
    const auto st = Snap(twist), sa = Snap(abd);
    if (st && sa && std::fabs(glm::dot(*st, *sa)) < 0.5) {
      twist = *st;
      abd = *sa;
      out.snapped[ju] = true;
    }
    out.axes[ju].twist = glm::vec3(twist);
    out.axes[ju].abduction = glm::vec3(abd);
    out.axes[ju].flex = glm::vec3(glm::cross(abd, twist));
    done[ju] = true;
  }
  return out;
}

void AssignDerivedJointAxes(Rig& rig, const std::string& asset_path) {
  const Skeleton& sk = rig.skeleton;
  auto derived = DeriveJointFrames(sk, RigHandSide(sk, asset_path));
  if (!derived.ok()) {
    spdlog::debug("{}: {}; the rig-wide axes for every joint", asset_path,
                  derived.status().ToString());
    rig.SetAxesForEveryJoint(rig.axes);
    return;
  }
  for (const auto& p : derived->problems) spdlog::debug("{}: {}", asset_path, p);
  rig.joint_axes = std::move(derived->axes);
}

}  // namespace handcast
