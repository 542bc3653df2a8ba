// Root frames (frame_codec.h, PROTOCOL.md section 5): the 28 root bytes, and a decoder that
// places the mesh it decodes (positions and normals) where the root says, keyframe and updates.
#include <gtest/gtest.h>

#include <cmath>
#include <glm/geometric.hpp>
#include <limits>
#include <vector>

#include "codec/frame_decoder.h"
#include "codec/frame_encoder.h"

namespace handcast {
namespace {

TEST(FrameRoot, RoundTripsItsBytesAndRefusesBadOnes) {
  FrameRoot r;
  r.position_m = {0.15f, 1.25f, -0.35f};
  r.rotation = glm::normalize(glm::quat(0.8f, 0.0f, 0.6f, 0.0f));
  std::vector<std::uint8_t> bytes;
  AppendFrameRoot(r, bytes);
  ASSERT_EQ(bytes.size(), kFrameRootBytes);
  auto back = ReadFrameRoot(bytes);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->position_m, r.position_m);
  EXPECT_NEAR(back->rotation.w, r.rotation.w, 1e-7f);
  EXPECT_NEAR(back->rotation.y, r.rotation.y, 1e-7f);
  EXPECT_FALSE(ReadFrameRoot(std::span(bytes).first(27)).ok());
  FrameRoot bad = r;
  bad.position_m.y = std::numeric_limits<float>::quiet_NaN();
  bytes.clear();
  AppendFrameRoot(bad, bytes);
  EXPECT_FALSE(ReadFrameRoot(bytes).ok());
  bad = r;
  bad.rotation = glm::quat(2.0f, 0.0f, 0.0f, 0.0f);
  bytes.clear();
  AppendFrameRoot(bad, bytes);
  auto refused = ReadFrameRoot(bytes);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("rotation norm"), std::string::npos);
}

TEST(FrameRoot, TheDecoderPlacesTheMeshWhereTheRootSays) {
  // A tetrahedron about the origin, quantised on a small box; the root puts it 9 m away.
  const std::vector<glm::vec3> local = {
      {0.01f, 0.0f, 0.0f}, {0.0f, 0.02f, 0.0f}, {0.0f, 0.0f, 0.03f}, {-0.01f, -0.01f, -0.01f}};
  const std::vector<std::uint32_t> tri = {0, 1, 2, 0, 3, 1, 1, 3, 2, 2, 3, 0};
  std::vector<glm::vec3> normals(4, glm::vec3(0.0f, 0.0f, 1.0f));
  FrameCodecOptions o;
  o.box = *QuantizationBoxForReach(glm::vec3(0.0f), 0.05f);
  auto enc = FrameEncoder::Create(o, tri, local.size());
  ASSERT_TRUE(enc.ok()) << enc.status().ToString();
  FrameRoot r;
  r.position_m = {9.0f, 1.5f, -9.0f};
  r.rotation = glm::angleAxis(1.0f, glm::normalize(glm::vec3(1.0f, 2.0f, 3.0f)));
  std::vector<std::uint8_t> draco, payload;
  ASSERT_TRUE(enc->EncodeKeyframe(local, normals, {}, draco).ok());
  AppendFrameRoot(r, payload);
  payload.insert(payload.end(), draco.begin(), draco.end());
  FrameDecoder dec(enc->options());
  auto kind = dec.DecodeFramePayload(payload, true);
  ASSERT_TRUE(kind.ok()) << kind.status().ToString();
  const float step = enc->options().box.StepM(o.position_bits);
  ASSERT_EQ(dec.frame().vertex_count(), 4u);
  for (std::size_t i = 0; i < 4; ++i) {
    const glm::vec3 p = dec.local_frame().positions_m[i];
    EXPECT_LE(glm::distance(dec.frame().positions_m[i], r.Apply(p)), 2e-6f);
    EXPECT_LE(glm::distance(dec.frame().normals[i], r.rotation * dec.local_frame().normals[i]),
              1e-6f);
    const std::uint32_t s = enc->decoded_to_source()[i];
    EXPECT_LE(glm::distance(dec.frame().positions_m[i], r.Apply(local[s])), step + 2e-6f);
  }
  // An update with another root: placed by its own root.
  r.position_m = {-9.5f, 0.5f, 9.5f};
  std::vector<glm::vec3> moved = local;
  moved[1].y += 0.004f;
  ASSERT_TRUE(enc->EncodeDelta(moved, {}, draco).ok());
  payload.clear();
  AppendFrameRoot(r, payload);
  payload.insert(payload.end(), draco.begin(), draco.end());
  kind = dec.DecodeFramePayload(payload, true);
  ASSERT_TRUE(kind.ok()) << kind.status().ToString();
  EXPECT_EQ(*kind, PayloadKind::kDelta);
  for (std::size_t i = 0; i < 4; ++i) {
    const std::uint32_t s = enc->decoded_to_source()[i];
    EXPECT_LE(glm::distance(dec.frame().positions_m[i], r.Apply(moved[s])), step + 2e-6f);
  }
  // A payload too short for its root is refused and the frame kept.
  const glm::vec3 before = dec.frame().positions_m[0];
  EXPECT_FALSE(dec.DecodeFramePayload(std::span(payload).first(20), true).ok());
  EXPECT_EQ(dec.frame().positions_m[0], before);
}

}  // namespace
}  // namespace handcast
