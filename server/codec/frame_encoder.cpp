#include "codec/frame_encoder.h"

#include <draco/compression/config/compression_shared.h>
#include <draco/compression/expert_encode.h>
#include <draco/core/encoder_buffer.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "codec/draco_geometry.h"
#include "codec/meshopt_update.h"

namespace handcast {

using codec_internal::AddAttribute;
using codec_internal::AttributeValues;
using codec_internal::FromDraco;

struct FrameEncoder::Draco {
  draco::Mesh mesh;  // the keyframe: faces set once, attribute values rewritten per keyframe
  int mesh_position = -1, mesh_normal = -1, mesh_compression = -1;
  std::unique_ptr<draco::ExpertEncoder> keyframe_encoder;

  draco::PointCloud cloud;  // the delta frame, in keyframe order
  int cloud_position = -1, cloud_compression = -1;
  std::unique_ptr<draco::ExpertEncoder> delta_encoder;

  draco::EncoderBuffer buffer;  // shared by both; cleared (capacity kept) before each encode
};

namespace {

constexpr std::size_t kMaxVertices = std::size_t{1} << 28;

void ConfigureKeyframeEncoder(draco::ExpertEncoder& e, const FrameCodecOptions& o, int position,
                              int normal, int compression) {
  e.SetSpeedOptions(o.keyframe_speed, o.keyframe_speed);
  // Explicit: at speed 10 Draco would otherwise pick sequential encoding by itself.
  e.SetEncodingMethod(o.keyframe_method == KeyframeMethod::kEdgebreaker
                          ? draco::MESH_EDGEBREAKER_ENCODING
                          : draco::MESH_SEQUENTIAL_ENCODING);
  e.SetAttributeExplicitQuantization(position, o.position_bits, 3, &o.box.origin_m.x,
                                     o.box.range_m);
  if (normal >= 0) e.SetAttributeQuantization(normal, o.normal_bits);
  if (compression >= 0) {
    const float zero = 0.0f;
    e.SetAttributeExplicitQuantization(compression, o.compression_bits, 1, &zero, 1.0f);
  }
}

// Clamps into [lo, hi] per axis (NaN to lo); true when anything moved. Written as selects, not
// branches, so the per-vertex loops of a delta frame stay branch-free.
inline bool ClampInto(const glm::vec3& p, const glm::vec3& lo, const glm::vec3& hi, float* out) {
  bool clamped = false;
  for (int a = 0; a < 3; ++a) {
    const float v = p[a];
    const float c = v >= lo[a] ? (v <= hi[a] ? v : hi[a]) : lo[a];  // NaN fails v >= lo
    clamped = clamped || !(c == v);
    out[a] = c;
  }
  return clamped;
}

inline float ClampUnit(float v) { return v >= 0.0f ? (v <= 1.0f ? v : 1.0f) : 0.0f; }

inline void SafeNormal(const glm::vec3& n, float* out) {
  const float len2 = n.x * n.x + n.y * n.y + n.z * n.z;
  // Draco's octahedral transform divides by |x|+|y|+|z|: a zero or NaN normal must not reach it.
  if (!(len2 > 1e-24f) || !std::isfinite(len2)) {
    out[0] = 0.0f, out[1] = 0.0f, out[2] = 1.0f;
    return;
  }
  out[0] = n.x, out[1] = n.y, out[2] = n.z;
}

Status CheckSize(const char* what, std::size_t got, std::size_t want) {
  if (got == want) return Status::Ok();
  return InvalidArgument(std::string(what) + ": expected " + std::to_string(want) +
                         " values, got " + std::to_string(got));
}

}  // namespace

FrameEncoder::FrameEncoder() = default;
FrameEncoder::FrameEncoder(FrameEncoder&&) noexcept = default;
FrameEncoder& FrameEncoder::operator=(FrameEncoder&&) noexcept = default;
FrameEncoder::~FrameEncoder() = default;

StatusOr<FrameEncoder> FrameEncoder::Create(const FrameCodecOptions& options,
                                            std::span<const std::uint32_t> indices,
                                            std::size_t vertex_count) {
  HANDCAST_RETURN_IF_ERROR(ValidateFrameCodecOptions(options));
  if (vertex_count == 0 || vertex_count > kMaxVertices)
    return InvalidArgument("vertex_count: expected 1.." + std::to_string(kMaxVertices) + ", got " +
                           std::to_string(vertex_count));
  if (indices.empty() || indices.size() % 3 != 0)
    return InvalidArgument("indices: expected a positive multiple of 3, got " +
                           std::to_string(indices.size()));
  for (std::size_t i = 0; i < indices.size(); ++i)
    if (indices[i] >= vertex_count)
      return InvalidArgument("indices[" + std::to_string(i) + "] = " + std::to_string(indices[i]) +
                             ": expected < vertex_count " + std::to_string(vertex_count));

  FrameEncoder enc;
  enc.options_ = options;
  enc.options_.box = options.box.RoundedForDraco();  // the grid Draco will use, exactly
  enc.source_vertex_count_ = vertex_count;
  enc.triangle_count_ = indices.size() / 3;
  enc.draco_ = std::make_unique<Draco>();
  Draco& d = *enc.draco_;

  // The keyframe mesh: every attribute identity-mapped (one value per point), so Draco sees
  // no attribute seams and one connectivity for all of them.
  const auto n = static_cast<draco::PointIndex::ValueType>(vertex_count);
  d.mesh.set_num_points(n);
  d.mesh.SetNumFaces(enc.triangle_count_);
  for (std::size_t f = 0; f < enc.triangle_count_; ++f)
    d.mesh.SetFace(draco::FaceIndex(static_cast<std::uint32_t>(f)),
                   {draco::PointIndex(indices[3 * f]), draco::PointIndex(indices[3 * f + 1]),
                    draco::PointIndex(indices[3 * f + 2])});
  d.mesh_position = AddAttribute(d.mesh, draco::GeometryAttribute::POSITION, draco::DT_FLOAT32, 3,
                                 vertex_count, codec_internal::kPositionUniqueId);
  if (options.normals) {
    d.mesh_normal = AddAttribute(d.mesh, draco::GeometryAttribute::NORMAL, draco::DT_FLOAT32, 3,
                                 vertex_count, codec_internal::kNormalUniqueId);
    float* nrm = AttributeValues<float>(d.mesh, d.mesh_normal);
    for (std::size_t v = 0; v < vertex_count; ++v) nrm[3 * v + 2] = 1.0f;
  }
  if (options.compression)
    d.mesh_compression = AddAttribute(d.mesh, draco::GeometryAttribute::GENERIC, draco::DT_FLOAT32,
                                      1, vertex_count, codec_internal::kCompressionUniqueId);
  // Probe: the same mesh, attributes and encoder settings, with each vertex's source index
  // written into its position (10 bits per axis, quantised losslessly on [0, 1023]); decoded
  // once, the positions give the keyframe order. Only the attribute set and the connectivity
  // decide Draco's order (an extra attribute would change it at speeds below 6), never the
  // values, so every later keyframe decodes in this order.
  {
    float* pos = AttributeValues<float>(d.mesh, d.mesh_position);
    for (std::size_t v = 0; v < vertex_count; ++v) {
      pos[3 * v + 0] = static_cast<float>(v & 1023u);
      pos[3 * v + 1] = static_cast<float>((v >> 10) & 1023u);
      pos[3 * v + 2] = static_cast<float>(v >> 20);
    }
    draco::ExpertEncoder probe_encoder(d.mesh);
    ConfigureKeyframeEncoder(probe_encoder, enc.options_, d.mesh_position, d.mesh_normal,
                             d.mesh_compression);
    const float zero[3] = {0.0f, 0.0f, 0.0f};
    probe_encoder.SetAttributeExplicitQuantization(d.mesh_position, 10, 3, zero, 1023.0f);
    HANDCAST_RETURN_IF_ERROR(FromDraco(probe_encoder.EncodeToBuffer(&d.buffer), "probe keyframe"));
    auto decoded = codec_internal::DecodeGeometry(
        {reinterpret_cast<const std::uint8_t*>(d.buffer.data()), d.buffer.size()}, true,
        {3 * enc.triangle_count_, enc.triangle_count_, 0});
    d.buffer.Clear();
    if (!decoded.ok()) return Internal("probe keyframe: " + decoded.status().message());
    const draco::PointCloud& g = **decoded;
    const draco::PointAttribute* att = g.GetNamedAttribute(draco::GeometryAttribute::POSITION);
    if (!att || att->num_components() != 3) return Internal("probe keyframe: no positions decoded");
    if (options.meshopt_updates) {
      // The fetch order from the keyframe's triangles as a client decodes them.
      const auto& mesh = static_cast<const draco::Mesh&>(g);
      std::vector<std::uint32_t> decoded_indices(3 * mesh.num_faces());
      for (std::uint32_t f = 0; f < mesh.num_faces(); ++f)
        for (int k = 0; k < 3; ++k)
          decoded_indices[3 * f + static_cast<std::uint32_t>(k)] =
              mesh.face(draco::FaceIndex(f))[k].value();
      enc.fetch_order_ = std::make_shared<const std::vector<std::uint32_t>>(
          MeshoptFetchOrder(decoded_indices, g.num_points()));
    }
    enc.decoded_to_source_.resize(g.num_points());
    for (draco::PointIndex p(0); p < g.num_points(); ++p) {
      float xyz[3];
      if (!att->ConvertValue<float>(att->mapped_index(p), 3, xyz))
        return Internal("probe keyframe: decoded point " + std::to_string(p.value()) +
                        " unreadable");
      const auto s = static_cast<std::size_t>(std::lround(xyz[0])) +
                     (static_cast<std::size_t>(std::lround(xyz[1])) << 10) +
                     (static_cast<std::size_t>(std::lround(xyz[2])) << 20);
      if (s >= vertex_count)
        return Internal("probe keyframe: decoded point " + std::to_string(p.value()) +
                        " has no valid source index");
      enc.decoded_to_source_[p.value()] = static_cast<std::uint32_t>(s);
    }
  }
  if (enc.decoded_to_source_.empty()) return Internal("probe keyframe: no vertex decoded");

  d.keyframe_encoder = std::make_unique<draco::ExpertEncoder>(d.mesh);
  ConfigureKeyframeEncoder(*d.keyframe_encoder, enc.options_, d.mesh_position, d.mesh_normal,
                           d.mesh_compression);

  // The delta point cloud, in keyframe order: positions (and the compression scalar) as floats,
  // or one integer attribute with the quantised changes.
  const std::size_t m = enc.decoded_to_source_.size();
  if (options.meshopt_updates) {
    enc.delta_components_ = options.compression ? 4 : 3;
    enc.meshopt_value_bytes_ = MeshoptValueBytes(options.position_bits, options.compression_bits);
    const std::size_t values = m * static_cast<std::size_t>(enc.delta_components_);
    enc.keyframe_q_.resize(values);
    enc.previous_q_.resize(values);
    enc.current_q_.resize(values);
  }
  d.cloud.set_num_points(static_cast<draco::PointIndex::ValueType>(m));
  if (options.delta_format == DeltaFormat::kPositions) {
    d.cloud_position = AddAttribute(d.cloud, draco::GeometryAttribute::POSITION, draco::DT_FLOAT32,
                                    3, m, codec_internal::kPositionUniqueId);
    if (options.compression)
      d.cloud_compression =
          AddAttribute(d.cloud, draco::GeometryAttribute::GENERIC, draco::DT_FLOAT32, 1, m,
                       codec_internal::kCompressionUniqueId);
  } else {
    enc.delta_components_ = options.compression ? 4 : 3;
    d.cloud_position = AddAttribute(d.cloud, draco::GeometryAttribute::GENERIC, draco::DT_INT32,
                                    enc.delta_components_, m,
                                    options.delta_format == DeltaFormat::kFromPrevious
                                        ? codec_internal::kDeltaFromPreviousUniqueId
                                        : codec_internal::kDeltaFromKeyframeUniqueId);
    const std::size_t values = m * static_cast<std::size_t>(enc.delta_components_);
    enc.keyframe_q_.resize(values);
    enc.previous_q_.resize(values);
    enc.current_q_.resize(values);
  }
  d.delta_encoder = std::make_unique<draco::ExpertEncoder>(d.cloud);
  draco::ExpertEncoder& de = *d.delta_encoder;
  de.SetSpeedOptions(options.delta_speed, options.delta_speed);
  de.SetEncodingMethod(draco::POINT_CLOUD_SEQUENTIAL_ENCODING);  // kd-tree would reorder
  if (options.delta_format == DeltaFormat::kPositions) {
    de.SetAttributeExplicitQuantization(d.cloud_position, options.position_bits, 3,
                                        &enc.options_.box.origin_m.x, enc.options_.box.range_m);
    if (d.cloud_compression >= 0) {
      const float zero = 0.0f;
      de.SetAttributeExplicitQuantization(d.cloud_compression, options.compression_bits, 1, &zero,
                                          1.0f);
    }
  } else if (!options.delta_prediction) {
    HANDCAST_RETURN_IF_ERROR(FromDraco(
        de.SetAttributePredictionScheme(d.cloud_position, draco::PREDICTION_NONE), "delta frame"));
  }
  return enc;
}

Status FrameEncoder::EncodeKeyframe(std::span<const glm::vec3> positions_m,
                                    std::span<const glm::vec3> normals,
                                    std::span<const float> compression,
                                    std::vector<std::uint8_t>& out, std::uint64_t sequence) {
  HANDCAST_RETURN_IF_ERROR(CheckSize("positions_m", positions_m.size(), source_vertex_count_));
  HANDCAST_RETURN_IF_ERROR(
      CheckSize("normals", normals.size(), options_.normals ? source_vertex_count_ : 0));
  HANDCAST_RETURN_IF_ERROR(CheckSize("compression", compression.size(),
                                     options_.compression ? source_vertex_count_ : 0));
  Draco& d = *draco_;
  const glm::vec3 lo = options_.box.origin_m, hi = lo + glm::vec3(options_.box.range_m);
  float* pos = AttributeValues<float>(d.mesh, d.mesh_position);
  std::size_t clamped = 0;
  for (std::size_t v = 0; v < source_vertex_count_; ++v)
    clamped += ClampInto(positions_m[v], lo, hi, pos + 3 * v) ? 1 : 0;
  last_clamped_count_ = clamped;
  if (d.mesh_normal >= 0) {
    float* nrm = AttributeValues<float>(d.mesh, d.mesh_normal);
    for (std::size_t v = 0; v < source_vertex_count_; ++v) SafeNormal(normals[v], nrm + 3 * v);
  }
  if (d.mesh_compression >= 0) {
    float* c = AttributeValues<float>(d.mesh, d.mesh_compression);
    for (std::size_t v = 0; v < source_vertex_count_; ++v) c[v] = ClampUnit(compression[v]);
  }
  d.buffer.Clear();
  HANDCAST_RETURN_IF_ERROR(FromDraco(d.keyframe_encoder->EncodeToBuffer(&d.buffer), "keyframe"));
  const auto* bytes = reinterpret_cast<const std::uint8_t*>(d.buffer.data());
  out.assign(bytes, bytes + d.buffer.size());
  if (delta_components_ > 0) {
    // What a client holds after decoding this keyframe: Draco's q of every value.
    Quantize(positions_m, compression, keyframe_q_);
    std::copy(keyframe_q_.begin(), keyframe_q_.end(), previous_q_.begin());
    has_keyframe_ = true;
  }
  if (options_.meshopt_updates) {
    meshopt_keyframe_q_ = std::make_shared<const std::vector<std::int32_t>>(keyframe_q_);
    meshopt_previous_q_ = meshopt_keyframe_q_;
    keyframe_sequence_ = meshopt_previous_sequence_ = sequence;
    meshopt_last_was_update_ = false;
  }
  return Status::Ok();
}

Status FrameEncoder::EncodeDelta(std::span<const glm::vec3> positions_m,
                                 std::span<const float> compression,
                                 std::vector<std::uint8_t>& out) {
  HANDCAST_RETURN_IF_ERROR(CheckSize("positions_m", positions_m.size(), source_vertex_count_));
  HANDCAST_RETURN_IF_ERROR(CheckSize("compression", compression.size(),
                                     options_.compression ? source_vertex_count_ : 0));
  Draco& d = *draco_;
  if (options_.delta_format != DeltaFormat::kPositions) {
    if (!has_keyframe_)
      return InvalidArgument("delta frame: the integer delta formats need a keyframe first");
    last_clamped_count_ = Quantize(positions_m, compression, current_q_);
    const std::vector<std::int32_t>& reference =
        options_.delta_format == DeltaFormat::kFromPrevious ? previous_q_ : keyframe_q_;
    std::int32_t* delta = AttributeValues<std::int32_t>(d.cloud, d.cloud_position);
    for (std::size_t i = 0; i < current_q_.size(); ++i) delta[i] = current_q_[i] - reference[i];
    if (options_.delta_format == DeltaFormat::kFromPrevious) std::swap(previous_q_, current_q_);
  } else {
    const glm::vec3 lo = options_.box.origin_m, hi = lo + glm::vec3(options_.box.range_m);
    float* pos = AttributeValues<float>(d.cloud, d.cloud_position);
    const std::size_t m = decoded_to_source_.size();
    std::size_t clamped = 0;
    for (std::size_t i = 0; i < m; ++i)
      clamped += ClampInto(positions_m[decoded_to_source_[i]], lo, hi, pos + 3 * i) ? 1 : 0;
    last_clamped_count_ = clamped;
    if (d.cloud_compression >= 0) {
      float* c = AttributeValues<float>(d.cloud, d.cloud_compression);
      for (std::size_t i = 0; i < m; ++i) c[i] = ClampUnit(compression[decoded_to_source_[i]]);
    }
  }
  d.buffer.Clear();
  HANDCAST_RETURN_IF_ERROR(FromDraco(d.delta_encoder->EncodeToBuffer(&d.buffer), "delta frame"));
  const auto* bytes = reinterpret_cast<const std::uint8_t*>(d.buffer.data());
  out.assign(bytes, bytes + d.buffer.size());
  return Status::Ok();
}

Status FrameEncoder::EncodeMeshoptUpdate(std::span<const glm::vec3> positions_m,
                                         std::span<const float> compression,
                                         std::vector<std::uint8_t>& out, std::uint64_t sequence) {
  HANDCAST_RETURN_IF_ERROR(CheckSize("positions_m", positions_m.size(), source_vertex_count_));
  HANDCAST_RETURN_IF_ERROR(CheckSize("compression", compression.size(),
                                     options_.compression ? source_vertex_count_ : 0));
  if (!options_.meshopt_updates)
    return InvalidArgument("meshopt update: the encoder was made without meshopt_updates");
  if (!has_keyframe_) return InvalidArgument("meshopt update: needs a keyframe first");
  // A buffer no snapshot holds (LastMeshoptFromKeyframe): reused, else a new one.
  if (!meshopt_current_q_ || meshopt_current_q_.use_count() > 1)
    meshopt_current_q_ = std::make_shared<std::vector<std::int32_t>>(keyframe_q_.size());
  last_clamped_count_ = Quantize(positions_m, compression, *meshopt_current_q_);
  HANDCAST_RETURN_IF_ERROR(WriteMeshoptUpdate(
      *meshopt_current_q_, *meshopt_previous_q_, delta_components_, meshopt_value_bytes_,
      *fetch_order_, meshopt_previous_sequence_, meshopt_scratch_, out));
  meshopt_reference_ = meshopt_previous_sequence_;
  // This frame becomes the reference; the old one's buffer is reused next time if free.
  std::shared_ptr<const std::vector<std::int32_t>> done = std::move(meshopt_current_q_);
  if (meshopt_previous_q_ != meshopt_keyframe_q_)
    meshopt_current_q_ = std::const_pointer_cast<std::vector<std::int32_t>>(meshopt_previous_q_);
  meshopt_previous_q_ = std::move(done);
  meshopt_previous_sequence_ = sequence;
  meshopt_last_was_update_ = true;
  return Status::Ok();
}

FrameEncoder::MeshoptFromKeyframe FrameEncoder::LastMeshoptFromKeyframe() const {
  MeshoptFromKeyframe m;
  if (!meshopt_last_was_update_) return m;
  m.current_ = meshopt_previous_q_;
  m.keyframe_ = meshopt_keyframe_q_;
  m.order_ = fetch_order_;
  m.components_ = delta_components_;
  m.value_bytes_ = meshopt_value_bytes_;
  m.keyframe_sequence_ = keyframe_sequence_;
  return m;
}

Status FrameEncoder::MeshoptFromKeyframe::Write(std::vector<std::uint8_t>& out) const {
  if (!current_ || !keyframe_ || !order_)
    return InvalidArgument("meshopt update against the keyframe: no meshopt update to write");
  std::vector<std::uint8_t> scratch;
  return WriteMeshoptUpdate(*current_, *keyframe_, components_, value_bytes_, *order_,
                            keyframe_sequence_, scratch, out);
}

std::size_t FrameEncoder::Quantize(std::span<const glm::vec3> positions_m,
                                   std::span<const float> compression,
                                   std::vector<std::int32_t>& q) const {
  const glm::vec3 lo = options_.box.origin_m, hi = lo + glm::vec3(options_.box.range_m);
  const codec_internal::GridQuantizer qx(lo.x, options_.box.range_m, options_.position_bits),
      qy(lo.y, options_.box.range_m, options_.position_bits),
      qz(lo.z, options_.box.range_m, options_.position_bits),
      qc(0.0f, 1.0f, options_.compression_bits);
  const auto c = static_cast<std::size_t>(delta_components_);
  std::size_t clamped = 0;
  for (std::size_t i = 0; i < decoded_to_source_.size(); ++i) {
    const std::uint32_t s = decoded_to_source_[i];
    float p[3];
    clamped += ClampInto(positions_m[s], lo, hi, p) ? 1 : 0;
    std::int32_t* out = &q[i * c];
    out[0] = qx.Quantize(p[0]);
    out[1] = qy.Quantize(p[1]);
    out[2] = qz.Quantize(p[2]);
    if (c == 4) out[3] = qc.Quantize(ClampUnit(compression[s]));
  }
  return clamped;
}

}  // namespace handcast
