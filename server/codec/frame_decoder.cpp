#include "codec/frame_decoder.h"

#include <cstring>
#include <string>
#include <utility>

#include "codec/draco_geometry.h"
#include "codec/meshopt_update.h"

namespace handcast {
namespace {

// Reads `components` floats per point of `att` (any numeric type, any mapping) into `out`.
// False when a point maps outside the attribute's values (a malformed payload).
bool ReadFloats(const draco::PointAttribute& att, std::size_t points, int components, float* out) {
  if (att.num_components() != components) return false;
  if (!att.is_mapping_identity() && att.indices_map_size() < points) return false;
  const std::size_t row = static_cast<std::size_t>(components) * sizeof(float);
  if (att.is_mapping_identity() && att.data_type() == draco::DT_FLOAT32 &&
      att.byte_stride() == static_cast<std::int64_t>(row) && att.byte_offset() == 0 &&
      att.size() >= points && att.buffer() != nullptr &&
      static_cast<std::size_t>(att.buffer()->data_size()) >= points * row) {
    std::memcpy(out, att.buffer()->data(), points * row);  // Draco's usual layout: one copy
    return true;
  }
  for (std::size_t p = 0; p < points; ++p) {
    const draco::AttributeValueIndex v =
        att.mapped_index(draco::PointIndex(static_cast<std::uint32_t>(p)));
    if (v.value() >= att.size()) return false;
    if (!att.ConvertValue<float>(v, static_cast<std::int8_t>(components), out + p * components))
      return false;
  }
  return true;
}

const draco::PointAttribute* Generic1(const draco::PointCloud& g) {
  const draco::PointAttribute* a = g.GetNamedAttribute(draco::GeometryAttribute::GENERIC);
  return a && a->num_components() == 1 ? a : nullptr;
}

}  // namespace

Status DecodeKeyframe(std::span<const std::uint8_t> bytes, DecodedFrame& out,
                      const DecodeLimits& limits) {
  HANDCAST_ASSIGN_OR_RETURN(
      std::unique_ptr<draco::PointCloud> g,
      codec_internal::DecodeGeometry(bytes, true, {limits.max_vertices, limits.max_triangles, 0}));
  const auto& mesh = static_cast<const draco::Mesh&>(*g);
  const std::size_t n = mesh.num_points(), t = mesh.num_faces();
  if (n == 0 || n > limits.max_vertices)
    return ParseError("keyframe: " + std::to_string(n) + " vertices, expected 1.." +
                      std::to_string(limits.max_vertices));
  if (t == 0 || t > limits.max_triangles)
    return ParseError("keyframe: " + std::to_string(t) + " triangles, expected 1.." +
                      std::to_string(limits.max_triangles));
  const draco::PointAttribute* pos = mesh.GetNamedAttribute(draco::GeometryAttribute::POSITION);
  if (!pos || pos->num_components() != 3) return ParseError("keyframe: no 3-component POSITION");
  const draco::PointAttribute* nrm = mesh.GetNamedAttribute(draco::GeometryAttribute::NORMAL);
  if (nrm && nrm->num_components() != 3) return ParseError("keyframe: NORMAL is not 3-component");
  const draco::PointAttribute* cmp = Generic1(mesh);

  DecodedFrame f;
  f.positions_m.resize(n);
  if (!ReadFloats(*pos, n, 3, &f.positions_m[0].x)) return ParseError("keyframe: bad POSITION");
  if (nrm) {
    f.normals.resize(n);
    if (!ReadFloats(*nrm, n, 3, &f.normals[0].x)) return ParseError("keyframe: bad NORMAL");
  }
  if (cmp) {
    f.compression.resize(n);
    if (!ReadFloats(*cmp, n, 1, f.compression.data()))
      return ParseError("keyframe: bad compression attribute");
  }
  f.indices.resize(3 * t);
  for (std::size_t i = 0; i < t; ++i) {
    const draco::Mesh::Face& face = mesh.face(draco::FaceIndex(static_cast<std::uint32_t>(i)));
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t p = face[k].value();
      if (p >= n) return ParseError("keyframe: triangle " + std::to_string(i) + " out of range");
      f.indices[3 * i + k] = p;
    }
  }
  out = std::move(f);
  return Status::Ok();
}

namespace {

const draco::PointAttribute* IntegerDelta(const draco::PointCloud& g, bool* from_previous) {
  for (std::uint32_t id :
       {codec_internal::kDeltaFromPreviousUniqueId, codec_internal::kDeltaFromKeyframeUniqueId}) {
    const draco::PointAttribute* a = g.GetAttributeByUniqueId(id);
    if (a && a->attribute_type() == draco::GeometryAttribute::GENERIC) {
      *from_previous = id == codec_internal::kDeltaFromPreviousUniqueId;
      return a;
    }
  }
  return nullptr;
}

Status DecodePositionsDelta(const draco::PointCloud& g, std::span<glm::vec3> positions_m,
                            std::span<float> compression, bool* has_compression) {
  const std::size_t n = g.num_points();
  if (n == 0) return ParseError("delta frame: no points");
  if (n != positions_m.size())
    return ParseError("delta frame: " + std::to_string(n) + " points, expected " +
                      std::to_string(positions_m.size()) + " (the keyframe's vertex count)");
  if (!compression.empty() && compression.size() != n)
    return ParseError("delta frame: compression output has " + std::to_string(compression.size()) +
                      " values, expected " + std::to_string(n));
  const draco::PointAttribute* pos = g.GetNamedAttribute(draco::GeometryAttribute::POSITION);
  if (!pos || pos->num_components() != 3) return ParseError("delta frame: no 3-component POSITION");
  const draco::PointAttribute* cmp = Generic1(g);
  if (!ReadFloats(*pos, n, 3, &positions_m[0].x)) return ParseError("delta frame: bad POSITION");
  if (cmp && !compression.empty() && !ReadFloats(*cmp, n, 1, compression.data()))
    return ParseError("delta frame: bad compression attribute");
  if (has_compression) *has_compression = cmp != nullptr;
  return Status::Ok();
}

// q = reference + Δq for every vertex and component, into `next`. Wrapping (unsigned)
// arithmetic: a hostile Δq gives garbage, not undefined behaviour.
Status ApplyIntegerDelta(const draco::PointAttribute& att, std::size_t points, int components,
                         std::span<const std::int32_t> reference, std::vector<std::int32_t>& next) {
  if (att.num_components() != components)
    return ParseError("delta frame: " + std::to_string(static_cast<int>(att.num_components())) +
                      " components, expected " + std::to_string(components));
  if (!att.is_mapping_identity() && att.indices_map_size() < points)
    return ParseError("delta frame: bad attribute mapping");
  next.resize(reference.size());
  std::int32_t value[4];
  for (std::size_t p = 0; p < points; ++p) {
    const draco::AttributeValueIndex v =
        att.mapped_index(draco::PointIndex(static_cast<std::uint32_t>(p)));
    if (v.value() >= att.size() ||
        !att.ConvertValue<std::int32_t>(v, static_cast<std::int8_t>(components), value))
      return ParseError("delta frame: bad integer attribute");
    for (int c = 0; c < components; ++c) {
      const std::size_t i = p * static_cast<std::size_t>(components) + static_cast<std::size_t>(c);
      next[i] = static_cast<std::int32_t>(static_cast<std::uint32_t>(reference[i]) +
                                          static_cast<std::uint32_t>(value[c]));
    }
  }
  return Status::Ok();
}

}  // namespace

Status DecodeDelta(std::span<const std::uint8_t> bytes, std::span<glm::vec3> positions_m,
                   std::span<float> compression, bool* has_compression) {
  if (positions_m.empty()) return InvalidArgument("delta frame: no positions to decode into");
  HANDCAST_ASSIGN_OR_RETURN(
      std::unique_ptr<draco::PointCloud> g,
      codec_internal::DecodeGeometry(bytes, false, {positions_m.size(), 0, positions_m.size()}));
  bool from_previous = false;
  if (IntegerDelta(*g, &from_previous))
    return ParseError("delta frame: an integer delta needs the keyframe state (FrameDecoder)");
  return DecodePositionsDelta(*g, positions_m, compression, has_compression);
}

StatusOr<PayloadKind> FrameDecoder::Decode(std::span<const std::uint8_t> bytes,
                                           std::uint64_t sequence) {
  HANDCAST_ASSIGN_OR_RETURN(const PayloadKind kind, DecodeDraco(bytes, sequence));
  rooted_ = false;
  return kind;
}

void FrameDecoder::ShowQuantised() {
  const float range = stream_.box.range_m;
  const codec_internal::GridQuantizer qx(stream_.box.origin_m.x, range, stream_.position_bits),
      qy(stream_.box.origin_m.y, range, stream_.position_bits),
      qz(stream_.box.origin_m.z, range, stream_.position_bits),
      qc(0.0f, 1.0f, stream_.compression_bits);
  const auto c = static_cast<std::size_t>(components_);
  const std::size_t n = frame_.positions_m.size();
  for (std::size_t v = 0; v < n; ++v) {
    const std::int32_t* q = &current_q_[v * c];
    frame_.positions_m[v] = {qx.Dequantize(q[0]), qy.Dequantize(q[1]), qz.Dequantize(q[2])};
    if (c == 4) frame_.compression[v] = qc.Dequantize(q[3]);
  }
}

StatusOr<PayloadKind> FrameDecoder::DecodeMeshopt(std::span<const std::uint8_t> bytes,
                                                  std::uint64_t sequence) {
  if (!has_keyframe_) return ParseError("meshopt update before any keyframe");
  if (!has_stream_) return ParseError("meshopt update: needs the stream's quantisation");
  HANDCAST_ASSIGN_OR_RETURN(const MeshoptUpdateHeader h, ReadMeshoptUpdateHeader(bytes));
  const std::size_t n = frame_.positions_m.size();
  if (h.vertex_count != n)
    return ParseError("meshopt update: " + std::to_string(h.vertex_count) + " vertices, expected " +
                      std::to_string(n) + " (the keyframe's vertex count); need a keyframe");
  if (h.components != components_)
    return ParseError("meshopt update: " + std::to_string(h.components) + " components, expected " +
                      std::to_string(components_) + " (the keyframe's); need a keyframe");
  const std::vector<std::int32_t>* reference = nullptr;
  if (h.reference_sequence == current_sequence_)
    reference = &current_q_;
  else if (h.reference_sequence == keyframe_sequence_)
    reference = &keyframe_q_;
  else
    return ParseError("meshopt update: against frame " + std::to_string(h.reference_sequence) +
                      ", this viewer holds keyframe " + std::to_string(keyframe_sequence_) +
                      " and frame " + std::to_string(current_sequence_) + "; need a keyframe");
  if (fetch_order_.size() != n) fetch_order_ = MeshoptFetchOrder(frame_.indices, n);
  HANDCAST_RETURN_IF_ERROR(ApplyMeshoptUpdate(bytes, h, *reference, components_, fetch_order_,
                                              meshopt_scratch_, next_q_));
  std::swap(current_q_, next_q_);
  current_sequence_ = sequence;
  ShowQuantised();
  return PayloadKind::kDelta;
}

StatusOr<PayloadKind> FrameDecoder::DecodeDraco(std::span<const std::uint8_t> bytes,
                                                std::uint64_t sequence) {
  if (IsMeshoptUpdate(bytes)) return DecodeMeshopt(bytes, sequence);
  draco::DecoderBuffer buffer;
  buffer.Init(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  auto type = draco::Decoder::GetEncodedGeometryType(&buffer);
  if (!type.ok()) return ParseError("frame: not a Draco bitstream");
  if (type.value() == draco::TRIANGULAR_MESH) {
    HANDCAST_RETURN_IF_ERROR(DecodeKeyframe(bytes, scratch_, limits_));
    if (has_stream_) {
      // The integers a client holds for the integer delta formats: Draco's own q.
      const DecodedFrame& k = scratch_;
      const std::size_t n = k.vertex_count();
      const int c = k.compression.empty() ? 3 : 4;
      const float range = stream_.box.range_m;
      const codec_internal::GridQuantizer qx(stream_.box.origin_m.x, range, stream_.position_bits),
          qy(stream_.box.origin_m.y, range, stream_.position_bits),
          qz(stream_.box.origin_m.z, range, stream_.position_bits),
          qc(0.0f, 1.0f, stream_.compression_bits);
      keyframe_q_.resize(n * static_cast<std::size_t>(c));
      for (std::size_t v = 0; v < n; ++v) {
        std::int32_t* q = &keyframe_q_[v * static_cast<std::size_t>(c)];
        q[0] = qx.Requantize(k.positions_m[v].x);
        q[1] = qy.Requantize(k.positions_m[v].y);
        q[2] = qz.Requantize(k.positions_m[v].z);
        if (c == 4) q[3] = qc.Requantize(k.compression[v]);
      }
      current_q_ = keyframe_q_;
      components_ = c;
    }
    std::swap(frame_, scratch_);
    has_keyframe_ = true;
    chain_broken_ = false;
    keyframe_sequence_ = current_sequence_ = sequence;
    fetch_order_.clear();
    return PayloadKind::kKeyframe;
  }
  if (!has_keyframe_) return ParseError("delta frame before any keyframe");
  const std::size_t n = frame_.positions_m.size();
  HANDCAST_ASSIGN_OR_RETURN(std::unique_ptr<draco::PointCloud> g,
                            codec_internal::DecodeGeometry(bytes, false, {n, 0, n}));
  bool from_previous = false;
  if (const draco::PointAttribute* att = IntegerDelta(*g, &from_previous)) {
    if (!has_stream_)
      return ParseError("delta frame: an integer delta needs the stream's quantisation");
    if (g->num_points() != n)
      return ParseError("delta frame: " + std::to_string(g->num_points()) + " points, expected " +
                        std::to_string(n) + " (the keyframe's vertex count)");
    if (from_previous && chain_broken_)
      return ParseError("delta frame: a frame was lost since the last keyframe; need a keyframe");
    const Status s =
        ApplyIntegerDelta(*att, n, components_, from_previous ? current_q_ : keyframe_q_, next_q_);
    if (!s.ok()) {
      if (from_previous) chain_broken_ = true;
      return s;
    }
    std::swap(current_q_, next_q_);
    current_sequence_ = sequence;
    ShowQuantised();
    return PayloadKind::kDelta;
  }
  // Decode into scratch buffers so a bad delta leaves frame_ whole.
  delta_positions_.resize(n);
  delta_compression_.resize(frame_.compression.size());
  bool has_compression = false;
  HANDCAST_RETURN_IF_ERROR(
      DecodePositionsDelta(*g, delta_positions_, delta_compression_, &has_compression));
  std::swap(frame_.positions_m, delta_positions_);
  if (has_compression && !frame_.compression.empty())
    std::swap(frame_.compression, delta_compression_);
  current_sequence_ = sequence;
  return PayloadKind::kDelta;
}

StatusOr<PayloadKind> FrameDecoder::DecodeFramePayload(std::span<const std::uint8_t> payload,
                                                       bool root, std::uint64_t sequence) {
  if (!root) return Decode(payload, sequence);
  HANDCAST_ASSIGN_OR_RETURN(const FrameRoot r, ReadFrameRoot(payload));
  HANDCAST_ASSIGN_OR_RETURN(const PayloadKind kind,
                            DecodeDraco(payload.subspan(kFrameRootBytes), sequence));
  rooted_ = true;
  root_ = r;
  world_.indices = frame_.indices;
  world_.compression = frame_.compression;
  world_.positions_m.resize(frame_.positions_m.size());
  for (std::size_t v = 0; v < frame_.positions_m.size(); ++v)
    world_.positions_m[v] = r.Apply(frame_.positions_m[v]);
  world_.normals.resize(frame_.normals.size());
  for (std::size_t v = 0; v < frame_.normals.size(); ++v)
    world_.normals[v] = r.rotation * frame_.normals[v];
  return kind;
}

}  // namespace handcast
