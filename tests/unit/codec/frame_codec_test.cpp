// Keyframe and delta-frame round trips on real hand frames, the keyframe order learnt by the
// probe, quantisation bounds, the stock draco_decoder, and bad bytes.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <glm/geometric.hpp>
#include <random>
#include <sstream>
#include <string>

#include "codec/frame_decoder.h"
#include "codec/frame_encoder.h"
#include "hand_frames.h"
#include "support/assets.h"

namespace handcast {
namespace {

using testing::CurledHand;
using testing::HandFrame;

// The box: the hand's frames at 0°, 30° and 60° (every pose the tests use) and 1 cm more.
QuantizationBox HandBox(int level) {
  std::vector<glm::vec3> all;
  for (float deg : {0.0f, 30.0f, 60.0f})
    if (const HandFrame* h = CurledHand(level, deg))
      all.insert(all.end(), h->frame.out_positions_m.begin(), h->frame.out_positions_m.end());
  return QuantizationBoxAround(all, 0.01f).value();
}

FrameCodecOptions OptionsFor(const HandFrame& h, bool normals = true, bool compression = true) {
  FrameCodecOptions o;
  o.box = HandBox(h.plan->options().subdiv_level);
  o.delta_format = DeltaFormat::kPositions;  // the integer formats have their own test
  o.normals = normals;
  o.compression = compression;
  return o;
}

std::span<const glm::vec3> NormalsIf(const HandFrame& h, bool on) {
  return on ? std::span<const glm::vec3>(h.frame.out_normals) : std::span<const glm::vec3>();
}
std::span<const float> CompressionIf(const HandFrame& h, bool on) {
  return on ? std::span<const float>(h.frame.out_compression) : std::span<const float>();
}

// Largest |decoded[i] − source[decoded_to_source[i]]| over all axes.
float MaxPositionError(std::span<const glm::vec3> decoded, std::span<const glm::vec3> source,
                       std::span<const std::uint32_t> decoded_to_source) {
  float e = 0.0f;
  for (std::size_t i = 0; i < decoded.size(); ++i) {
    const glm::vec3 d = glm::abs(decoded[i] - source[decoded_to_source[i]]);
    e = std::max({e, d.x, d.y, d.z});
  }
  return e;
}

// A triangle as its smallest-first rotation (winding kept).
std::array<std::uint32_t, 3> Canonical(std::uint32_t a, std::uint32_t b, std::uint32_t c) {
  if (b < a && b < c) return {b, c, a};
  if (c < a && c < b) return {c, a, b};
  return {a, b, c};
}

TEST(QuantizationBox, AroundAndReach) {
  const std::vector<glm::vec3> p = {{0, 0, 0}, {0.1f, 0.05f, 0.02f}};
  auto box = QuantizationBoxAround(p, 0.01f);
  ASSERT_TRUE(box.ok());
  EXPECT_NEAR(box->range_m, 0.12f, 3e-6f);
  EXPECT_TRUE(box->Contains(p[0]) && box->Contains(p[1]));
  EXPECT_NEAR(box->origin_m.x, -0.01f, 2e-6f);
  EXPECT_NEAR(box->StepM(14), 0.12f / 16383.0f, 1e-9f);
  auto reach = QuantizationBoxForReach({1, 2, 3}, 0.25f);
  ASSERT_TRUE(reach.ok());
  EXPECT_NEAR(reach->range_m, 0.5f, 3e-6f);
  EXPECT_NEAR(reach->origin_m.z, 2.75f, 2e-6f);
  // What Draco's options keep: micrometres, and rounding again changes nothing.
  const QuantizationBox odd{{0.12345678f, -1.98765432f, 15.9999999f}, 0.33333333f};
  const QuantizationBox r = odd.RoundedForDraco();
  EXPECT_FLOAT_EQ(r.origin_m.x, 0.123457f);
  EXPECT_FLOAT_EQ(r.range_m, 0.333333f);
  const QuantizationBox rr = r.RoundedForDraco();
  EXPECT_EQ(rr.origin_m, r.origin_m);
  EXPECT_EQ(rr.range_m, r.range_m);
  EXPECT_FALSE(QuantizationBoxAround({}, 0.0f).ok());
  EXPECT_FALSE(QuantizationBoxAround(p, -1.0f).ok());
  EXPECT_FALSE(QuantizationBoxForReach({0, 0, 0}, 0.0f).ok());
  EXPECT_FALSE(QuantizationBoxForReach({NAN, 0, 0}, 1.0f).ok());
}

TEST(FrameEncoder, RefusesBadOptionsAndTopology) {
  FrameCodecOptions o;
  const std::vector<std::uint32_t> tri = {0, 1, 2};
  auto r = FrameEncoder::Create(o, tri, 3);  // no box
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("box"), std::string::npos);
  o.box = QuantizationBoxForReach({0, 0, 0}, 1.0f).value();
  o.position_bits = 31;
  r = FrameEncoder::Create(o, tri, 3);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("position_bits"), std::string::npos);
  o.position_bits = 14;
  r = FrameEncoder::Create(o, std::vector<std::uint32_t>{0, 1}, 3);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("multiple of 3"), std::string::npos);
  r = FrameEncoder::Create(o, std::vector<std::uint32_t>{0, 1, 3}, 3);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("indices[2]"), std::string::npos);
  r = FrameEncoder::Create(o, std::vector<std::uint32_t>{0, 0, 1}, 3);  // all degenerate
  EXPECT_FALSE(r.ok());
  ASSERT_TRUE(FrameEncoder::Create(o, tri, 3).ok());
}

TEST(FrameEncoder, RefusesWrongSpanSizes) {
  FrameCodecOptions o;
  o.box = QuantizationBoxForReach({0, 0, 0}, 1.0f).value();
  o.compression = true;
  auto enc = FrameEncoder::Create(o, std::vector<std::uint32_t>{0, 1, 2}, 3);
  ASSERT_TRUE(enc.ok());
  std::vector<glm::vec3> p(3), n(3, {0, 0, 1});
  std::vector<float> c(3);
  std::vector<std::uint8_t> out;
  EXPECT_TRUE(enc->EncodeKeyframe(p, n, c, out).ok());
  EXPECT_FALSE(enc->EncodeKeyframe(std::span(p).first(2), n, c, out).ok());
  EXPECT_FALSE(enc->EncodeKeyframe(p, {}, c, out).ok());  // normals are on
  EXPECT_FALSE(enc->EncodeDelta(p, {}, out).ok());        // compression is on
  EXPECT_TRUE(enc->EncodeDelta(p, c, out).ok());
}

class KeyframeAtLevel : public ::testing::TestWithParam<int> {};

// Counts, positions within half a quantisation step, normals within a small angle, compression
// within half of 1/255, and the same triangles (through the keyframe order) as the source.
TEST_P(KeyframeAtLevel, RoundTripsThroughDraco) {
  const HandFrame* h = CurledHand(GetParam());
  HANDCAST_REQUIRE_ASSET(h, "WebXR hand not installed");
  const FrameCodecOptions o = OptionsFor(*h);
  const std::size_t n = h->plan->output_vertex_count();
  auto enc = FrameEncoder::Create(o, h->plan->output_indices(), n);
  ASSERT_TRUE(enc.ok()) << enc.status().ToString();
  ASSERT_EQ(enc->decoded_vertex_count(), n);  // manifold, every vertex used
  std::vector<std::uint8_t> bytes;
  ASSERT_TRUE(enc->EncodeKeyframe(h->frame.out_positions_m, h->frame.out_normals,
                                  h->frame.out_compression, bytes)
                  .ok());
  EXPECT_EQ(enc->last_clamped_count(), 0u);

  DecodedFrame d;
  ASSERT_TRUE(DecodeKeyframe(bytes, d).ok());
  ASSERT_EQ(d.vertex_count(), n);
  ASSERT_EQ(d.triangle_count(), h->plan->output_indices().size() / 3);
  const auto perm = enc->decoded_to_source();
  // Draco: q = round((p − origin) · (2^bits − 1) / range); error ≤ step / 2, plus float rounding.
  const float step = o.box.StepM(o.position_bits);
  EXPECT_LE(MaxPositionError(d.positions_m, h->frame.out_positions_m, perm),
            0.5f * step + 1e-6f * o.box.range_m);

  float worst_deg = 0.0f;
  ASSERT_EQ(d.normals.size(), n);
  for (std::size_t i = 0; i < n; ++i) {
    const glm::vec3 a = glm::normalize(h->frame.out_normals[perm[i]]);
    const float c = std::clamp(glm::dot(a, glm::normalize(d.normals[i])), -1.0f, 1.0f);
    worst_deg = std::max(worst_deg, glm::degrees(std::acos(c)));
  }
  EXPECT_LE(worst_deg, 0.5f) << "10-bit octahedral normals";

  ASSERT_EQ(d.compression.size(), n);
  float worst_c = 0.0f;
  for (std::size_t i = 0; i < n; ++i)
    worst_c = std::max(worst_c, std::abs(d.compression[i] - h->frame.out_compression[perm[i]]));
  EXPECT_LE(worst_c, 0.5f / 255.0f + 1e-6f);

  std::vector<std::array<std::uint32_t, 3>> src, got;
  const auto idx = h->plan->output_indices();
  for (std::size_t t = 0; t + 2 < idx.size(); t += 3)
    src.push_back(Canonical(idx[t], idx[t + 1], idx[t + 2]));
  for (std::size_t t = 0; t + 2 < d.indices.size(); t += 3)
    got.push_back(Canonical(perm[d.indices[t]], perm[d.indices[t + 1]], perm[d.indices[t + 2]]));
  std::sort(src.begin(), src.end());
  std::sort(got.begin(), got.end());
  EXPECT_EQ(src, got);
}

// A delta frame decodes in keyframe order onto the same grid: a frame sent as a keyframe and as
// a delta decodes to the same floats, and another pose decodes within half a step.
TEST_P(KeyframeAtLevel, DeltaFramesAreInKeyframeOrder) {
  const HandFrame* a = CurledHand(GetParam(), 60.0f);
  const HandFrame* b = CurledHand(GetParam(), 30.0f);
  HANDCAST_REQUIRE_ASSET(a && b, "WebXR hand not installed");
  const FrameCodecOptions o = OptionsFor(*a);
  auto enc = FrameEncoder::Create(o, a->plan->output_indices(), a->plan->output_vertex_count());
  ASSERT_TRUE(enc.ok()) << enc.status().ToString();
  std::vector<std::uint8_t> key, delta;
  ASSERT_TRUE(enc->EncodeKeyframe(a->frame.out_positions_m, a->frame.out_normals,
                                  a->frame.out_compression, key)
                  .ok());
  ASSERT_TRUE(enc->EncodeDelta(a->frame.out_positions_m, a->frame.out_compression, delta).ok());
  EXPECT_LT(delta.size(), key.size());

  FrameDecoder dec;
  ASSERT_EQ(*dec.Decode(key), PayloadKind::kKeyframe);
  const DecodedFrame keyframe = dec.frame();
  ASSERT_EQ(*dec.Decode(delta), PayloadKind::kDelta);
  ASSERT_EQ(dec.frame().positions_m.size(), keyframe.positions_m.size());
  for (std::size_t i = 0; i < keyframe.positions_m.size(); ++i) {
    ASSERT_EQ(dec.frame().positions_m[i], keyframe.positions_m[i]) << i;  // bit-identical
    ASSERT_EQ(dec.frame().compression[i], keyframe.compression[i]) << i;
  }
  EXPECT_EQ(dec.frame().indices, keyframe.indices);

  ASSERT_TRUE(enc->EncodeDelta(b->frame.out_positions_m, b->frame.out_compression, delta).ok());
  EXPECT_EQ(enc->last_clamped_count(), 0u);
  ASSERT_EQ(*dec.Decode(delta), PayloadKind::kDelta);
  const float step = o.box.StepM(o.position_bits);
  EXPECT_LE(
      MaxPositionError(dec.frame().positions_m, b->frame.out_positions_m, enc->decoded_to_source()),
      0.5f * step + 1e-6f * o.box.range_m);
  float worst_c = 0.0f;
  for (std::size_t i = 0; i < dec.frame().compression.size(); ++i)
    worst_c = std::max(worst_c, std::abs(dec.frame().compression[i] -
                                         b->frame.out_compression[enc->decoded_to_source()[i]]));
  EXPECT_LE(worst_c, 0.5f / 255.0f + 1e-6f);
}

// The integer formats carry Draco's own q: after any run of deltas a client holds exactly the
// floats a keyframe of the same frame decodes to (bit for bit), positions and compression.
TEST_P(KeyframeAtLevel, IntegerDeltasReproduceDracoQuantisationExactly) {
  for (DeltaFormat format : {DeltaFormat::kFromPrevious, DeltaFormat::kFromKeyframe}) {
    SCOPED_TRACE(format == DeltaFormat::kFromPrevious ? "from previous" : "from keyframe");
    const HandFrame* first = CurledHand(GetParam(), 60.0f);
    HANDCAST_REQUIRE_ASSET(first, "WebXR hand not installed");
    FrameCodecOptions o = OptionsFor(*first);
    o.delta_format = format;
    const std::size_t n = first->plan->output_vertex_count();
    auto enc = FrameEncoder::Create(o, first->plan->output_indices(), n);
    auto reference = FrameEncoder::Create(o, first->plan->output_indices(), n);
    ASSERT_TRUE(enc.ok() && reference.ok());
    std::vector<std::uint8_t> bytes;
    EXPECT_FALSE(
        enc->EncodeDelta(first->frame.out_positions_m, first->frame.out_compression, bytes).ok())
        << "an integer delta before any keyframe";
    ASSERT_TRUE(enc->EncodeKeyframe(first->frame.out_positions_m, first->frame.out_normals,
                                    first->frame.out_compression, bytes)
                    .ok());
    FrameDecoder dec(o);
    ASSERT_TRUE(dec.Decode(bytes).ok());
    FrameDecoder no_stream;  // without the stream's quantisation
    ASSERT_TRUE(no_stream.Decode(bytes).ok());
    for (float deg : {30.0f, 0.0f, 60.0f, 30.0f}) {
      const HandFrame* h = CurledHand(GetParam(), deg);
      ASSERT_TRUE(h);
      ASSERT_TRUE(enc->EncodeDelta(h->frame.out_positions_m, h->frame.out_compression, bytes).ok());
      ASSERT_EQ(*dec.Decode(bytes), PayloadKind::kDelta);
      EXPECT_FALSE(no_stream.Decode(bytes).ok());
      std::vector<std::uint8_t> key;
      ASSERT_TRUE(reference
                      ->EncodeKeyframe(h->frame.out_positions_m, h->frame.out_normals,
                                       h->frame.out_compression, key)
                      .ok());
      DecodedFrame want;
      ASSERT_TRUE(DecodeKeyframe(key, want).ok());
      ASSERT_EQ(dec.frame().vertex_count(), want.vertex_count());
      for (std::size_t i = 0; i < want.vertex_count(); ++i) {
        ASSERT_EQ(dec.frame().positions_m[i], want.positions_m[i])
            << deg << "° vertex " << i << " got " << dec.frame().positions_m[i].x << " "
            << dec.frame().positions_m[i].y << " " << dec.frame().positions_m[i].z << " want "
            << want.positions_m[i].x << " " << want.positions_m[i].y << " " << want.positions_m[i].z
            << " step " << o.box.StepM(o.position_bits);
        ASSERT_EQ(dec.frame().compression[i], want.compression[i]) << deg << "° vertex " << i;
      }
    }
    if (format == DeltaFormat::kFromPrevious) {
      dec.NoteFrameLost();
      EXPECT_TRUE(dec.needs_keyframe());
      EXPECT_FALSE(dec.Decode(bytes).ok());
    }
  }
}

// A stream's default (kFromKeyframe, stretch on) reconstructs exactly what kPositions updates on
// the same grid decode to, positions and stretch, with the client knowing only the grid the
// stream record carries (box, position_bits, compression_bits).
TEST_P(KeyframeAtLevel, FromKeyframeDecodesToThePositionsOfFloatUpdates) {
  const HandFrame* first = CurledHand(GetParam(), 60.0f);
  HANDCAST_REQUIRE_ASSET(first, "WebXR hand not installed");
  FrameCodecOptions floats = OptionsFor(*first);
  FrameCodecOptions ints = floats;
  ints.delta_format = DeltaFormat::kFromKeyframe;
  const std::size_t n = first->plan->output_vertex_count();
  auto ef = FrameEncoder::Create(floats, first->plan->output_indices(), n);
  auto ei = FrameEncoder::Create(ints, first->plan->output_indices(), n);
  ASSERT_TRUE(ef.ok() && ei.ok());
  FrameCodecOptions record;  // what a client learns from the stream record, nothing more
  record.box = ei->options().box;
  record.position_bits = ints.position_bits;
  record.compression_bits = ints.compression_bits;
  FrameDecoder df, di(record);
  std::vector<std::uint8_t> bf, bi;
  ASSERT_TRUE(ef->EncodeKeyframe(first->frame.out_positions_m, first->frame.out_normals,
                                 first->frame.out_compression, bf)
                  .ok());
  ASSERT_TRUE(ei->EncodeKeyframe(first->frame.out_positions_m, first->frame.out_normals,
                                 first->frame.out_compression, bi)
                  .ok());
  ASSERT_TRUE(df.Decode(bf).ok() && di.Decode(bi).ok());
  for (float deg : {30.0f, 0.0f, 60.0f, 30.0f, 0.0f}) {
    const HandFrame* h = CurledHand(GetParam(), deg);
    ASSERT_TRUE(h);
    ASSERT_TRUE(ef->EncodeDelta(h->frame.out_positions_m, h->frame.out_compression, bf).ok());
    ASSERT_TRUE(ei->EncodeDelta(h->frame.out_positions_m, h->frame.out_compression, bi).ok());
    ASSERT_EQ(*df.Decode(bf), PayloadKind::kDelta);
    ASSERT_EQ(*di.Decode(bi), PayloadKind::kDelta);
    ASSERT_EQ(di.frame().vertex_count(), df.frame().vertex_count());
    for (std::size_t i = 0; i < df.frame().vertex_count(); ++i) {
      ASSERT_EQ(di.frame().positions_m[i], df.frame().positions_m[i]) << deg << "° vertex " << i;
      ASSERT_EQ(di.frame().compression[i], df.frame().compression[i]) << deg << "° vertex " << i;
    }
    EXPECT_EQ(di.frame().indices, df.frame().indices);
  }
}

INSTANTIATE_TEST_SUITE_P(Hand, KeyframeAtLevel, ::testing::Values(0, 1, 2));

// The probe's claim: the keyframe order depends on the connectivity only, so the transmitted
// keyframe (no index attribute) decodes in the probe's order at every speed and attribute set.
// Level 0 has the asset's seams (coincident vertices) and normals that tell them apart.
TEST(FrameEncoder, KeyframeOrderHoldsForEverySpeedAndAttributeSet) {
  for (int level : {0, 1}) {
    const HandFrame* h = CurledHand(level);
    HANDCAST_REQUIRE_ASSET(h, "WebXR hand not installed");
    for (int speed = 0; speed <= 10; ++speed)
      for (int layout = 0; layout < 4; ++layout) {
        const bool normals = layout & 1, compression = layout & 2;
        FrameCodecOptions o = OptionsFor(*h, normals, compression);
        o.keyframe_speed = speed;
        SCOPED_TRACE("level " + std::to_string(level) + " speed " + std::to_string(speed) +
                     " normals " + std::to_string(normals) + " compression " +
                     std::to_string(compression));
        auto enc =
            FrameEncoder::Create(o, h->plan->output_indices(), h->plan->output_vertex_count());
        ASSERT_TRUE(enc.ok()) << enc.status().ToString();
        std::vector<std::uint8_t> bytes;
        ASSERT_TRUE(enc->EncodeKeyframe(h->frame.out_positions_m, NormalsIf(*h, normals),
                                        CompressionIf(*h, compression), bytes)
                        .ok());
        DecodedFrame d;
        ASSERT_TRUE(DecodeKeyframe(bytes, d).ok());
        ASSERT_EQ(d.vertex_count(), enc->decoded_vertex_count());
        const auto perm = enc->decoded_to_source();
        ASSERT_LE(MaxPositionError(d.positions_m, h->frame.out_positions_m, perm),
                  0.5f * o.box.StepM(o.position_bits) + 1e-6f * o.box.range_m);
        if (normals) {
          for (std::size_t i = 0; i < d.vertex_count(); ++i) {
            ASSERT_GT(glm::dot(glm::normalize(d.normals[i]),
                               glm::normalize(h->frame.out_normals[perm[i]])),
                      0.9999f)
                << i;
          }
        }
        if (compression) {
          for (std::size_t i = 0; i < d.vertex_count(); ++i) {
            ASSERT_NEAR(d.compression[i], h->frame.out_compression[perm[i]], 0.5f / 255.0f + 1e-6f);
          }
        }
      }
  }
}

TEST(FrameEncoder, SequentialKeyframesKeepTheSourceOrder) {
  const HandFrame* h = CurledHand(1);
  HANDCAST_REQUIRE_ASSET(h, "WebXR hand not installed");
  FrameCodecOptions o = OptionsFor(*h);
  o.keyframe_method = KeyframeMethod::kSequential;
  auto enc = FrameEncoder::Create(o, h->plan->output_indices(), h->plan->output_vertex_count());
  ASSERT_TRUE(enc.ok());
  for (std::size_t i = 0; i < enc->decoded_vertex_count(); ++i)
    ASSERT_EQ(enc->decoded_to_source()[i], i);
}

// An unused vertex is dropped by edgebreaker; the encoder says so and deltas follow suit.
TEST(FrameEncoder, UnusedVerticesAreDroppedAndReported) {
  FrameCodecOptions o;
  o.box = QuantizationBoxForReach({0, 0, 0}, 1.0f).value();
  o.normals = false;
  o.delta_format = DeltaFormat::kPositions;
  const std::vector<std::uint32_t> quad = {0, 1, 2, 0, 2, 3};  // vertex 4 unused
  auto enc = FrameEncoder::Create(o, quad, 5);
  ASSERT_TRUE(enc.ok()) << enc.status().ToString();
  EXPECT_EQ(enc->decoded_vertex_count(), 4u);
  for (std::uint32_t s : enc->decoded_to_source()) EXPECT_LT(s, 4u);
  const std::vector<glm::vec3> p = {
      {0, 0, 0}, {0.5f, 0, 0}, {0.5f, 0.5f, 0}, {0, 0.5f, 0}, {0.9f, 0.9f, 0.9f}};
  std::vector<std::uint8_t> key, delta;
  ASSERT_TRUE(enc->EncodeKeyframe(p, {}, {}, key).ok());
  ASSERT_TRUE(enc->EncodeDelta(p, {}, delta).ok());
  FrameDecoder dec;
  ASSERT_TRUE(dec.Decode(key).ok());
  EXPECT_EQ(dec.frame().vertex_count(), 4u);
  ASSERT_TRUE(dec.Decode(delta).ok());
  const float step = o.box.StepM(o.position_bits);
  for (std::size_t i = 0; i < 4; ++i)
    EXPECT_LE(glm::distance(dec.frame().positions_m[i], p[enc->decoded_to_source()[i]]), step);
}

TEST(FrameEncoder, ClampsPositionsOutsideTheBoxAndCountsThem) {
  FrameCodecOptions o;
  o.box = QuantizationBoxForReach({0, 0, 0}, 0.5f).value();  // [-0.5, 0.5]^3
  o.normals = false;
  o.delta_format = DeltaFormat::kPositions;
  auto enc = FrameEncoder::Create(o, std::vector<std::uint32_t>{0, 1, 2}, 3);
  ASSERT_TRUE(enc.ok());
  const std::vector<glm::vec3> p = {{0, 0, 0}, {2.0f, 0, 0}, {NAN, 0.1f, -9.0f}};
  std::vector<std::uint8_t> key;
  ASSERT_TRUE(enc->EncodeKeyframe(p, {}, {}, key).ok());
  EXPECT_EQ(enc->last_clamped_count(), 2u);
  ASSERT_TRUE(enc->EncodeDelta(p, {}, key).ok());
  EXPECT_EQ(enc->last_clamped_count(), 2u);
  std::vector<glm::vec3> out(3);
  ASSERT_TRUE(DecodeDelta(key, out, {}).ok());
  const auto perm = enc->decoded_to_source();
  for (std::size_t i = 0; i < 3; ++i) {
    const glm::vec3 want = perm[i] == 0   ? glm::vec3(0, 0, 0)
                           : perm[i] == 1 ? glm::vec3(0.5f, 0, 0)
                                          : glm::vec3(-0.5f, 0.1f, -0.5f);
    EXPECT_NEAR(glm::distance(out[i], want), 0.0f, 1e-4f) << i;
  }
}

TEST(FrameDecoder, RefusesDeltasThatDoNotFitTheKeyframe) {
  FrameCodecOptions o;
  o.box = QuantizationBoxForReach({0, 0, 0}, 1.0f).value();
  o.normals = false;
  o.delta_format = DeltaFormat::kPositions;
  auto tri = FrameEncoder::Create(o, std::vector<std::uint32_t>{0, 1, 2}, 3);
  auto quad = FrameEncoder::Create(o, std::vector<std::uint32_t>{0, 1, 2, 0, 2, 3}, 4);
  ASSERT_TRUE(tri.ok() && quad.ok());
  const std::vector<glm::vec3> p = {{0, 0, 0}, {0.5f, 0, 0}, {0.5f, 0.5f, 0}, {0, 0.5f, 0}};
  std::vector<std::uint8_t> tri_key, tri_delta, quad_delta;
  ASSERT_TRUE(tri->EncodeKeyframe(std::span(p).first(3), {}, {}, tri_key).ok());
  ASSERT_TRUE(tri->EncodeDelta(std::span(p).first(3), {}, tri_delta).ok());
  ASSERT_TRUE(quad->EncodeDelta(p, {}, quad_delta).ok());

  FrameDecoder dec;
  auto r = dec.Decode(tri_delta);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("before any keyframe"), std::string::npos);
  ASSERT_TRUE(dec.Decode(tri_key).ok());
  r = dec.Decode(quad_delta);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("4 points, expected 3"), std::string::npos);
  EXPECT_EQ(dec.frame().vertex_count(), 3u);  // the keyframe is kept
  EXPECT_TRUE(dec.Decode(tri_delta).ok());

  DecodedFrame f;
  EXPECT_EQ(DecodeKeyframe(tri_delta, f).code(), StatusCode::kParseError);  // a point cloud
  std::vector<glm::vec3> out(3);
  EXPECT_EQ(DecodeDelta(tri_key, out, {}).code(), StatusCode::kParseError);  // a mesh
}

// Bytes from the network: random bytes, every truncation and single-byte corruptions of real
// payloads give an error or a frame, never a crash (ASan/UBSan builds check the "never").
TEST(FrameDecoder, SurvivesGarbageTruncationAndCorruption) {
  const HandFrame* h = CurledHand(0);
  HANDCAST_REQUIRE_ASSET(h, "WebXR hand not installed");
  auto enc = FrameEncoder::Create(OptionsFor(*h), h->plan->output_indices(),
                                  h->plan->output_vertex_count());
  ASSERT_TRUE(enc.ok());
  std::vector<std::uint8_t> key, delta;
  ASSERT_TRUE(enc->EncodeKeyframe(h->frame.out_positions_m, h->frame.out_normals,
                                  h->frame.out_compression, key)
                  .ok());
  ASSERT_TRUE(enc->EncodeDelta(h->frame.out_positions_m, h->frame.out_compression, delta).ok());

  for (DeltaFormat format : {DeltaFormat::kFromPrevious, DeltaFormat::kFromKeyframe}) {
    FrameCodecOptions io = OptionsFor(*h);
    io.delta_format = format;
    auto ienc = FrameEncoder::Create(io, h->plan->output_indices(), h->plan->output_vertex_count());
    ASSERT_TRUE(ienc.ok());
    std::vector<std::uint8_t> ikey, idelta;
    ASSERT_TRUE(ienc->EncodeKeyframe(h->frame.out_positions_m, h->frame.out_normals,
                                     h->frame.out_compression, ikey)
                    .ok());
    ASSERT_TRUE(ienc->EncodeDelta(h->frame.out_positions_m, h->frame.out_compression, idelta).ok());
    FrameDecoder idec(io);
    std::mt19937 irng(11);
    for (int round = 0; round < 300; ++round) {
      ASSERT_TRUE(idec.Decode(ikey).ok());
      std::vector<std::uint8_t> bad = idelta;
      bad[irng() % bad.size()] ^= static_cast<std::uint8_t>(1 + irng() % 255);
      (void)idec.Decode(bad);
      (void)idec.Decode(std::span(idelta).first(irng() % idelta.size()));
    }
  }

  std::mt19937 rng(7);
  std::vector<std::uint8_t> junk(4096);
  for (int round = 0; round < 200; ++round) {
    for (auto& b : junk) b = static_cast<std::uint8_t>(rng());
    if (round % 2) std::copy_n("DRACO", 5, junk.begin());  // past the magic
    FrameDecoder dec;
    EXPECT_FALSE(dec.Decode(std::span(junk).first(rng() % junk.size())).ok());
  }
  FrameDecoder dec;
  EXPECT_FALSE(dec.Decode({}).ok());
  for (const auto* payload : {&key, &delta}) {
    ASSERT_TRUE(dec.Decode(key).ok());
    for (std::size_t len = 0; len < payload->size(); len += 1 + len / 16)
      EXPECT_FALSE(dec.Decode(std::span(*payload).first(len)).ok()) << len;
    std::vector<std::uint8_t> bad = *payload;
    for (int round = 0; round < 300; ++round) {
      bad = *payload;
      bad[rng() % bad.size()] ^= static_cast<std::uint8_t>(1 + rng() % 255);
      (void)dec.Decode(bad);  // either is fine; no crash
    }
  }
  ASSERT_TRUE(dec.Decode(key).ok());
  EXPECT_EQ(dec.frame().vertex_count(), h->plan->output_vertex_count());
}

// The stock decoder (Debian package `draco`) reads our keyframes: its PLY has every vertex.
TEST(DracoDecoderCli, DecodesKeyframes) {
  HANDCAST_REQUIRE_ASSET(std::system("command -v draco_decoder > /dev/null 2>&1") == 0,
                         "draco_decoder not installed (Debian package draco)");
  const HandFrame* h = CurledHand(2);
  HANDCAST_REQUIRE_ASSET(h, "WebXR hand not installed");
  auto enc = FrameEncoder::Create(OptionsFor(*h), h->plan->output_indices(),
                                  h->plan->output_vertex_count());
  ASSERT_TRUE(enc.ok());
  std::vector<std::uint8_t> key, delta;
  ASSERT_TRUE(enc->EncodeKeyframe(h->frame.out_positions_m, h->frame.out_normals,
                                  h->frame.out_compression, key)
                  .ok());
  ASSERT_TRUE(enc->EncodeDelta(h->frame.out_positions_m, h->frame.out_compression, delta).ok());
  const auto dir =
      std::filesystem::temp_directory_path() / ("handcast-codec-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  auto run = [&](const std::vector<std::uint8_t>& bytes, const std::string& name) {
    const auto drc = dir / (name + ".drc"), ply = dir / (name + ".ply");
    std::ofstream(drc, std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes.data()),
               static_cast<std::streamsize>(bytes.size()));
    const std::string cmd =
        "draco_decoder -i '" + drc.string() + "' -o '" + ply.string() + "' > /dev/null 2>&1";
    EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
    std::ifstream in(ply, std::ios::binary);
    std::string line;
    long vertices = -1, faces = -1;
    while (std::getline(in, line) && line.rfind("end_header", 0) != 0) {
      std::istringstream words(line);
      std::string w, what;
      long count = 0;
      if (words >> w >> what >> count && w == "element")
        (what == "vertex" ? vertices : faces) = count;
    }
    return std::make_pair(vertices, faces);
  };
  const auto [v, f] = run(key, "keyframe");
  EXPECT_EQ(v, static_cast<long>(h->plan->output_vertex_count()));
  EXPECT_EQ(f, static_cast<long>(h->plan->output_indices().size() / 3));
  const auto [pv, pf] = run(delta, "delta");  // a point cloud: vertices, no faces
  EXPECT_EQ(pv, static_cast<long>(enc->decoded_vertex_count()));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace handcast
