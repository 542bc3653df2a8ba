#include "codec/frame_codec.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <glm/common.hpp>
#include <string>

namespace handcast {
namespace {

bool Finite(const glm::vec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

Status CheckBits(const char* field, int bits, int lo, int hi) {
  if (bits < lo || bits > hi)
    return InvalidArgument(std::string(field) + ": expected " + std::to_string(lo) + ".." +
                           std::to_string(hi) + ", got " + std::to_string(bits));
  return Status::Ok();
}

}  // namespace

QuantizationBox QuantizationBox::RoundedForDraco() const {
  // As draco::Options stores them: SetVector / SetFloat write std::to_string; GetVector reads
  // the origin back with strtof, GetFloat the range with atof.
  QuantizationBox b;
  for (int a = 0; a < 3; ++a)
    b.origin_m[a] = std::strtof(std::to_string(origin_m[a]).c_str(), nullptr);
  b.range_m = static_cast<float>(std::atof(std::to_string(range_m).c_str()));
  return b;
}

bool QuantizationBox::Contains(const glm::vec3& p) const {
  for (int a = 0; a < 3; ++a)
    if (!(p[a] >= origin_m[a] && p[a] <= origin_m[a] + range_m)) return false;
  return true;
}

StatusOr<QuantizationBox> QuantizationBoxAround(std::span<const glm::vec3> positions_m,
                                                float margin_m) {
  if (positions_m.empty()) return InvalidArgument("quantisation box: no positions");
  if (!(margin_m >= 0.0f) || !std::isfinite(margin_m))
    return InvalidArgument("quantisation box: margin_m: expected a finite number >= 0");
  glm::vec3 lo = positions_m[0], hi = positions_m[0];
  for (std::size_t i = 0; i < positions_m.size(); ++i) {
    if (!Finite(positions_m[i]))
      return InvalidArgument("quantisation box: position " + std::to_string(i) + " is not finite");
    lo = glm::min(lo, positions_m[i]);
    hi = glm::max(hi, positions_m[i]);
  }
  const float side = std::max({hi.x - lo.x, hi.y - lo.y, hi.z - lo.z}) + 2.0f * margin_m;
  QuantizationBox box;
  box.range_m = side > 0.0f ? side : 1e-3f;  // one point and no margin: any small cube
  box.origin_m = 0.5f * (lo + hi) - glm::vec3(0.5f * box.range_m);
  box.range_m += 2e-6f;  // rounding to micrometres below must not cut the box
  box.origin_m -= glm::vec3(1e-6f);
  return box.RoundedForDraco();
}

StatusOr<QuantizationBox> QuantizationBoxForReach(const glm::vec3& centre_m, float radius_m) {
  if (!Finite(centre_m)) return InvalidArgument("quantisation box: centre is not finite");
  if (!(radius_m > 0.0f) || !std::isfinite(radius_m))
    return InvalidArgument("quantisation box: radius_m: expected a finite number > 0");
  QuantizationBox box;
  box.origin_m = centre_m - glm::vec3(radius_m + 1e-6f);
  box.range_m = 2.0f * radius_m + 2e-6f;
  return box.RoundedForDraco();
}

void AppendFrameRoot(const FrameRoot& root, std::vector<std::uint8_t>& out) {
  const float v[7] = {root.position_m.x, root.position_m.y, root.position_m.z, root.rotation.x,
                      root.rotation.y,   root.rotation.z,   root.rotation.w};
  for (float f : v) {
    std::uint32_t bits = 0;
    std::memcpy(&bits, &f, 4);
    for (int b = 0; b < 4; ++b) out.push_back(static_cast<std::uint8_t>(bits >> (8 * b)));
  }
}

StatusOr<FrameRoot> ReadFrameRoot(std::span<const std::uint8_t> payload) {
  if (payload.size() < kFrameRootBytes)
    return ParseError("frame root: " + std::to_string(payload.size()) + " bytes, needs " +
                      std::to_string(kFrameRootBytes));
  float v[7];
  for (int i = 0; i < 7; ++i) {
    std::uint32_t bits = 0;
    for (int b = 0; b < 4; ++b)
      bits |= static_cast<std::uint32_t>(payload[static_cast<std::size_t>(4 * i + b)]) << (8 * b);
    std::memcpy(&v[i], &bits, 4);
    if (!std::isfinite(v[i]))
      return ParseError("frame root: value " + std::to_string(i) + " is not a finite number");
  }
  FrameRoot root;
  root.position_m = {v[0], v[1], v[2]};
  root.rotation = glm::quat(v[6], v[3], v[4], v[5]);
  const float n = glm::length(root.rotation);
  if (!(std::fabs(n - 1.0f) <= 1e-3f))
    return ParseError("frame root: rotation norm " + std::to_string(n) + ", expected 1");
  root.rotation = root.rotation / n;
  return root;
}

Status ValidateFrameCodecOptions(const FrameCodecOptions& o) {
  if (!Finite(o.box.origin_m) || !(o.box.range_m >= 1e-4f) || !std::isfinite(o.box.range_m))
    return InvalidArgument("box: expected a finite origin and range_m >= 0.1 mm");
  HANDCAST_RETURN_IF_ERROR(CheckBits("position_bits", o.position_bits, 8, 24));
  HANDCAST_RETURN_IF_ERROR(CheckBits("normal_bits", o.normal_bits, 6, 16));
  HANDCAST_RETURN_IF_ERROR(CheckBits("compression_bits", o.compression_bits, 4, 16));
  HANDCAST_RETURN_IF_ERROR(CheckBits("keyframe_speed", o.keyframe_speed, 0, 10));
  HANDCAST_RETURN_IF_ERROR(CheckBits("delta_speed", o.delta_speed, 0, 10));
  if (o.keyframe_method != KeyframeMethod::kEdgebreaker &&
      o.keyframe_method != KeyframeMethod::kSequential)
    return InvalidArgument("keyframe_method: expected edgebreaker or sequential");
  if (o.delta_format != DeltaFormat::kPositions && o.delta_format != DeltaFormat::kFromPrevious &&
      o.delta_format != DeltaFormat::kFromKeyframe)
    return InvalidArgument("delta_format: expected positions, from_previous or from_keyframe");
  return Status::Ok();
}

}  // namespace handcast
