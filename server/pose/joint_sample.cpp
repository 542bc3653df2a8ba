#include "pose/joint_sample.h"

#include <algorithm>
#include <cmath>
#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>
#include <numbers>

#include "core/json.h"
#include "rig/joint_name_list.h"
#include "rig/webxr_joints.h"

namespace handcast {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

StatusOr<double> FiniteNumber(const nlohmann::json& j, const std::string& field) {
  if (!j.is_number()) return InvalidArgument(field + ": expected a number");
  const double d = j.get<double>();
  if (!std::isfinite(d)) return InvalidArgument(field + ": expected a finite number");
  return d;
}

}  // namespace

JointSample JointSample::Bind(int joint_count) {
  JointSample s;
  s.angles_rad.assign(static_cast<std::size_t>(joint_count), glm::vec3(0.0f));
  return s;
}

StatusOr<JointSample> ParseJointSample(std::string_view text, const Rig& rig,
                                       const SampleParseOptions& options,
                                       SampleParseReport* report) {
  HANDCAST_ASSIGN_OR_RETURN(nlohmann::json doc, ParseJson(text, "sample"));
  return ParseJointSampleJson(doc, rig, options, report);
}

namespace {

// The joint of `sk` nearest to the WebXR joint `name` along its finger: the first the rig has
// below it (toward the tip), else above it (toward the wrist, the wrist excluded). kNoFinger
// when the rig has no joint of that finger at all (the name is then unknown to this rig);
// kTipOnly for a tip of a finger the rig has (a tip carries no motion).
constexpr int kNoFinger = -1, kTipOnly = -2;
int NearestMappedJoint(const Skeleton& sk, std::string_view name) {
  std::vector<std::string_view> chain;  // the finger's joints from the wrist out
  for (std::string_view j = name; !j.empty() && j != "wrist"; j = WebXrParentName(j))
    chain.insert(chain.begin(), j);
  if (chain.empty()) return kNoFinger;
  for (bool grew = true; grew;) {
    grew = false;
    for (std::string_view n : WebXrJointNames())
      if (WebXrParentName(n) == chain.back()) {
        chain.push_back(n);
        grew = true;
        break;
      }
  }
  const auto at =
      static_cast<std::size_t>(std::find(chain.begin(), chain.end(), name) - chain.begin());
  for (std::size_t i = at + 1; i < chain.size(); ++i)
    if (!chain[i].ends_with("-tip"))
      if (const int j = sk.Find(chain[i]); j >= 0) return name.ends_with("-tip") ? kTipOnly : j;
  for (std::size_t i = at; i-- > 0;)
    if (const int j = sk.Find(chain[i]); j >= 0) return name.ends_with("-tip") ? kTipOnly : j;
  return kNoFinger;
}

}  // namespace

StatusOr<JointSample> ParseJointSampleJson(const nlohmann::json& doc, const Rig& rig,
                                           const SampleParseOptions& options,
                                           SampleParseReport* report) {
  if (!doc.is_object()) return InvalidArgument("sample: expected a JSON object");
  const Skeleton& sk = rig.skeleton;
  JointSample s = JointSample::Bind(sk.joint_count());
  for (auto it = doc.begin(); it != doc.end(); ++it)
    if (it.key() != "t" && it.key() != "angles" && it.key() != "root")
      return InvalidArgument("sample: unknown field '" + it.key() + "' (expected t, angles, root)");
  if (doc.contains("t")) {
    HANDCAST_ASSIGN_OR_RETURN(s.t_s, FiniteNumber(doc["t"], "t"));
  }
  if (doc.contains("angles")) {
    const auto& angles = doc["angles"];
    if (!angles.is_object())
      return InvalidArgument("angles: expected an object of joint name -> [flex, abd, twist]");
    std::string unknown;
    // A WebXR joint the rig lacks (most rigs have no finger metacarpals): its angles go to the
    // nearest joint of its finger that the rig has, below it (else above), added after the rest;
    // a tip the rig lacks moves nothing; a finger the rig has no joint of is unknown.
    std::vector<std::pair<int, glm::dvec3>> folded;
    for (auto it = angles.begin(); it != angles.end(); ++it) {
      int j = sk.Find(it.key());
      bool fold = false;
      if (j < 0 && IsWebXrJointName(it.key()) && it.key() != "wrist") {
        j = NearestMappedJoint(sk, it.key());
        if (j == kTipOnly) continue;  // a tip of a finger the rig has: moves nothing
        fold = j >= 0;
      }
      if (j < 0) {
        unknown += (unknown.empty() ? "" : ", ") + ("'" + it.key() + "'");
        continue;
      }
      if (fold) {
        const std::string field = "angles." + it.key();
        const auto& a = it.value();
        if (!a.is_array() || a.empty() || a.size() > 3)
          return InvalidArgument(field + ": expected [flex_deg, abd_deg, twist_deg]");
        glm::dvec3 deg(0.0);
        for (std::size_t k = 0; k < a.size(); ++k) {
          HANDCAST_ASSIGN_OR_RETURN(deg[static_cast<int>(k)],
                                    FiniteNumber(a[k], field + "[" + std::to_string(k) + "]"));
        }
        folded.emplace_back(j, deg);
        continue;
      }
      const std::string field = "angles." + it.key();
      const auto& a = it.value();
      if (!a.is_array() || a.empty() || a.size() > 3)
        return InvalidArgument(field + ": expected [flex_deg, abd_deg, twist_deg]");
      const JointLimitsDeg& lim =
          rig.limits.empty() ? JointLimitsDeg{} : rig.limits[static_cast<std::size_t>(j)];
      for (std::size_t k = 0; k < a.size(); ++k) {
        HANDCAST_ASSIGN_OR_RETURN(double deg,
                                  FiniteNumber(a[k], field + "[" + std::to_string(k) + "]"));
        const double lo = lim.min[static_cast<int>(k)], hi = lim.max[static_cast<int>(k)];
        if (deg < lo || deg > hi) {
          if (!options.clamp_to_limits)
            return InvalidArgument(field + "[" + std::to_string(k) + "]: " + std::to_string(deg) +
                                   " deg is outside the rig's limits [" + std::to_string(lo) +
                                   ", " + std::to_string(hi) + "]");
          deg = std::clamp(deg, lo, hi);
          if (report) ++report->clamped;
        }
        s.angles_rad[static_cast<std::size_t>(j)][static_cast<int>(k)] =
            static_cast<float>(deg * kDegToRad);
      }
    }
    if (!unknown.empty())
      return NotFound("angles: unknown joint " + unknown + " for rig '" + rig.name +
                      "' (its joints: " + JointNameList(sk) + ")");
    for (const auto& [j, deg] : folded) {
      const JointLimitsDeg& lim =
          rig.limits.empty() ? JointLimitsDeg{} : rig.limits[static_cast<std::size_t>(j)];
      glm::vec3& out = s.angles_rad[static_cast<std::size_t>(j)];
      for (int k = 0; k < 3; ++k) {
        double sum = out[k] / kDegToRad + deg[k];
        const double lo = lim.min[k], hi = lim.max[k];
        if (sum < lo || sum > hi) {
          if (!options.clamp_to_limits)
            return InvalidArgument("angles." + sk.names[static_cast<std::size_t>(j)] + "[" +
                                   std::to_string(k) + "]: " + std::to_string(sum) +
                                   " deg with the angles of a WebXR joint the rig lacks is "
                                   "outside the rig's limits [" +
                                   std::to_string(lo) + ", " + std::to_string(hi) + "]");
          sum = std::clamp(sum, lo, hi);
          if (report) ++report->clamped;
        }
        out[k] = static_cast<float>(sum * kDegToRad);
      }
    }
  }
  if (doc.contains("root")) {
    const auto& root = doc["root"];
    if (!root.is_object())
      return InvalidArgument("root: expected {\"position\": [x,y,z], \"rotation\": [x,y,z,w]}");
    for (auto it = root.begin(); it != root.end(); ++it)
      if (it.key() != "position" && it.key() != "rotation")
        return InvalidArgument("root: unknown field '" + it.key() + "'");
    if (root.contains("position")) {
      const auto& p = root["position"];
      if (!p.is_array() || p.size() != 3)
        return InvalidArgument("root.position: expected [x, y, z] in metres");
      for (int k = 0; k < 3; ++k) {
        HANDCAST_ASSIGN_OR_RETURN(double v,
                                  FiniteNumber(p[static_cast<std::size_t>(k)],
                                               "root.position[" + std::to_string(k) + "]"));
        s.root_position_m[k] = static_cast<float>(v);
      }
    }
    if (root.contains("rotation")) {
      const auto& r = root["rotation"];
      if (!r.is_array() || r.size() != 4)
        return InvalidArgument("root.rotation: expected a quaternion [x, y, z, w]");
      double q[4];
      for (int k = 0; k < 4; ++k) {
        HANDCAST_ASSIGN_OR_RETURN(q[k], FiniteNumber(r[static_cast<std::size_t>(k)],
                                                     "root.rotation[" + std::to_string(k) + "]"));
      }
      const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
      if (!(norm > 1e-6) || !std::isfinite(norm))
        return InvalidArgument("root.rotation: expected a non-zero quaternion");
      s.root_rotation = glm::quat(static_cast<float>(q[3] / norm), static_cast<float>(q[0] / norm),
                                  static_cast<float>(q[1] / norm), static_cast<float>(q[2] / norm));
    }
  }
  return s;
}

nlohmann::json JointSampleToJson(const JointSample& sample, const Skeleton& skeleton) {
  nlohmann::json angles = nlohmann::json::object();
  for (int j = 0; j < skeleton.joint_count() && j < static_cast<int>(sample.angles_rad.size());
       ++j) {
    const glm::vec3 a = sample.angles_rad[static_cast<std::size_t>(j)];
    if (a == glm::vec3(0.0f)) continue;
    // WebXR names are the samples' vocabulary: a mapped joint is written by its role.
    const auto ju = static_cast<std::size_t>(j);
    const bool role = ju < skeleton.roles.size() && !skeleton.roles[ju].empty();
    angles[role ? skeleton.roles[ju] : skeleton.names[ju]] = {a.x / kDegToRad, a.y / kDegToRad,
                                                              a.z / kDegToRad};
  }
  nlohmann::json out = {{"t", sample.t_s}, {"angles", angles}};
  const glm::quat& q = sample.root_rotation;
  if (sample.root_position_m != glm::vec3(0.0f) || q != glm::quat(1, 0, 0, 0))
    out["root"] = {{"position",
                    {sample.root_position_m.x, sample.root_position_m.y, sample.root_position_m.z}},
                   {"rotation", {q.x, q.y, q.z, q.w}}};
  return out;
}

float ClampAngleToLimit(double rad, float lo_deg, float hi_deg, int* clamped) {
  const double lo = lo_deg * kDegToRad, hi = hi_deg * kDegToRad;
  if (rad < lo || rad > hi) {
    rad = std::clamp(rad, lo, hi);
    if (clamped) ++*clamped;
  }
  float f = static_cast<float>(rad);
  while (static_cast<double>(f) / kDegToRad > hi_deg) f = std::nextafter(f, -1e9f);
  while (static_cast<double>(f) / kDegToRad < lo_deg) f = std::nextafter(f, 1e9f);
  return f;
}

}  // namespace handcast
