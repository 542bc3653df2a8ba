// Internal to server/codec: the few Draco calls the encoder and the decoder share (attribute
// layout, unique ids, error conversion). Not installed with the module's public headers; nothing
// outside server/codec includes it.
#pragma once

#include <draco/compression/decode.h>
#include <draco/core/status.h>
#include <draco/mesh/mesh.h>
#include <draco/point_cloud/point_cloud.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "core/status.h"

namespace handcast::codec_internal {

// Unique ids written into every payload, so a client may also find attributes by id (DRACOLoader
// finds them by type: POSITION, NORMAL, and GENERIC for the compression scalar).
inline constexpr std::uint32_t kPositionUniqueId = 0;
inline constexpr std::uint32_t kNormalUniqueId = 1;
inline constexpr std::uint32_t kCompressionUniqueId = 2;
inline constexpr std::uint32_t kDeltaFromPreviousUniqueId = 3;
inline constexpr std::uint32_t kDeltaFromKeyframeUniqueId = 4;

// Adds an attribute with identity mapping and `value_count` zeroed values; returns its id.
int AddAttribute(draco::PointCloud& geometry, draco::GeometryAttribute::Type type,
                 draco::DataType data_type, int components, std::size_t value_count,
                 std::uint32_t unique_id);

// Writable values of an identity-mapped attribute made by AddAttribute.
template <typename T>
T* AttributeValues(draco::PointCloud& geometry, int attribute_id) {
  return reinterpret_cast<T*>(
      geometry.attribute(attribute_id)->GetAddress(draco::AttributeValueIndex(0)));
}

// Draco's quantisation with an explicit origin and range (core/quantization_utils.h and
// AttributeQuantizationTransform), bit for bit: the integer formats carry Draco's own q.
class GridQuantizer {
 public:
  GridQuantizer(float origin, float range, int bits)
      : origin_(origin),
        inverse_delta_(static_cast<float>((1 << bits) - 1) / range),
        delta_(range / static_cast<float>((1 << bits) - 1)) {}
  // `v` must already be inside [origin, origin + range]. Draco computes
  // floor((v − origin) · inverse + 0.5); the argument is ≥ 0.5 there, where floor is the
  // truncating conversion, bit for bit, and the conversion is a single instruction where
  // std::floor is a libm call on baseline x86-64 (no SSE4.1), which showed in the profile of a
  // delta frame's encode (docs/performance.md).
  std::int32_t Quantize(float v) const {
    return static_cast<std::int32_t>((v - origin_) * inverse_delta_ + 0.5f);
  }
  float Dequantize(std::int32_t q) const { return static_cast<float>(q) * delta_ + origin_; }
  // The q of a value Draco dequantised (exact: the value is within float rounding of a step).
  // Values no grid point can give (a hostile keyframe: NaN, far outside) map to 0.
  std::int32_t Requantize(float decoded) const {
    const float t = (decoded - origin_) * inverse_delta_;
    if (!(t > -1e9f && t < 1e9f)) return 0;
    return static_cast<std::int32_t>(std::lround(t));
  }

 private:
  float origin_, inverse_delta_, delta_;
};

Status FromDraco(const draco::Status& status, const std::string& what);

// What a payload may claim before Draco sees it. Draco allocates from the counts in the bytes
// (num_points, num_faces, components) before it finds out that the data behind them is missing:
// a few corrupted bytes asked it for gigabytes in our tests. So the header is read here first.
struct GeometryLimits {
  std::size_t max_points = 0;
  std::size_t max_faces = 0;
  std::size_t exact_points = 0;  // > 0: a point cloud must have exactly this many points
};

// Reads the Draco header of `bytes` (and a point cloud's attribute descriptors) and refuses,
// with ParseError, anything our encoder does not write or that claims more than `limits`:
// bitstream versions below 2.2, metadata, kd-tree point clouds, more than 4 attributes or 4
// components, counts above the limits, or a mesh claiming more than 32 vertices per byte.
Status CheckHeader(std::span<const std::uint8_t> bytes, bool want_mesh,
                   const GeometryLimits& limits);

// CheckHeader, then decodes `bytes` as one geometry of the expected type (a mesh when
// `want_mesh`, else a point cloud); ParseError for anything else or for bytes Draco refuses.
StatusOr<std::unique_ptr<draco::PointCloud>> DecodeGeometry(std::span<const std::uint8_t> bytes,
                                                            bool want_mesh,
                                                            const GeometryLimits& limits);

}  // namespace handcast::codec_internal
