#include "rig/rig_import.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <glm/geometric.hpp>
#include <glm/mat3x3.hpp>

#include "rig/joint_frames.h"

namespace handcast {
namespace {

constexpr double kSnapDeg = 25.0;
constexpr double kBoneSpreadDeg = 15.0;
constexpr double kDeg = 180.0 / 3.14159265358979323846;

bool EndsWith(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

JointLimitsDeg Limits(glm::vec2 flex, glm::vec2 abd, glm::vec2 twist) {
  JointLimitsDeg l;
  l.min = glm::vec3(flex.x, abd.x, twist.x);
  l.max = glm::vec3(flex.y, abd.y, twist.y);
  return l;
}

// The nearest of ±X, ±Y, ±Z to `v` when within `max_deg` of it, else nullopt.
std::optional<glm::dvec3> Snap(const glm::dvec3& v, double max_deg) {
  int axis = 0;
  for (int k = 1; k < 3; ++k)
    if (std::fabs(v[k]) > std::fabs(v[axis])) axis = k;
  if (std::acos(std::min(1.0, std::fabs(v[axis]))) * kDeg > max_deg) return std::nullopt;
  glm::dvec3 out(0.0);
  out[axis] = v[axis] < 0.0 ? -1.0 : 1.0;
  return out;
}

int FirstChild(const Skeleton& sk, int j) {
  for (int c = 0; c < sk.joint_count(); ++c)
    if (sk.parents[static_cast<std::size_t>(c)] == j) return c;
  return -1;
}

glm::dvec3 Position(const Skeleton& sk, int j) {
  return glm::dvec3(sk.bind_world[static_cast<std::size_t>(j)][3]);
}

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

glm::vec3 ToVec3(const glm::dvec3& v) { return glm::vec3(v); }

}  // namespace

std::optional<JointLimitsDeg> DefaultLimitsForRole(std::string_view role) {
  // configs/rigs/webxr-right.json's limits_deg (docs/algorithms.md, Joint limits); a test checks
  // that both say the same.
  if (role == "wrist") return Limits({-80, 80}, {-30, 30}, {-90, 90});
  if (role == "thumb-metacarpal") return Limits({-30, 60}, {-40, 40}, {-30, 30});
  if (EndsWith(role, "-metacarpal")) return Limits({-10, 20}, {-15, 15}, {-20, 20});
  if (EndsWith(role, "-phalanx-proximal")) return Limits({-30, 95}, {-40, 40}, {-40, 40});
  if (EndsWith(role, "-phalanx-intermediate")) return Limits({-5, 110}, {-10, 10}, {-12, 12});
  if (EndsWith(role, "-phalanx-distal")) return Limits({-20, 90}, {-10, 10}, {-12, 12});
  return std::nullopt;
}

StatusOr<DerivedAxes> DeriveJointAxes(const Skeleton& sk, HandSide side) {
  DerivedAxes out;
  // The back of the hand in the rig's space (joint_frames.h).
  HANDCAST_ASSIGN_OR_RETURN(const glm::dvec3 back, BackOfHand(sk, side));
  if (side == HandSide::kUnknown)
    out.problems.push_back("the hand's side is not in its names or file name: taken as right");

  // Per finger joint (index .. pinky, the three phalanges): the bone and the back of the hand in
  // the joint's own frame.
  glm::dvec3 twist_sum(0.0), back_sum(0.0);
  std::vector<std::pair<int, glm::dvec3>> bones;
  for (int j = 0; j < sk.joint_count(); ++j) {
    const std::string& role = sk.roles[static_cast<std::size_t>(j)];
    if (role.empty() || role.rfind("thumb", 0) == 0 || role.find("-phalanx-") == std::string::npos)
      continue;
    const int c = FirstChild(sk, j);
    if (c < 0) continue;
    const glm::dmat4 inv(sk.inverse_bind[static_cast<std::size_t>(j)]);
    const glm::dvec3 bone = glm::dvec3(inv * glm::dvec4(Position(sk, c), 1.0));
    if (!(glm::length(bone) > 1e-6)) continue;
    const glm::dvec3 d = glm::normalize(bone);
    glm::dvec3 b = glm::dmat3(inv) * back;
    b = b - glm::dot(b, d) * d;
    if (!(glm::length(b) > 1e-6)) continue;
    twist_sum += d;
    back_sum += glm::normalize(b);
    bones.emplace_back(j, d);
  }
  out.joints_used = static_cast<int>(bones.size());
  if (bones.empty() || !(glm::length(twist_sum) > 1e-6))
    return NotFound("no finger joint (index to pinky) with a child: the axes cannot be derived");
  glm::dvec3 twist = glm::normalize(twist_sum);
  glm::dvec3 abd = back_sum - glm::dot(back_sum, twist) * twist;
  if (!(glm::length(abd) > 1e-6))
    return InvalidArgument("the back of the hand runs along the bones: no abduction axis");
  abd = glm::normalize(abd);
  const auto st = Snap(twist, kSnapDeg);
  const auto sa = Snap(abd, kSnapDeg);
  if (st && sa && std::fabs(glm::dot(*st, *sa)) < 0.5) {
    twist = *st;
    abd = *sa;
    out.snapped = true;
  }
  out.axes.twist = ToVec3(twist);
  out.axes.abduction = ToVec3(abd);
  out.axes.flex = ToVec3(glm::cross(abd, twist));
  std::string off;
  for (const auto& [j, d] : bones) {
    const double a = std::acos(std::clamp(glm::dot(d, twist), -1.0, 1.0)) * kDeg;
    out.max_bone_off_deg = std::max(out.max_bone_off_deg, a);
    if (a > kBoneSpreadDeg)
      off += (off.empty() ? "'" : ", '") + sk.names[static_cast<std::size_t>(j)] + "' " +
             std::to_string(static_cast<int>(std::lround(a))) + " deg";
  }
  out.one_triple = off.empty();
  out.bones_off = off;
  return out;
}

StatusOr<RigImport> MakeRigImport(const Rig& rig, const std::string& asset_in_json,
                                  const std::string& asset_path) {
  RigImport out;
  const Skeleton& sk = rig.skeleton;
  out.roles = FindJointRoles(sk);
  out.side = out.roles.side;
  if (out.side == HandSide::kUnknown) {
    const std::string file = Lower(std::filesystem::path(asset_path).filename().string());
    const bool right = file.find("right") != std::string::npos;
    const bool left = file.find("left") != std::string::npos;
    if (right != left) out.side = right ? HandSide::kRight : HandSide::kLeft;
  }
  out.problems = out.roles.problems;
  HANDCAST_ASSIGN_OR_RETURN(out.axes, DeriveJointAxes(sk, out.side));
  for (const auto& p : out.axes.problems) out.problems.push_back(p);

  nlohmann::ordered_json limits = nlohmann::ordered_json::object();
  for (int j = 0; j < sk.joint_count(); ++j) {
    const std::string& role = sk.roles[static_cast<std::size_t>(j)];
    if (!role.empty()) ++out.joints_mapped;
    const auto l = DefaultLimitsForRole(role);
    if (!l) continue;
    limits[sk.names[static_cast<std::size_t>(j)]] = {{"flex", {l->min.x, l->max.x}},
                                                     {"abduction", {l->min.y, l->max.y}},
                                                     {"twist", {l->min.z, l->max.z}}};
  }
  const int wrist = sk.Find("wrist"), tip = sk.Find("middle-finger-tip");
  if (wrist >= 0 && tip >= 0) {
    out.hand_length_m = glm::distance(Position(sk, wrist), Position(sk, tip));
  } else {
    glm::vec3 lo(1e30f), hi(-1e30f);
    for (const auto& v : rig.mesh.positions_m) {
      lo = glm::min(lo, v);
      hi = glm::max(hi, v);
    }
    out.hand_length_m = std::max({hi.x - lo.x, hi.y - lo.y, hi.z - lo.z});
  }

  auto vec = [](const glm::vec3& v) {
    // Snapped axes are written as integers (-1, 0, 1), the others to 6 digits.
    nlohmann::ordered_json a = nlohmann::ordered_json::array();
    for (int k = 0; k < 3; ++k) {
      const double x = std::round(static_cast<double>(v[k]) * 1e6) / 1e6;
      if (x == std::round(x))
        a.push_back(static_cast<int>(x));
      else
        a.push_back(x);
    }
    return a;
  };
  nlohmann::ordered_json& d = out.doc;
  d["format"] = "handcast-rig";
  d["version"] = 1;
  d["comment"] = "written by handcast-rig import from " +
                 std::filesystem::path(asset_path).filename().string() + "; " +
                 std::to_string(out.joints_mapped) + " of " + std::to_string(sk.joint_count()) +
                 " joints play WebXR joints";
  d["name"] = std::filesystem::path(asset_path).stem().string();
  d["asset"] = asset_in_json;
  d["weights"] = rig.artist_weights ? "artist" : "heat";
  if (out.axes.one_triple)
    d["axes"] = {{"comment", std::string("from the rig's bone frames (") +
                                 (out.axes.snapped ? "snapped to the joint frames' axes"
                                                   : "not axis-aligned") +
                                 "): twist along the bone, abduction out of the back of the " +
                                 HandSideName(out.side) + " hand"},
                 {"flex", vec(out.axes.axes.flex)},
                 {"abduction", vec(out.axes.axes.abduction)},
                 {"twist", vec(out.axes.axes.twist)}};
  d["limits_deg"] = std::move(limits);
  d["heat"] = {{"c", 1.0}, {"min_weight", 0.01}, {"visibility", true}};
  d["subdiv"] = {{"level", 2}};
  return out;
}

}  // namespace handcast
