// The meshopt updates (FrameCodecOptions::meshopt_updates, meshopt_update.h) on real hand frames:
// the same decoded positions and stretch as the Draco updates on the same grid, chained and from
// the keyframe, a viewer that skips frames, and payloads that do not fit the keyframe refused.
#include "codec/meshopt_update.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "codec/frame_decoder.h"
#include "codec/frame_encoder.h"
#include "hand_frames.h"
#include "support/assets.h"

namespace handcast {
namespace {

using testing::CurledHand;
using testing::HandFrame;

FrameCodecOptions OptionsFor(const HandFrame& h, bool meshopt) {
  std::vector<glm::vec3> all;
  for (float deg : {0.0f, 30.0f, 60.0f})
    if (const HandFrame* f = CurledHand(h.plan->options().subdiv_level, deg))
      all.insert(all.end(), f->frame.out_positions_m.begin(), f->frame.out_positions_m.end());
  FrameCodecOptions o;
  o.box = QuantizationBoxAround(all, 0.01f).value();
  o.normals = false;
  o.compression = true;
  o.delta_format = DeltaFormat::kFromKeyframe;
  o.meshopt_updates = meshopt;
  return o;
}

void ExpectSameFrame(const DecodedFrame& got, const DecodedFrame& want, const std::string& what) {
  ASSERT_EQ(got.vertex_count(), want.vertex_count()) << what;
  for (std::size_t i = 0; i < want.vertex_count(); ++i) {
    ASSERT_EQ(got.positions_m[i], want.positions_m[i]) << what << " vertex " << i;
    ASSERT_EQ(got.compression[i], want.compression[i]) << what << " vertex " << i;
  }
}

FrameEncoder EncoderWithoutMeshopt(FrameCodecOptions o, const HandFrame& h) {
  o.meshopt_updates = false;
  auto e = FrameEncoder::Create(o, h.plan->output_indices(), h.plan->output_vertex_count());
  EXPECT_TRUE(e.ok());
  std::vector<std::uint8_t> key;
  EXPECT_TRUE(e->EncodeKeyframe(h.frame.out_positions_m, {}, h.frame.out_compression, key).ok());
  return std::move(e).value();
}

class MeshoptAtLevel : public ::testing::TestWithParam<int> {};

// Chained updates (each against the frame before) and the same frames against the keyframe
// decode to exactly what the Draco from_keyframe updates decode to: the same grid, bit for bit.
TEST_P(MeshoptAtLevel, DecodesToTheDracoUpdatesPositions) {
  const HandFrame* first = CurledHand(GetParam(), 60.0f);
  HANDCAST_REQUIRE_ASSET(first, "WebXR hand not installed");
  const FrameCodecOptions mo = OptionsFor(*first, true);
  const FrameCodecOptions dr = OptionsFor(*first, false);
  const std::size_t n = first->plan->output_vertex_count();
  auto em = FrameEncoder::Create(mo, first->plan->output_indices(), n);
  auto ed = FrameEncoder::Create(dr, first->plan->output_indices(), n);
  ASSERT_TRUE(em.ok() && ed.ok());
  std::vector<std::uint8_t> bytes, draco, from_key;
  EXPECT_FALSE(
      em->EncodeMeshoptUpdate(first->frame.out_positions_m, first->frame.out_compression, bytes, 9)
          .ok())
      << "an update before any keyframe";
  ASSERT_TRUE(
      em->EncodeKeyframe(first->frame.out_positions_m, {}, first->frame.out_compression, bytes, 10)
          .ok());
  EXPECT_FALSE(em->LastMeshoptFromKeyframe().Write(from_key).ok())
      << "the last encode is a keyframe";
  ASSERT_TRUE(
      ed->EncodeKeyframe(first->frame.out_positions_m, {}, first->frame.out_compression, draco)
          .ok());
  FrameDecoder chained(mo), skipping(mo), reference(dr);
  ASSERT_EQ(*chained.Decode(bytes, 10), PayloadKind::kKeyframe);
  ASSERT_EQ(*skipping.Decode(bytes, 10), PayloadKind::kKeyframe);
  ASSERT_EQ(*reference.Decode(draco, 10), PayloadKind::kKeyframe);
  std::uint64_t sequence = 10;
  for (float deg : {30.0f, 0.0f, 45.0f, 60.0f, 30.0f}) {
    const HandFrame* h = CurledHand(GetParam(), deg);
    ASSERT_TRUE(h);
    ++sequence;
    ASSERT_TRUE(
        em->EncodeMeshoptUpdate(h->frame.out_positions_m, h->frame.out_compression, bytes, sequence)
            .ok());
    ASSERT_TRUE(em->LastMeshoptFromKeyframe().Write(from_key).ok());
    ASSERT_TRUE(ed->EncodeDelta(h->frame.out_positions_m, h->frame.out_compression, draco).ok());
    ASSERT_EQ(*reference.Decode(draco, sequence), PayloadKind::kDelta);
    ASSERT_EQ(*chained.Decode(bytes, sequence), PayloadKind::kDelta);
    ExpectSameFrame(chained.frame(), reference.frame(), "chained " + std::to_string(deg));
    // Every other frame skipped: the chained one is refused (its reference is a frame this
    // viewer never decoded), the one against the keyframe applies.
    if (sequence % 2 == 0) {
      const auto refused = skipping.Decode(bytes, sequence);
      ASSERT_FALSE(refused.ok());
      EXPECT_NE(refused.status().message().find("need a keyframe"), std::string::npos)
          << refused.status().message();
      ASSERT_EQ(*skipping.Decode(from_key, sequence), PayloadKind::kDelta);
      ExpectSameFrame(skipping.frame(), reference.frame(), "skipping " + std::to_string(deg));
    }
  }
  EXPECT_EQ(em->last_meshopt_reference(), sequence - 1);
}

INSTANTIATE_TEST_SUITE_P(Levels, MeshoptAtLevel, ::testing::Values(0, 1, 2));

// A payload that does not fit the keyframe — another vertex count, other components, a
// reference frame the viewer does not hold, bytes meshoptimizer refuses — is refused with an
// error naming it, and the frame stays as it was.
TEST(MeshoptUpdate, MismatchedPayloadsAreRefusedAndNotApplied) {
  const HandFrame* a = CurledHand(0, 60.0f);
  const HandFrame* b = CurledHand(0, 30.0f);
  HANDCAST_REQUIRE_ASSET(a && b, "WebXR hand not installed");
  const FrameCodecOptions o = OptionsFor(*a, true);
  const std::size_t n = a->plan->output_vertex_count();
  auto enc = FrameEncoder::Create(o, a->plan->output_indices(), n);
  ASSERT_TRUE(enc.ok());
  std::vector<std::uint8_t> key, update;
  ASSERT_TRUE(
      enc->EncodeKeyframe(a->frame.out_positions_m, {}, a->frame.out_compression, key, 5).ok());
  ASSERT_TRUE(
      enc->EncodeMeshoptUpdate(b->frame.out_positions_m, b->frame.out_compression, update, 6).ok());
  std::vector<std::uint8_t> draco;
  EXPECT_FALSE(
      EncoderWithoutMeshopt(o, *a)
          .EncodeMeshoptUpdate(b->frame.out_positions_m, b->frame.out_compression, draco, 6)
          .ok())
      << "an encoder made without meshopt_updates";
  ASSERT_TRUE(IsMeshoptUpdate(update));
  auto header = ReadMeshoptUpdateHeader(update);
  ASSERT_TRUE(header.ok());
  EXPECT_EQ(header->reference_sequence, 5u);
  EXPECT_EQ(header->components, 4);
  EXPECT_EQ(header->value_bytes, 2);
  EXPECT_EQ(header->vertex_count, enc->decoded_vertex_count());

  FrameDecoder dec(o);
  ASSERT_TRUE(dec.Decode(key, 5).ok());
  const DecodedFrame before = dec.frame();
  auto expect_refused = [&](std::vector<std::uint8_t> bytes, const std::string& says) {
    const auto r = dec.Decode(bytes, 6);
    ASSERT_FALSE(r.ok()) << says;
    EXPECT_NE(r.status().message().find(says), std::string::npos) << r.status().message();
    ExpectSameFrame(dec.frame(), before, says);
  };
  std::vector<std::uint8_t> bad = update;
  bad[6] ^= 1;  // vertex count
  expect_refused(bad, "the keyframe's vertex count");
  bad = update;
  bad[4] = 3;  // components
  expect_refused(bad, "components, expected 4");
  bad = update;
  bad[4] = 7;
  expect_refused(bad, "components 7");
  bad = update;
  bad[10] = 4;  // reference: frame 4, never decoded
  expect_refused(bad, "need a keyframe");
  bad = update;
  bad.resize(bad.size() / 2);  // cut short
  expect_refused(bad, "vertex codec refused");
  bad.resize(10);
  expect_refused(bad, "header needs 18");

  FrameDecoder no_keyframe(o), no_grid;
  EXPECT_FALSE(no_keyframe.Decode(update, 6).ok());
  ASSERT_TRUE(no_grid.Decode(key, 5).ok());
  EXPECT_FALSE(no_grid.Decode(update, 6).ok()) << "needs the stream's quantisation";

  ASSERT_EQ(*dec.Decode(update, 6), PayloadKind::kDelta);  // the real one still applies
}

// The fetch order is a permutation that starts with the vertices in order of first use.
TEST(MeshoptUpdate, FetchOrderIsAPermutationInFirstUseOrder) {
  const std::vector<std::uint32_t> indices = {4, 2, 0, 0, 2, 5};
  const std::vector<std::uint32_t> order = MeshoptFetchOrder(indices, 7);
  EXPECT_EQ(order, (std::vector<std::uint32_t>{4, 2, 0, 5, 1, 3, 6}));
}

}  // namespace
}  // namespace handcast
