#include "rig/rig.h"

#include <algorithm>
#include <cmath>

namespace handcast {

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

}  // namespace handcast
