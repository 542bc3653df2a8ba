// The fixture protocol/vectors/grid-delta.json: a small mesh's keyframe and kFromKeyframe delta
// frames as a client decodes them, made by the C++ encoder and decoder, so that the JavaScript
// grid arithmetic (keyframeQuantised / applyDeltaFromKeyframe in handcast-protocol.mjs) is
// tested against the C++ codec (protocol/js/test/grid.test.mjs). Floats are stored as their
// binary32 bit patterns, so both sides compare bit for bit.
//
// This test rebuilds the fixture and compares it with the committed file; with
// HANDCAST_UPDATE_FIXTURES=1 in the environment it rewrites the file instead.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "codec/draco_geometry.h"
#include "codec/frame_decoder.h"
#include "codec/frame_encoder.h"

namespace handcast {
namespace {

constexpr int kSide = 6;  // a kSide × kSide grid of vertices, two triangles per cell

std::vector<std::uint32_t> GridIndices() {
  std::vector<std::uint32_t> idx;
  for (int y = 0; y + 1 < kSide; ++y)
    for (int x = 0; x + 1 < kSide; ++x) {
      const auto v = static_cast<std::uint32_t>(y * kSide + x);
      const auto s = static_cast<std::uint32_t>(kSide);
      idx.insert(idx.end(), {v, v + 1, v + s + 1, v, v + s + 1, v + s});
    }
  return idx;
}

// Frame `t`: a rippling sheet inside the box (and, at t = 2, one vertex pushed out of it, which
// the encoder clamps to the box's face).
void Sheet(int t, std::vector<glm::vec3>& p, std::vector<float>& c) {
  p.resize(static_cast<std::size_t>(kSide * kSide));
  c.resize(static_cast<std::size_t>(kSide * kSide));
  for (int y = 0; y < kSide; ++y)
    for (int x = 0; x < kSide; ++x) {
      const auto i = static_cast<std::size_t>(y * kSide + x);
      const float phase = 0.7f * static_cast<float>(t);
      p[i] = {-0.05f + 0.02f * static_cast<float>(x), 1.1f + 0.02f * static_cast<float>(y),
              -0.3f + 0.01f * std::sin(static_cast<float>(x + y) + phase)};
      c[i] = 0.5f + 0.45f * std::cos(static_cast<float>(x) - phase);
    }
  if (t == 2) p[7].z = 5.0f;
}

std::string Bits(std::span<const float> v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (i > 0) s += ',';
    s += std::to_string(std::bit_cast<std::uint32_t>(v[i]));
  }
  return s + "]";
}
std::string Ints(std::span<const std::int32_t> v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (i > 0) s += ',';
    s += std::to_string(v[i]);
  }
  return s + "]";
}
std::span<const float> Flat(const std::vector<glm::vec3>& v) { return {&v[0].x, 3 * v.size()}; }

// Draco's own integers of a payload: every attribute's values before its dequantisation
// (keyframe: the quantised POSITION x3 then GENERIC x1 per point; delta: the int32 attribute).
std::vector<std::int32_t> DracoIntegers(std::span<const std::uint8_t> bytes, bool mesh) {
  draco::DecoderBuffer buffer;
  buffer.Init(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  draco::Decoder decoder;
  decoder.SetSkipAttributeTransform(draco::GeometryAttribute::POSITION);
  decoder.SetSkipAttributeTransform(draco::GeometryAttribute::GENERIC);
  std::unique_ptr<draco::PointCloud> g;
  if (mesh) {
    auto m = decoder.DecodeMeshFromBuffer(&buffer);
    EXPECT_TRUE(m.ok());
    if (!m.ok()) return {};
    g = std::move(m).value();
  } else {
    auto pc = decoder.DecodePointCloudFromBuffer(&buffer);
    EXPECT_TRUE(pc.ok());
    if (!pc.ok()) return {};
    g = std::move(pc).value();
  }
  std::vector<const draco::PointAttribute*> atts;
  if (mesh) {
    atts.push_back(g->GetNamedAttribute(draco::GeometryAttribute::POSITION));
    atts.push_back(g->GetNamedAttribute(draco::GeometryAttribute::GENERIC));
  } else {
    atts.push_back(g->GetAttributeByUniqueId(codec_internal::kDeltaFromKeyframeUniqueId));
  }
  std::vector<std::int32_t> out;
  for (draco::PointIndex p(0); p < g->num_points(); ++p)
    for (const draco::PointAttribute* a : atts) {
      EXPECT_NE(a, nullptr);
      if (!a) return {};
      std::int32_t v[4] = {0, 0, 0, 0};
      EXPECT_TRUE(a->ConvertValue<std::int32_t>(a->mapped_index(p), a->num_components(), v));
      out.insert(out.end(), v, v + a->num_components());
    }
  return out;
}

std::string BuildFixture() {
  FrameCodecOptions o;
  o.box = QuantizationBoxForReach({0.0f, 1.15f, -0.3f}, 0.125f).value();
  o.position_bits = 14;
  o.compression = true;
  o.compression_bits = 8;
  o.normals = false;
  o.delta_format = DeltaFormat::kFromKeyframe;
  const std::vector<std::uint32_t> indices = GridIndices();
  auto enc = FrameEncoder::Create(o, indices, static_cast<std::size_t>(kSide * kSide));
  EXPECT_TRUE(enc.ok());
  if (!enc.ok()) return {};
  const QuantizationBox box = enc->options().box;  // the grid Draco uses: the stream record's
  FrameDecoder dec(enc->options());
  std::vector<glm::vec3> p;
  std::vector<float> c;
  std::vector<std::uint8_t> bytes;
  Sheet(0, p, c);
  EXPECT_TRUE(enc->EncodeKeyframe(p, {}, c, bytes).ok());
  EXPECT_EQ(*dec.Decode(bytes), PayloadKind::kKeyframe);
  std::ostringstream j;
  j << "{\n  \"about\": \"tests/unit/codec/grid_fixture_test.cpp wrote this; floats are binary32 "
       "bit "
       "patterns\",\n";
  const float origin[3] = {box.origin_m.x, box.origin_m.y, box.origin_m.z};
  j << "  \"grid\": {\"grid_origin_m_bits\": " << Bits(origin)
    << ", \"grid_range_m_bits\": " << Bits(std::span(&box.range_m, 1))
    << ", \"position_bits\": " << o.position_bits
    << ", \"compression_bits\": " << o.compression_bits
    << ", \"delta_format\": \"from_keyframe\"},\n";
  j << "  \"vertex_count\": " << dec.frame().vertex_count() << ",\n";
  j << "  \"keyframe\": {\"positions_bits\": " << Bits(Flat(dec.frame().positions_m))
    << ",\n    \"compression_bits\": " << Bits(dec.frame().compression)
    << ",\n    \"draco_q\": " << Ints(DracoIntegers(bytes, true)) << "},\n";
  j << "  \"deltas\": [";
  for (int t = 1; t <= 3; ++t) {
    Sheet(t, p, c);
    EXPECT_TRUE(enc->EncodeDelta(p, c, bytes).ok());
    EXPECT_EQ(*dec.Decode(bytes), PayloadKind::kDelta);
    j << (t > 1 ? ",\n    " : "\n    ") << "{\"delta\": " << Ints(DracoIntegers(bytes, false))
      << ",\n     \"positions_bits\": " << Bits(Flat(dec.frame().positions_m))
      << ",\n     \"compression_bits\": " << Bits(dec.frame().compression) << "}";
  }
  j << "\n  ]\n}\n";
  return j.str();
}

std::string Hex(std::span<const std::uint8_t> bytes) {
  static const char* d = "0123456789abcdef";
  std::string s;
  for (std::uint8_t b : bytes) s += {d[b >> 4], d[b & 15]};
  return s;
}

// protocol/vectors/meshopt-update.json: the same sheet's keyframe (sequence 1) and meshopt
// updates as the C++ decoder applies them: the chained ones of frames 2, 3 and 4, and frame 4
// against the keyframe (for a viewer that skipped frame 3); then the payloads a viewer must
// refuse. The JavaScript decoder (protocol/js/test/meshopt.test.mjs) decodes the same bytes
// with npm meshoptimizer and must get the same floats.
std::string BuildMeshoptFixture() {
  FrameCodecOptions o;
  o.box = QuantizationBoxForReach({0.0f, 1.15f, -0.3f}, 0.125f).value();
  o.position_bits = 14;
  o.compression = true;
  o.compression_bits = 8;
  o.normals = false;
  o.delta_format = DeltaFormat::kFromKeyframe;
  o.meshopt_updates = true;
  const std::vector<std::uint32_t> indices = GridIndices();
  auto enc = FrameEncoder::Create(o, indices, static_cast<std::size_t>(kSide * kSide));
  EXPECT_TRUE(enc.ok());
  if (!enc.ok()) return {};
  const QuantizationBox box = enc->options().box;
  FrameDecoder dec(enc->options()), skipping(enc->options());
  std::vector<glm::vec3> p;
  std::vector<float> c;
  std::vector<std::uint8_t> bytes, from_key;
  Sheet(0, p, c);
  EXPECT_TRUE(enc->EncodeKeyframe(p, {}, c, bytes, 1).ok());
  EXPECT_EQ(*dec.Decode(bytes, 1), PayloadKind::kKeyframe);
  EXPECT_EQ(*skipping.Decode(bytes, 1), PayloadKind::kKeyframe);
  std::ostringstream j;
  j << "{\n  \"about\": \"tests/unit/codec/grid_fixture_test.cpp wrote this; floats are binary32 "
       "bit patterns; payloads as PROTOCOL.md section 5, meshopt updates\",\n";
  const float origin[3] = {box.origin_m.x, box.origin_m.y, box.origin_m.z};
  j << "  \"grid\": {\"grid_origin_m_bits\": " << Bits(origin)
    << ", \"grid_range_m_bits\": " << Bits(std::span(&box.range_m, 1))
    << ", \"position_bits\": " << o.position_bits
    << ", \"compression_bits\": " << o.compression_bits << "},\n";
  j << "  \"vertex_count\": " << dec.frame().vertex_count() << ",\n";
  j << "  \"keyframe\": {\"sequence\": 1, \"index\": "
    << Ints(std::vector<std::int32_t>(dec.frame().indices.begin(), dec.frame().indices.end()))
    << ",\n    \"positions_bits\": " << Bits(Flat(dec.frame().positions_m))
    << ",\n    \"compression_bits\": " << Bits(dec.frame().compression) << "},\n";
  j << "  \"updates\": [";
  std::vector<std::uint8_t> chained4;
  for (std::uint64_t seq = 2; seq <= 4; ++seq) {
    Sheet(static_cast<int>(seq) - 1, p, c);
    EXPECT_TRUE(enc->EncodeMeshoptUpdate(p, c, bytes, seq).ok());
    EXPECT_EQ(*dec.Decode(bytes, seq), PayloadKind::kDelta);
    j << (seq > 2 ? ",\n    " : "\n    ") << "{\"viewer\": \"every frame\", \"sequence\": " << seq
      << ", \"payload_hex\": \"" << Hex(bytes) << "\""
      << ",\n     \"positions_bits\": " << Bits(Flat(dec.frame().positions_m))
      << ",\n     \"compression_bits\": " << Bits(dec.frame().compression) << "}";
    if (seq == 2) {
      EXPECT_EQ(*skipping.Decode(bytes, seq), PayloadKind::kDelta);
    }
    if (seq == 4) chained4 = bytes;
  }
  EXPECT_TRUE(enc->LastMeshoptFromKeyframe().Write(from_key).ok());
  EXPECT_FALSE(skipping.Decode(chained4, 4).ok());  // it holds frame 2, not 3
  EXPECT_EQ(*skipping.Decode(from_key, 4), PayloadKind::kDelta);
  j << ",\n    {\"viewer\": \"skipped 3\", \"sequence\": 4, \"payload_hex\": \"" << Hex(from_key)
    << "\",\n     \"positions_bits\": " << Bits(Flat(skipping.frame().positions_m))
    << ",\n     \"compression_bits\": " << Bits(skipping.frame().compression) << "}";
  j << "\n  ],\n";
  // Refused by a viewer holding the keyframe and frame 2: frame 4's chained update (its
  // reference, 3, is not held), and frame 4 against the keyframe with its vertex count changed.
  std::vector<std::uint8_t> wrong_count = from_key;
  wrong_count[6] ^= 1;
  j << "  \"refused_after_2\": [{\"sequence\": 4, \"payload_hex\": \"" << Hex(chained4)
    << "\", \"why\": \"need a keyframe\"},\n    {\"sequence\": 4, \"payload_hex\": \""
    << Hex(wrong_count) << "\", \"why\": \"the keyframe's vertex count\"}]\n}\n";
  return j.str();
}

TEST(GridFixture, CommittedMeshoptFixtureIsWhatTheCppCodecMakes) {
  const std::string path =
      std::string(HANDCAST_SOURCE_DIR) + "/protocol/vectors/meshopt-update.json";
  const std::string want = BuildMeshoptFixture();
  ASSERT_FALSE(want.empty());
  if (const char* u = std::getenv("HANDCAST_UPDATE_FIXTURES"); u && std::string(u) == "1") {
    std::ofstream(path, std::ios::binary) << want;
    GTEST_SKIP() << "wrote " << path;
  }
  std::ifstream in(path, std::ios::binary);
  ASSERT_TRUE(in) << path << " missing: run with HANDCAST_UPDATE_FIXTURES=1";
  std::stringstream got;
  got << in.rdbuf();
  EXPECT_EQ(got.str(), want) << "the C++ codec's output changed; rewrite " << path
                             << " with HANDCAST_UPDATE_FIXTURES=1 and rerun the node tests";
}

TEST(GridFixture, CommittedFixtureIsWhatTheCppCodecMakes) {
  const std::string path = std::string(HANDCAST_SOURCE_DIR) + "/protocol/vectors/grid-delta.json";
  const std::string want = BuildFixture();
  ASSERT_FALSE(want.empty());
  if (const char* u = std::getenv("HANDCAST_UPDATE_FIXTURES"); u && std::string(u) == "1") {
    std::ofstream(path, std::ios::binary) << want;
    GTEST_SKIP() << "wrote " << path;
  }
  std::ifstream in(path, std::ios::binary);
  ASSERT_TRUE(in) << path << " missing: run with HANDCAST_UPDATE_FIXTURES=1";
  std::stringstream got;
  got << in.rdbuf();
  EXPECT_EQ(got.str(), want) << "the C++ codec's output changed; rewrite " << path
                             << " with HANDCAST_UPDATE_FIXTURES=1 and rerun the node tests";
}

}  // namespace
}  // namespace handcast
