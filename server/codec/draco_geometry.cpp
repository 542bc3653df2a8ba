#include "codec/draco_geometry.h"

#include <draco/core/decoder_buffer.h>

#include <utility>

namespace handcast::codec_internal {

int AddAttribute(draco::PointCloud& geometry, draco::GeometryAttribute::Type type,
                 draco::DataType data_type, int components, std::size_t value_count,
                 std::uint32_t unique_id) {
  auto attribute = std::make_unique<draco::PointAttribute>();
  attribute->Init(type, static_cast<std::int8_t>(components), data_type, false, value_count);
  const int id = geometry.AddAttribute(std::move(attribute));
  geometry.attribute(id)->set_unique_id(unique_id);
  return id;
}

Status FromDraco(const draco::Status& status, const std::string& what) {
  if (status.ok()) return Status::Ok();
  return Internal(what + ": draco: " + status.error_msg_string());
}

namespace {

// A cursor over the payload that never reads past its end.
class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> bytes) : bytes_(bytes) {}
  bool Byte(std::uint8_t* out) {
    if (pos_ >= bytes_.size()) return false;
    *out = bytes_[pos_++];
    return true;
  }
  bool Skip(std::size_t n) {
    if (bytes_.size() - pos_ < n) return false;
    pos_ += n;
    return true;
  }
  bool Int32(std::int32_t* out) {
    if (bytes_.size() - pos_ < 4) return false;
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(bytes_[pos_ + i]) << (8 * i);
    pos_ += 4;
    *out = static_cast<std::int32_t>(v);
    return true;
  }
  // Draco's varint (draco/core/varint_decoding.h): 7 bits a byte, low first, at most 5 bytes.
  bool Varint(std::uint32_t* out) {
    std::uint64_t v = 0;
    for (int i = 0; i < 5; ++i) {
      std::uint8_t b = 0;
      if (!Byte(&b)) return false;
      v |= static_cast<std::uint64_t>(b & 0x7f) << (7 * i);
      if (!(b & 0x80)) {
        if (v > 0xffffffffu) return false;
        *out = static_cast<std::uint32_t>(v);
        return true;
      }
    }
    return false;
  }

 private:
  std::span<const std::uint8_t> bytes_;
  std::size_t pos_ = 0;
};

}  // namespace

Status CheckHeader(std::span<const std::uint8_t> bytes, bool want_mesh,
                   const GeometryLimits& limits) {
  const std::string kind = want_mesh ? "keyframe" : "delta frame";
  auto bad = [&](const std::string& what) { return ParseError(kind + ": " + what); };
  Reader r(bytes);
  std::uint8_t magic[5], major = 0, minor = 0, type = 0, method = 0, flags_lo = 0, flags_hi = 0;
  for (auto& m : magic)
    if (!r.Byte(&m)) return bad("not a Draco bitstream (truncated header)");
  if (std::string(magic, magic + 5) != "DRACO") return bad("not a Draco bitstream");
  if (!r.Byte(&major) || !r.Byte(&minor) || !r.Byte(&type) || !r.Byte(&method) ||
      !r.Byte(&flags_lo) || !r.Byte(&flags_hi))
    return bad("truncated Draco header");
  if (major != 2 || minor < 2)
    return bad("Draco bitstream " + std::to_string(major) + "." + std::to_string(minor) +
               ", expected 2.2 or later");
  if (flags_hi & 0x80) return bad("Draco metadata is not part of this format");
  const std::uint8_t want_type = want_mesh ? draco::TRIANGULAR_MESH : draco::POINT_CLOUD;
  if (type != want_type)
    return bad(std::string("expected a Draco ") + (want_mesh ? "mesh" : "point cloud"));

  if (!want_mesh) {
    if (method != draco::POINT_CLOUD_SEQUENTIAL_ENCODING)
      return bad("expected a sequential point cloud (the point order is the format)");
    std::int32_t points = 0;
    if (!r.Int32(&points) || points <= 0) return bad("no points");
    const auto n = static_cast<std::size_t>(points);
    if (limits.exact_points > 0 && n != limits.exact_points)
      return bad(std::to_string(n) + " points, expected " + std::to_string(limits.exact_points) +
                 " (the keyframe's vertex count)");
    if (n > limits.max_points)
      return bad(std::to_string(n) + " points, more than " + std::to_string(limits.max_points));
    std::uint8_t decoders = 0;
    if (!r.Byte(&decoders) || decoders == 0 || decoders > 4) return bad("bad attribute decoders");
    std::uint32_t total = 0;
    for (int d = 0; d < decoders; ++d) {
      std::uint32_t attributes = 0;
      if (!r.Varint(&attributes) || attributes == 0 || (total += attributes) > 4)
        return bad("bad attribute count");
      for (std::uint32_t a = 0; a < attributes; ++a) {
        std::uint8_t att_type = 0, data_type = 0, components = 0, normalized = 0;
        std::uint32_t unique_id = 0;
        if (!r.Byte(&att_type) || !r.Byte(&data_type) || !r.Byte(&components) ||
            !r.Byte(&normalized) || !r.Varint(&unique_id))
          return bad("truncated attribute descriptor");
        if (components == 0 || components > 4) return bad("an attribute with bad components");
      }
    }
    return Status::Ok();
  }

  std::uint32_t vertices = 0, faces = 0;
  if (method == draco::MESH_EDGEBREAKER_ENCODING) {
    if (!r.Skip(1) || !r.Varint(&vertices) || !r.Varint(&faces))  // traversal type, counts
      return bad("truncated edgebreaker header");
  } else if (method == draco::MESH_SEQUENTIAL_ENCODING) {
    if (!r.Varint(&faces) || !r.Varint(&vertices)) return bad("truncated sequential header");
  } else {
    return bad("unknown mesh encoding method " + std::to_string(method));
  }
  if (vertices == 0 || vertices > limits.max_points)
    return bad(std::to_string(vertices) + " vertices, expected 1.." +
               std::to_string(limits.max_points));
  if (faces == 0 || faces > limits.max_faces)
    return bad(std::to_string(faces) + " triangles, expected 1.." +
               std::to_string(limits.max_faces));
  if (vertices / 32 > bytes.size())
    return bad(std::to_string(vertices) + " vertices in " + std::to_string(bytes.size()) +
               " bytes is not a real mesh");
  return Status::Ok();
}

StatusOr<std::unique_ptr<draco::PointCloud>> DecodeGeometry(std::span<const std::uint8_t> bytes,
                                                            bool want_mesh,
                                                            const GeometryLimits& limits) {
  const char* kind = want_mesh ? "keyframe" : "delta frame";
  HANDCAST_RETURN_IF_ERROR(CheckHeader(bytes, want_mesh, limits));
  draco::DecoderBuffer buffer;
  buffer.Init(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  draco::Decoder decoder;
  std::unique_ptr<draco::PointCloud> geometry;
  if (want_mesh) {
    auto mesh = decoder.DecodeMeshFromBuffer(&buffer);
    if (!mesh.ok())
      return ParseError(std::string(kind) + ": draco: " + mesh.status().error_msg_string());
    geometry = std::move(mesh).value();
  } else {
    auto cloud = decoder.DecodePointCloudFromBuffer(&buffer);
    if (!cloud.ok())
      return ParseError(std::string(kind) + ": draco: " + cloud.status().error_msg_string());
    geometry = std::move(cloud).value();
  }
  if (!geometry) return ParseError(std::string(kind) + ": draco returned no geometry");
  return geometry;
}

}  // namespace handcast::codec_internal
