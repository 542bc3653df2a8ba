#include "rig/rig.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <glm/gtc/quaternion.hpp>
#include <glm/mat3x3.hpp>

namespace handcast {

void Rig::SetAxesForEveryJoint(const JointAxes& a) {
  axes = a;
  joint_axes.assign(static_cast<std::size_t>(skeleton.joint_count()), a);
}

Status ValidateSkinWeights(const SkinWeights& w, std::size_t vertex_count, int joint_count) {
  if (w.joints.size() != vertex_count * kMaxInfluences ||
      w.weights.size() != vertex_count * kMaxInfluences)
    return InvalidArgument("skin weights cover " + std::to_string(w.vertex_count()) +
                           " vertices, the mesh has " + std::to_string(vertex_count));
  for (std::size_t v = 0; v < vertex_count; ++v) {
    float sum = 0.0f;
    for (int k = 0; k < kMaxInfluences; ++k) {
      const std::size_t i = v * kMaxInfluences + static_cast<std::size_t>(k);
      if (!std::isfinite(w.weights[i]) || w.weights[i] < 0.0f)
        return InvalidArgument("vertex " + std::to_string(v) +
                               ": weight is negative or not finite");
      if (w.weights[i] > 0.0f && w.joints[i] >= joint_count)
        return InvalidArgument("vertex " + std::to_string(v) + ": joint index " +
                               std::to_string(w.joints[i]) + " out of range (skeleton has " +
                               std::to_string(joint_count) + " joints)");
      sum += w.weights[i];
    }
    if (std::fabs(sum - 1.0f) > 1e-3f)
      return InvalidArgument("vertex " + std::to_string(v) + ": weights sum to " +
                             std::to_string(sum) + ", expected 1");
  }
  return Status::Ok();
}

bool PackInfluences(std::vector<std::pair<int, float>>& c, float min_weight,
                    std::uint16_t* joints_out, float* weights_out) {
  // Merge repeated joints first (an asset may list one joint twice).
  std::sort(c.begin(), c.end());
  std::size_t m = 0;
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (m > 0 && c[m - 1].first == c[i].first)
      c[m - 1].second += c[i].second;
    else
      c[m++] = c[i];
  }
  c.resize(m);
  std::stable_sort(c.begin(), c.end(), [](auto& a, auto& b) { return a.second > b.second; });
  float sum = 0.0f;
  int kept = 0;
  for (const auto& [joint, weight] : c) {
    if (kept == kMaxInfluences || !(weight > min_weight)) break;
    joints_out[kept] = static_cast<std::uint16_t>(joint);
    weights_out[kept] = weight;
    sum += weight;
    ++kept;
  }
  for (int k = kept; k < kMaxInfluences; ++k) {
    joints_out[k] = 0;
    weights_out[k] = 0.0f;
  }
  if (kept == 0 || !(sum > 0.0f)) return false;
  for (int k = 0; k < kept; ++k) weights_out[k] /= sum;
  return true;
}

namespace {

double MaxAbsDifference(const glm::dmat4& a, const glm::dmat4& b) {
  double d = 0.0;
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) d = std::max(d, std::fabs(a[c][r] - b[c][r]));
  return d;
}

}  // namespace

Status ApplySceneTransform(const glm::dmat4& scene, const std::string& label, Rig& rig) {
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r)
      if (!std::isfinite(scene[c][r]))
        return InvalidArgument(label + ": the node transforms are not finite");
  const double det = glm::determinant(glm::dmat3(scene));
  if (!(det > 1e-18))
    return Unsupported(label + ": the scene's transform above the skeleton " +
                       (det < 0.0 ? std::string("mirrors the rig") : std::string("is singular")) +
                       " (determinant " + std::to_string(det) + "); apply it in the asset");
  const double s = std::cbrt(det);
  for (int c = 0; c < 3; ++c)
    if (std::fabs(glm::length(glm::dvec3(scene[c])) - s) > 1e-3 * s) {
      spdlog::warn("{}: the scene scales the rig unevenly (axis lengths {:.4g}, {:.4g}, {:.4g})",
                   label, glm::length(glm::dvec3(scene[0])), glm::length(glm::dvec3(scene[1])),
                   glm::length(glm::dvec3(scene[2])));
      break;
    }
  if (!(MaxAbsDifference(scene, glm::dmat4(1.0)) > 1e-7)) return Status::Ok();
  rig.scene_scale = s;
  Skeleton& sk = rig.skeleton;
  for (std::size_t j = 0; j < sk.bind_world.size(); ++j) {
    const glm::dmat4 b = scene * glm::dmat4(sk.bind_world[j]);
    const glm::dmat3 a(b);
    const double sj = std::cbrt(glm::determinant(a));
    const glm::dquat q = glm::normalize(glm::quat_cast(a / sj));
    sk.bind_world[j] = RigidTransform(glm::quat(q), glm::vec3(glm::dvec3(b[3])));
  }
  sk.inverse_bind.resize(sk.bind_world.size());
  for (std::size_t j = 0; j < sk.bind_world.size(); ++j)
    sk.inverse_bind[j] = glm::inverse(sk.bind_world[j]);
  const glm::dmat3 normal_matrix = glm::transpose(glm::inverse(glm::dmat3(scene)));
  for (auto& p : rig.mesh.positions_m) p = glm::vec3(glm::dvec3(scene * glm::dvec4(p, 1.0)));
  for (auto& n : rig.mesh.normals)
    if (glm::dot(n, n) > 0.0f) n = glm::vec3(normal_matrix * glm::dvec3(n));
  spdlog::info("{}: placed by the scene's nodes above the skeleton (scale {:.6g}{})", label, s,
               std::fabs(s - 0.01) < 1e-6 ? ": centimetres" : "");
  return Status::Ok();
}

StatusOr<SkinWeights> PackSkinWeights(std::vector<std::vector<std::pair<int, float>>>& influences,
                                      bool prune, const std::string& label) {
  SkinWeights w;
  const std::size_t n = influences.size();
  w.joints.resize(n * kMaxInfluences);
  w.weights.resize(n * kMaxInfluences);
  std::size_t pruned = 0;
  for (std::size_t v = 0; v < n; ++v) {
    auto& c = influences[v];
    if (c.size() > static_cast<std::size_t>(kMaxInfluences)) {
      std::size_t nonzero = 0;
      for (auto& p : c) nonzero += p.second > 0.0f;
      if (nonzero > static_cast<std::size_t>(kMaxInfluences)) {
        if (!prune)
          return Unsupported(label + ": vertex " + std::to_string(v) + " has " +
                             std::to_string(nonzero) +
                             " influences, at most 4 are supported (enable pruning)");
        ++pruned;
      }
    }
    if (!PackInfluences(c, 0.0f, &w.joints[v * kMaxInfluences], &w.weights[v * kMaxInfluences]))
      return InvalidArgument(label + ": vertex " + std::to_string(v) +
                             " has no non-zero skin weight");
  }
  if (pruned > 0)
    spdlog::warn("{}: {} vertices had more than 4 influences; kept the 4 largest and renormalised",
                 label, pruned);
  return w;
}

void CompleteVertexNormals(TriangleMesh& mesh) {
  bool need = false;
  for (const auto& n : mesh.normals) need = need || !(glm::dot(n, n) > 0.5f);
  if (need)
    ComputeVertexNormals(mesh.positions_m, mesh.indices, mesh.normals);
  else
    for (auto& n : mesh.normals) n = glm::normalize(n);
}

}  // namespace handcast
