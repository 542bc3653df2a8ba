// The C++ codec beyond the vectors: the shared-payload FRAME path, error texts that name the
// field, the sizes of PROTOCOL.md's message table, UTF-8, clock sync, and a random round trip.
#include "protocol/cpp/codec.h"

#include <gtest/gtest.h>

#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "protocol/cpp/clock_sync.h"
#include "protocol/cpp/message.h"
#include "protocol/cpp/utf8.h"

namespace handcast::protocol {
namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes Encode(const Message& m) {
  Bytes out;
  EncodeMessage(m, out);
  return out;
}

FrameHeader SampleFrameHeader() {
  FrameHeader h;
  h.stream_id = 3;
  h.sequence = 123456789012345ull;
  h.lod = 2;
  h.keyframe = true;
  h.normals = true;
  h.capture_us = 1700000000000000ull;
  h.receipt_us = h.capture_us + 800;
  h.encode_done_us = h.capture_us + 1700;
  h.dropped_since_last = 2;
  h.send_us = h.capture_us + 1800;
  return h;
}

TEST(ProtocolFrame, HeaderInFrontOfASharedPayloadIsTheWholeMessage) {
  const Bytes payload = {'D', 'R', 'A', 'C', 'O', 2, 2, 1, 1, 0, 0, 0, 9, 8, 7};
  const FrameHeader h = SampleFrameHeader();
  const Bytes whole = Encode(Frame{h, payload});
  ASSERT_EQ(whole.size(), kFrameHeaderBytes + payload.size());

  Bytes header = {0x55};
  EncodeFrameHeader(h, payload.size(), header);
  ASSERT_EQ(header.size(), 1 + kFrameHeaderBytes);
  header.erase(header.begin());
  header.insert(header.end(), payload.begin(), payload.end());
  EXPECT_EQ(header, whole);

  std::array<std::uint8_t, kFrameHeaderBytes> fixed{};
  EncodeFrameHeader(h, payload.size(), fixed);
  EXPECT_TRUE(std::equal(fixed.begin(), fixed.end(), whole.begin()));
}

TEST(ProtocolFrame, ViewersOfOneEncodedFrameDifferOnlyInTheLastTwelveHeaderBytes) {
  FrameHeader a = SampleFrameHeader(), b = a;
  b.dropped_since_last = 40;
  b.send_us += 999;
  std::array<std::uint8_t, kFrameHeaderBytes> ha{}, hb{};
  EncodeFrameHeader(a, 1000, ha);
  EncodeFrameHeader(b, 1000, hb);
  for (std::size_t i = 0; i < kFrameHeaderBytes; ++i)
    EXPECT_EQ(ha[i] == hb[i], i < 45 || (i >= 46 && i < 49) || i > 50) << "byte " << i;
}

TEST(ProtocolFrame, ACopyOfTheSharedHeaderTakesTheViewerFields) {
  FrameHeader shared = SampleFrameHeader(), viewer = shared;
  viewer.dropped_since_last = 7;
  viewer.send_us += 12345;
  std::array<std::uint8_t, kFrameHeaderBytes> copy{}, expected{};
  EncodeFrameHeader(shared, 500, copy);
  SetFrameViewerFields(copy, viewer.dropped_since_last, viewer.send_us);
  EncodeFrameHeader(viewer, 500, expected);
  EXPECT_EQ(copy, expected);
  // Flag ack (bit 4) is per viewer too: set and cleared on the copy, the other flags kept.
  shared.keyframe = true;
  viewer.keyframe = true;
  viewer.ack = true;
  EncodeFrameHeader(shared, 500, copy);
  SetFrameViewerFields(copy, viewer.dropped_since_last, viewer.send_us, true);
  EncodeFrameHeader(viewer, 500, expected);
  EXPECT_EQ(copy, expected);
  EXPECT_EQ(copy[3], 0x15);  // keyframe, normals (the sample header's), ack
  SetFrameViewerFields(copy, viewer.dropped_since_last, viewer.send_us, false);
  EXPECT_EQ(copy[3], 0x05);
}

TEST(ProtocolFrame, FrameViewPointsIntoTheInput) {
  const Bytes payload(1000, 0x5A);
  const Bytes bytes = Encode(Frame{SampleFrameHeader(), payload});
  auto view = DecodeFrameView(bytes);
  ASSERT_TRUE(view.ok()) << view.status().ToString();
  EXPECT_EQ(view->header, SampleFrameHeader());
  EXPECT_EQ(view->payload.data(), bytes.data() + kFrameHeaderBytes);
  EXPECT_EQ(view->payload.size(), payload.size());

  ErrorCode code = ErrorCode::kNone;
  auto not_a_frame = DecodeFrameView(Encode(Ping{5}), &code);
  ASSERT_FALSE(not_a_frame.ok());
  EXPECT_EQ(code, ErrorCode::kMalformed);
  EXPECT_EQ(not_a_frame.status().message(), "expected FRAME, got PING");
}

TEST(ProtocolFrame, TheLargestFrameDecodesAndOneByteMoreIsTooLarge) {
  Frame frame{SampleFrameHeader(), Bytes(kMaxFramePayloadBytes, 7)};
  Bytes bytes = Encode(frame);
  EXPECT_EQ(bytes.size(), kMaxFrameMessageBytes);
  EXPECT_TRUE(DecodeFrameView(bytes).ok());
  frame.payload.push_back(7);
  ErrorCode code = ErrorCode::kNone;
  auto decoded = DecodeMessage(Encode(frame), &code);
  ASSERT_FALSE(decoded.ok());
  EXPECT_EQ(code, ErrorCode::kTooLarge);
  EXPECT_EQ(decoded.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(decoded.status().message(), "FRAME: 4194305 bytes, the limit is 4194304");
}

// The sizes in PROTOCOL.md section 4.
TEST(ProtocolTable, MessageSizesAreTheDocumentedOnes) {
  EXPECT_EQ(Encode(Hello{1, kRoleViewer, 0, "", ""}).size(), 19u);
  EXPECT_EQ(Encode(Hello{1, kRoleViewer, 0, "abc", "de"}).size(), 24u);
  EXPECT_EQ(Encode(Welcome{}).size(), 31u);
  EXPECT_EQ(Encode(Error{ErrorCode::kTimeout, 0, 0, "", true}).size(), 17u);
  EXPECT_EQ(Encode(Ping{}).size(), 16u);
  EXPECT_EQ(Encode(Pong{}).size(), 32u);
  EXPECT_EQ(Encode(StatusReport{"{}"}).size(), 10u);
  EXPECT_EQ(Encode(StreamList{}).size(), 10u);
  EXPECT_EQ(Encode(StreamRemoved{1}).size(), 12u);
  EXPECT_EQ(Encode(Subscribe{0, "hand", 0, false, false}).size(), 19u);
  EXPECT_EQ(Encode(Unsubscribe{1}).size(), 12u);
  EXPECT_EQ(Encode(KeyframeRequest{1}).size(), 12u);
  EXPECT_EQ(Encode(Frame{SampleFrameHeader(), {}}).size(), 57u);
  EXPECT_EQ(Encode(FrameAck{1, 1, 0, 61, 0, 0}).size(), 37u);
  EXPECT_EQ(Encode(PlaybackControl{}).size(), 21u);
  EXPECT_EQ(Encode(PlaybackState{}).size(), 36u);
  EXPECT_EQ(Encode(RecordControl{1, RecordAction::kStop, ""}).size(), 15u);
  PublishSample sample{0, "hand", 0, SampleAngles{{{1, {0, 0, 0}}}, RootPose{}}};
  EXPECT_EQ(Encode(sample).size(), 23u + 4 + 2 + 14 + 28);
  sample.body = SampleJointPoses{{JointPose{}, JointPose{}}};
  EXPECT_EQ(Encode(sample).size(), 23u + 4 + 2 + 2 * 30);
}

TEST(ProtocolErrors, TextsNameTheMessageAndTheField) {
  struct Case {
    Message message;
    ErrorCode code;
    StatusCode status;
    std::string text;
  };
  const std::vector<Case> cases = {
      {Subscribe{0, std::string(129, 'n'), 0, false, false}, ErrorCode::kMalformed,
       StatusCode::kParseError, "SUBSCRIBE.stream_name: 129 bytes, the limit is 128"},
      {Subscribe{4, "hand", 0, false, false}, ErrorCode::kMalformed, StatusCode::kParseError,
       "SUBSCRIBE.stream_id: and stream_name both set; exactly one names the stream"},
      {PublishSample{2, "", 0, SampleAngles{{{0, {0, 0, 0}}, {1, {0, NAN, 0}}}, {}}},
       ErrorCode::kBadSample, StatusCode::kInvalidArgument,
       "PUBLISH_SAMPLE.joints[1].angles_rad[1]: not a finite number"},
      {PublishSample{2, "", 0, SampleAngles{{}, RootPose{{0, 0, 0}, {0, 0, 0, INFINITY}}}},
       ErrorCode::kBadSample, StatusCode::kInvalidArgument,
       "PUBLISH_SAMPLE.root.rotation[3]: not a finite number"},
      {PublishSample{2, "", 0, SampleJson{""}}, ErrorCode::kBadSample, StatusCode::kInvalidArgument,
       "PUBLISH_SAMPLE.text: empty"},
      {PlaybackControl{1, PlaybackAction::kSpeed, NAN}, ErrorCode::kMalformed,
       StatusCode::kParseError, "PLAYBACK_CONTROL.value: not a finite number"},
      {FrameAck{0, 1000, 1, 61, 850, 0}, ErrorCode::kMalformed, StatusCode::kParseError,
       "FRAME_ACK.stream_id: 0; stream ids start at 1"},
      {FrameAck{7, 0, 1, 61, 850, 0}, ErrorCode::kMalformed, StatusCode::kParseError,
       "FRAME_ACK.sequence: 0; FRAME sequences start at 1"},
      {FrameAck{7, 1000, 8, 61, 850, 0}, ErrorCode::kMalformed, StatusCode::kParseError,
       "FRAME_ACK.lod: 8, expected 0..7"},
      {KeyframeRequest{0}, ErrorCode::kMalformed, StatusCode::kParseError,
       "KEYFRAME_REQUEST.stream_id: 0; stream ids start at 1"},
      {Hello{1, 0, 0, "", ""}, ErrorCode::kMalformed, StatusCode::kParseError,
       "HELLO.roles: 0; at least one of viewer 0x01, publisher 0x02, controller 0x04"},
      {StreamList{
           {StreamInfo{
                1, "a", "", StreamKind::kLive, StreamState::kPlaying, false, false, false, {10}},
            StreamInfo{2,
                       "b",
                       "",
                       StreamKind::kLive,
                       StreamState::kPlaying,
                       false,
                       false,
                       false,
                       {1, 2, 3, 4, 5, 6, 7, 8, 9}}}},
       ErrorCode::kMalformed, StatusCode::kParseError,
       "STREAM_LIST.streams[1].lod_count: 9, expected 1..8"},

  };
  for (const Case& c : cases) {
    ErrorCode code = ErrorCode::kNone;
    auto decoded = DecodeMessage(Encode(c.message), &code);
    ASSERT_FALSE(decoded.ok()) << c.text;
    EXPECT_EQ(code, c.code) << c.text;
    EXPECT_EQ(decoded.status().code(), c.status) << c.text;
    EXPECT_EQ(decoded.status().message(), c.text);
  }
}

StreamInfo GridRecord() {
  StreamInfo s;
  s.stream_id = 3;
  s.name = "webxr";
  s.vertex_counts = {4630, 18514};
  s.grid_origin_m = {-0.141235f, 1.208765f, -0.441235f};
  s.grid_range_m = 0.28247f;
  s.position_bits = 14;
  s.compression_bits = 10;
  s.delta_format = DeltaFormat::kFromKeyframe;
  return s;
}

TEST(ProtocolStreamGrid, RecordCarriesTheGridBitForBit) {
  const StreamInfo s = GridRecord();
  const Bytes bytes = Encode(StreamAdvertise{s});
  // 8 header + 7 + "webxr" (2 + 5) + "" (2) + lod_count 1 + 2 × 4 + grid 19.
  ASSERT_EQ(bytes.size(), 8u + 7 + 7 + 2 + 1 + 8 + 19);
  auto decoded = DecodeMessage(bytes);
  ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
  const auto& got = std::get<StreamAdvertise>(*decoded).stream;
  EXPECT_EQ(got, s);
  for (int a = 0; a < 3; ++a)
    EXPECT_EQ(std::bit_cast<std::uint32_t>(got.grid_origin_m[static_cast<std::size_t>(a)]),
              std::bit_cast<std::uint32_t>(s.grid_origin_m[static_cast<std::size_t>(a)]));
  EXPECT_EQ(std::bit_cast<std::uint32_t>(got.grid_range_m),
            std::bit_cast<std::uint32_t>(s.grid_range_m));
  // The grid's extremes are accepted.
  for (std::uint8_t bits : {std::uint8_t{8}, std::uint8_t{24}}) {
    StreamInfo t = s;
    t.position_bits = bits;
    t.compression_bits = bits == 8 ? 4 : 16;
    t.delta_format = bits == 8 ? DeltaFormat::kPositions : DeltaFormat::kFromPrevious;
    auto d = DecodeMessage(Encode(StreamList{{s, t}}));
    ASSERT_TRUE(d.ok()) << d.status().ToString();
    EXPECT_EQ(std::get<StreamList>(*d).streams.at(1), t);
  }
}

TEST(ProtocolStreamGrid, InvalidGridsAreRefusedNamingTheField) {
  struct Case {
    void (*mutate)(StreamInfo&);
    std::string text;
  };
  const std::vector<Case> cases = {
      {[](StreamInfo& s) { s.grid_origin_m[1] = NAN; },
       "STREAM_ADVERTISE.stream.grid_origin_m[1]: not a finite number"},
      {[](StreamInfo& s) { s.grid_origin_m[2] = -INFINITY; },
       "STREAM_ADVERTISE.stream.grid_origin_m[2]: not a finite number"},
      {[](StreamInfo& s) { s.grid_range_m = 0.0f; },
       "STREAM_ADVERTISE.stream.grid_range_m: expected a finite number > 0"},
      {[](StreamInfo& s) { s.grid_range_m = -0.5f; },
       "STREAM_ADVERTISE.stream.grid_range_m: expected a finite number > 0"},
      {[](StreamInfo& s) { s.grid_range_m = INFINITY; },
       "STREAM_ADVERTISE.stream.grid_range_m: expected a finite number > 0"},
      {[](StreamInfo& s) { s.grid_range_m = NAN; },
       "STREAM_ADVERTISE.stream.grid_range_m: expected a finite number > 0"},
      {[](StreamInfo& s) { s.position_bits = 7; },
       "STREAM_ADVERTISE.stream.position_bits: 7, expected 8..24"},
      {[](StreamInfo& s) { s.position_bits = 25; },
       "STREAM_ADVERTISE.stream.position_bits: 25, expected 8..24"},
      {[](StreamInfo& s) { s.compression_bits = 3; },
       "STREAM_ADVERTISE.stream.compression_bits: 3, expected 4..16"},
      {[](StreamInfo& s) { s.compression_bits = 17; },
       "STREAM_ADVERTISE.stream.compression_bits: 17, expected 4..16"},
      {[](StreamInfo& s) { s.delta_format = static_cast<DeltaFormat>(0); },
       "STREAM_ADVERTISE.stream.delta_format: 0 is not a defined value"},
      {[](StreamInfo& s) { s.delta_format = static_cast<DeltaFormat>(4); },
       "STREAM_ADVERTISE.stream.delta_format: 4 is not a defined value"},
  };
  for (const Case& c : cases) {
    StreamInfo s = GridRecord();
    c.mutate(s);
    ErrorCode code = ErrorCode::kNone;
    auto decoded = DecodeMessage(Encode(StreamAdvertise{s}), &code);
    ASSERT_FALSE(decoded.ok()) << c.text;
    EXPECT_EQ(code, ErrorCode::kMalformed) << c.text;
    EXPECT_EQ(decoded.status().message(), c.text);
  }
  // A record in the layout before the grid (19 bytes short) is truncated.
  Bytes bytes = Encode(StreamAdvertise{GridRecord()});
  bytes.resize(bytes.size() - 19);
  const auto n = static_cast<std::uint32_t>(bytes.size() - 8);
  bytes[4] = static_cast<std::uint8_t>(n);
  bytes[5] = static_cast<std::uint8_t>(n >> 8);
  ErrorCode code = ErrorCode::kNone;
  auto decoded = DecodeMessage(bytes, &code);
  ASSERT_FALSE(decoded.ok());
  EXPECT_EQ(code, ErrorCode::kMalformed);
  EXPECT_NE(decoded.status().message().find("grid_origin_m"), std::string::npos)
      << decoded.status().message();
}

TEST(ProtocolErrors, HeaderFailuresSayWhatWasExpected) {
  const Bytes http = {'G', 'E', 'T', ' ', '/', ' ', 'H', 'T', 'T', 'P'};
  ErrorCode code = ErrorCode::kNone;
  auto decoded = DecodeMessage(http, &code);
  EXPECT_EQ(code, ErrorCode::kMalformed);
  EXPECT_EQ(decoded.status().message(),
            "header.magic: 0x47, expected 0xc8 (not a handcast message)");
  Bytes v2 = Encode(Ping{1});
  v2[1] = 2;
  decoded = DecodeMessage(v2, &code);
  EXPECT_EQ(code, ErrorCode::kUnsupportedVersion);
  EXPECT_EQ(decoded.status().code(), StatusCode::kUnsupported);
  EXPECT_EQ(decoded.status().message(),
            "header.version: 2, this peer reads version 1 (protocol versions 1..1, WebSocket "
            "subprotocol handcast.v1)");
}

TEST(ProtocolErrors, ErrorTextIsCutAtACodePointAndStillDecodes) {
  const std::string text = std::string(kMaxErrorTextBytes - 1, 'a') + "\xC3\xA9";  // "...é"
  auto decoded = DecodeMessage(Encode(Error{ErrorCode::kBadSample, 0x40, 2, text, false}));
  ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
  EXPECT_EQ(std::get<Error>(*decoded).text, std::string(kMaxErrorTextBytes - 1, 'a'));
}

TEST(ProtocolErrors, HeaderLimitCanBeLoweredByTheReceiver) {
  const Bytes frame = Encode(Frame{SampleFrameHeader(), Bytes(kMaxControlMessageBytes, 1)});
  ErrorCode code = ErrorCode::kNone;
  EXPECT_TRUE(DecodeHeader(frame).ok());
  auto header = DecodeHeader(frame, kMaxControlMessageBytes, &code);
  ASSERT_FALSE(header.ok());
  EXPECT_EQ(code, ErrorCode::kTooLarge);
  EXPECT_EQ(header.status().message(), "FRAME: 65593 bytes, the limit is 65536");
}

// FRAME_ACK (PROTOCOL.md section 5): 29 payload bytes at the documented offsets, no flags.
TEST(ProtocolFrameAck, FieldsAreAtTheDocumentedOffsets) {
  const FrameAck ack{7, 1000, 1, 61, 850, 1700000000002400ull};
  const Bytes bytes = Encode(ack);
  ASSERT_EQ(bytes.size(), 37u);
  EXPECT_EQ(bytes[2], 0x24);
  EXPECT_EQ(bytes[3], 0x00);
  EXPECT_EQ(bytes[4], 29);
  EXPECT_EQ(bytes[8 + 0], 7);     // stream_id
  EXPECT_EQ(bytes[8 + 4], 0xE8);  // sequence 1000 = 0x3e8
  EXPECT_EQ(bytes[8 + 5], 0x03);
  EXPECT_EQ(bytes[8 + 12], 1);     // lod
  EXPECT_EQ(bytes[8 + 13], 61);    // bytes
  EXPECT_EQ(bytes[8 + 17], 0x52);  // decode_us 850 = 0x352
  EXPECT_EQ(bytes[8 + 18], 0x03);
  EXPECT_EQ(bytes[8 + 21], 0x60);  // send_us, low byte
  auto decoded = DecodeMessage(bytes);
  ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
  EXPECT_EQ(std::get<FrameAck>(*decoded), ack);
  EXPECT_EQ(TypeOf(*decoded), MessageType::kFrameAck);
  EXPECT_STREQ(MessageTypeName(MessageType::kFrameAck), "FRAME_ACK");
  EXPECT_TRUE(IsKnownMessageType(0x24));
  EXPECT_FALSE(IsKnownMessageType(0x25));
  // The highest lod decodes; flag bit 0 (counted) needs its field; exactly 29 bytes without.
  EXPECT_TRUE(
      DecodeMessage(Encode(FrameAck{1, 1, static_cast<std::uint8_t>(kMaxLods - 1), 0, 0, 0})).ok());
  ErrorCode code = ErrorCode::kNone;
  Bytes flagged = bytes;
  flagged[3] = 0x01;
  auto refused = DecodeMessage(flagged, &code);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(code, ErrorCode::kMalformed);
  EXPECT_EQ(refused.status().message(), "FRAME_ACK.frames: truncated: needs 2 bytes, 0 left");
  flagged[3] = 0x02;
  refused = DecodeMessage(flagged, &code);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().message(), "FRAME_ACK.flags: 0x02: bits 0x02 are not defined");
  Bytes longer = bytes;
  longer.push_back(0);
  longer[4] = 30;
  refused = DecodeMessage(longer, &code);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().message(), "FRAME_ACK.payload: 1 bytes after the last field");
  Bytes shorter(bytes.begin(), bytes.end() - 1);
  shorter[4] = 28;
  refused = DecodeMessage(shorter, &code);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().message(), "FRAME_ACK.send_us: truncated: needs 8 bytes, 7 left");
}

// Flag counted: a u16 `frames` after send_us (31 payload bytes), at least 1.
TEST(ProtocolFrameAck, CountedAckCarriesTheFramesItCovers) {
  FrameAck ack{7, 1004, 1, 61, 850, 1700000000002466ull};
  ack.frames = 4;
  const Bytes bytes = Encode(ack);
  ASSERT_EQ(bytes.size(), 39u);
  EXPECT_EQ(bytes[3], 0x01);
  EXPECT_EQ(bytes[4], 31);
  EXPECT_EQ(bytes[8 + 29], 4);
  EXPECT_EQ(bytes[8 + 30], 0);
  auto decoded = DecodeMessage(bytes);
  ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
  EXPECT_EQ(std::get<FrameAck>(*decoded), ack);
  Bytes zero = bytes;
  zero[8 + 29] = 0;
  ErrorCode code = ErrorCode::kNone;
  auto refused = DecodeMessage(zero, &code);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(code, ErrorCode::kMalformed);
  EXPECT_EQ(refused.status().message(),
            "FRAME_ACK.frames: 0; a counted FRAME_ACK covers at least the FRAME it names");
}

TEST(ProtocolSubscribe, AutoLodIsFlagBitTwoAndTakesAnyLod) {
  const Subscribe plain{1, "", 2, true, false, false};
  const Subscribe autolod{1, "", 255, true, false, true};
  EXPECT_EQ(Encode(plain)[3], 0x01);
  EXPECT_EQ(Encode(autolod)[3], 0x05);
  for (const Subscribe& s : {plain, autolod}) {
    auto decoded = DecodeMessage(Encode(s));
    ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
    EXPECT_EQ(std::get<Subscribe>(*decoded), s);
  }
  Bytes bit4 = Encode(autolod);
  bit4[3] = 0x15;
  ErrorCode code = ErrorCode::kNone;
  auto refused = DecodeMessage(bit4, &code);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(code, ErrorCode::kMalformed);
  EXPECT_EQ(refused.status().message(), "SUBSCRIBE.flags: 0x15: bits 0x10 are not defined");
}

// Issue 11: flag bit 3 announces the u32 options after lod (never 0); the codec keeps any bit.
TEST(ProtocolSubscribe, OptionsAreFlagBitThreeAndAU32AfterLod) {
  const Subscribe off{0, "hand", 1, true, false, false, kOptionNoWrinkles};
  const Bytes bytes = Encode(off);
  EXPECT_EQ(bytes[3], 0x09);
  EXPECT_EQ(bytes.size(), Encode(Subscribe{0, "hand", 1, true, false, false}).size() + 4);
  auto decoded = DecodeMessage(bytes);
  ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
  EXPECT_EQ(std::get<Subscribe>(*decoded), off);
  Bytes zero = bytes;
  std::fill(zero.end() - 4, zero.end(), 0);
  auto refused = DecodeMessage(zero);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().message(),
            "SUBSCRIBE.options: 0 with its flag set (no options: flag clear)");
  auto unknown = DecodeMessage(Encode(Subscribe{0, "hand", 1, true, false, false, 0x80000001u}));
  ASSERT_TRUE(unknown.ok());
  EXPECT_EQ(std::get<Subscribe>(*unknown).options, 0x80000001u);
  EXPECT_EQ(OptionNames(0x80000001u), "no_wrinkles, 0x80000000");
}

TEST(ProtocolCapabilities, BitsAreTheDocumentedOnes) {
  EXPECT_EQ(kCapDeltaFrames, 0x0001u);
  EXPECT_EQ(kCapRecording, 0x0200u);
  EXPECT_EQ(kCapFrameAck, 0x0400u);
  EXPECT_EQ(kCapAutoLod, 0x0800u);
  EXPECT_EQ(kCapRootFrames, 0x1000u);
  EXPECT_EQ(kCapSparseAcks, 0x2000u);
  EXPECT_EQ(kCapMeshoptUpdates, 0x4000u);
  const std::uint32_t all[] = {
      kCapDeltaFrames,     kCapStretch,       kCapNormals,           kCapStatus,
      kCapSamplesJson,     kCapSamplesAngles, kCapSamplesJointPoses, kCapSamplesLeap,
      kCapPlaybackControl, kCapRecording,     kCapFrameAck,          kCapAutoLod,
      kCapRootFrames,      kCapSparseAcks,    kCapMeshoptUpdates};
  std::uint32_t seen = 0;
  for (std::uint32_t bit : all) {
    EXPECT_EQ(seen & bit, 0u);
    seen |= bit;
  }
  EXPECT_EQ(seen, 0x7FFFu);
  // Capabilities travel as they are, the new bits too.
  const Hello hello{1, kRoleViewer, kCapDeltaFrames | kCapFrameAck | kCapAutoLod, "", "v"};
  auto decoded = DecodeMessage(Encode(hello));
  ASSERT_TRUE(decoded.ok());
  EXPECT_EQ(std::get<Hello>(*decoded).capabilities, 0x0C01u);
}

TEST(ProtocolNames, EnumsAndCodesHaveTheirSpecNames) {
  EXPECT_STREQ(MessageTypeName(MessageType::kKeyframeRequest), "KEYFRAME_REQUEST");
  EXPECT_EQ(MessageTypeName(static_cast<MessageType>(0x7F)), nullptr);
  EXPECT_TRUE(IsKnownMessageType(0x40));
  EXPECT_FALSE(IsKnownMessageType(0x41));
  EXPECT_STREQ(ErrorCodeName(ErrorCode::kTooManyConnections), "too_many_connections");
  EXPECT_STREQ(ErrorCodeName(static_cast<ErrorCode>(999)), "unknown");
  EXPECT_STREQ(StreamStateName(StreamState::kPublisherGone), "publisher_gone");
  EXPECT_STREQ(DeltaFormatName(DeltaFormat::kFromKeyframe), "from_keyframe");
  EXPECT_EQ(DeltaFormatName(static_cast<DeltaFormat>(4)), nullptr);
  EXPECT_STREQ(SampleFormatName(SampleFormat::kJointPoses), "joint_poses");
  EXPECT_EQ(FormatOf(SampleBody{SampleLeap{}}), SampleFormat::kLeap);
  EXPECT_EQ(WebSocketCloseCode(ErrorCode::kTooLarge), 1009);
  EXPECT_EQ(WebSocketCloseCode(ErrorCode::kShuttingDown), 1001);
  EXPECT_TRUE(ErrorClosesConnection(ErrorCode::kNotAuthenticated));
  EXPECT_FALSE(ErrorClosesConnection(ErrorCode::kUnknownStream));
}

TEST(ProtocolUtf8, AcceptsWellFormedSequencesOnly) {
  for (const char* ok :
       {"", "plain", "\x7F", "\xC2\x80", "\xDF\xBF", "\xE0\xA0\x80", "\xED\x9F\xBF", "\xEE\x80\x80",
        "\xEF\xBF\xBF", "\xF0\x90\x80\x80", "\xF4\x8F\xBF\xBF", "left hand \xE2\x9C\x8B"})
    EXPECT_TRUE(IsValidUtf8(ok)) << ok;
  for (const char* bad :
       {"\x80", "\xBF", "\xC0\x80", "\xC1\xBF", "\xC2", "\xC2\x7F", "\xE0\x80\x80", "\xE0\x9F\xBF",
        "\xED\xA0\x80", "\xED\xBF\xBF", "\xE2\x82", "\xF0\x80\x80\x80", "\xF4\x90\x80\x80",
        "\xF5\x80\x80\x80", "\xFF", "ok\xFE"})
    EXPECT_FALSE(IsValidUtf8(bad)) << bad;
  EXPECT_FALSE(IsValidUtf8(std::string_view("\xF0\x90\x80", 3)));
}

TEST(ProtocolUtf8, TruncationKeepsWholeCodePoints) {
  const std::string s =
      "a\xE2\x9C\x8B"
      "b";  // a ✋ b
  EXPECT_EQ(TruncateUtf8(s, 10), s);
  EXPECT_EQ(TruncateUtf8(s, 4), "a\xE2\x9C\x8B");
  EXPECT_EQ(TruncateUtf8(s, 3), "a");
  EXPECT_EQ(TruncateUtf8(s, 1), "a");
  EXPECT_EQ(TruncateUtf8(s, 0), "");
}

TEST(ProtocolClock, RoundTripAndOffsetFromOnePingPong) {
  // The answerer's clock is 5000 µs ahead; 100 µs each way; it takes 30 µs to answer.
  const Pong pong{1000, 1000 + 100 + 5000, 1000 + 130 + 5000};
  const ClockSample s = MeasureClock(pong, 1000 + 230);
  EXPECT_EQ(s.rtt_us, 200);
  EXPECT_EQ(s.offset_us, 5000);
  // Answerer 7000 µs behind (unsigned differences wrap; the result is signed).
  const std::uint64_t t0 = 1700000000000000ull;
  const ClockSample behind = MeasureClock(Pong{t0, t0 + 50 - 7000, t0 + 60 - 7000}, t0 + 110);
  EXPECT_EQ(behind.rtt_us, 100);
  EXPECT_EQ(behind.offset_us, -7000);
  // Asymmetric paths: wrong by at most rtt / 2.
  const ClockSample skewed = MeasureClock(Pong{0, 10 + 5000, 10 + 5000}, 10 + 190);
  EXPECT_EQ(skewed.rtt_us, 200);
  EXPECT_LE(std::abs(skewed.offset_us - 5000), skewed.rtt_us / 2);
  const std::array<ClockSample, 3> samples = {ClockSample{900, 1}, ClockSample{150, 2},
                                              ClockSample{400, 3}};
  EXPECT_EQ(BestClockSample(samples).offset_us, 2);
}

// --- Random messages: encode -> decode gives the message; the bytes are canonical ---------
class RandomMessages {
 public:
  explicit RandomMessages(unsigned seed) : rng_(seed) {}

  Message Next() {
    switch (Int(0, 17)) {
      case 0:
        return Hello{U16(), static_cast<std::uint8_t>(Int(1, 7)), U32(), Str(kMaxTokenBytes),
                     Str(kMaxNameBytes)};
      case 1:
        return Welcome{U16(), static_cast<std::uint8_t>(Int(1, 7)), U64(), U32(), U64()};
      case 2:
        return Error{static_cast<ErrorCode>(U16()), U8(), U32(), Str(300), Bool()};
      case 3:
        return Ping{U64()};
      case 4:
        return Pong{U64(), U64(), U64()};
      case 5:
        return StatusReport{Str(2000)};
      case 6: {
        StreamList m;
        for (int i = Int(0, 5); i > 0; --i) m.streams.push_back(Info());
        return m;
      }
      case 7:
        return StreamAdvertise{Info()};
      case 8:
        return StreamRemoved{Id()};
      case 9: {
        Subscribe m{0, "", U8(), Bool(), Bool(), Bool()};
        Ref(m.stream_id, m.stream_name);
        return m;
      }
      case 10:
        return Unsubscribe{Id()};
      case 11:
        return KeyframeRequest{Id()};
      case 12: {
        Frame m;
        m.header = {Id(), U64(), U8(), Bool(), Bool(), Bool(), U64(), U64(), U64(), U32(), U64()};
        m.payload.resize(static_cast<std::size_t>(Int(0, 3000)));
        for (auto& b : m.payload) b = U8();
        return m;
      }
      case 13:
        return PlaybackControl{Id(), static_cast<PlaybackAction>(Int(1, 5)), F64()};
      case 14:
        return PlaybackState{Id(), Bool(), Bool(), F64(), F64(), F64()};
      case 15:
        return RecordControl{Id(), static_cast<RecordAction>(Int(1, 2)), Str(kMaxNameBytes)};
      case 17:
        return FrameAck{Id(),
                        std::max<std::uint64_t>(1, U64()),
                        static_cast<std::uint8_t>(Int(0, static_cast<int>(kMaxLods) - 1)),
                        U32(),
                        U32(),
                        U64()};
      default: {
        PublishSample m;
        Ref(m.stream_id, m.stream_name);
        m.capture_us = U64();
        switch (Int(0, 3)) {
          case 0:
            m.body = SampleJson{"{" + Str(500)};
            break;
          case 1:
            m.body = SampleLeap{"{" + Str(500)};
            break;
          case 2: {
            SampleAngles body;
            for (int i = Int(0, 30); i > 0; --i)
              body.joints.push_back({U16(), {F32(), F32(), F32()}});
            if (Bool()) body.root = RootPose{{F32(), F32(), F32()}, {F32(), F32(), F32(), F32()}};
            m.body = body;
            break;
          }
          default: {
            SampleJointPoses body;
            for (int i = Int(0, 30); i > 0; --i)
              body.joints.push_back({U16(), {F32(), F32(), F32()}, {F32(), F32(), F32(), F32()}});
            m.body = body;
          }
        }
        return m;
      }
    }
  }

 private:
  int Int(int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng_); }
  bool Bool() { return Int(0, 1) == 1; }
  std::uint8_t U8() { return static_cast<std::uint8_t>(Int(0, 255)); }
  std::uint16_t U16() { return static_cast<std::uint16_t>(Int(0, 65535)); }
  std::uint32_t U32() { return static_cast<std::uint32_t>(rng_()); }
  std::uint64_t U64() { return (std::uint64_t{U32()} << 32) | U32(); }
  std::uint32_t Id() { return std::max<std::uint32_t>(1, U32() >> Int(0, 31)); }
  double F64() { return std::uniform_real_distribution<double>(-1e6, 1e6)(rng_); }
  float F32() { return static_cast<float>(std::uniform_real_distribution<double>(-4, 4)(rng_)); }
  // Valid UTF-8 of up to max_bytes: ASCII, two-, three- and four-byte code points.
  std::string Str(std::size_t max_bytes) {
    static const char* pieces[] = {
        "a", "Z", "0", " ", "\"", "\xC3\xA9", "\xE2\x9C\x8B", "\xF0\x9F\x91\x8B"};
    std::string s;
    const std::size_t target = static_cast<std::size_t>(Int(0, static_cast<int>(max_bytes)));
    while (true) {
      const std::string piece = pieces[Int(0, 7)];
      if (s.size() + piece.size() > target) break;
      s += piece;
    }
    return s;
  }
  void Ref(std::uint32_t& id, std::string& name) {
    if (Bool()) {
      id = Id();
    } else {
      name = Str(kMaxNameBytes);
      if (name.empty()) name = "x";
    }
  }
  StreamInfo Info() {
    StreamInfo s{Id(),
                 Str(kMaxNameBytes),
                 Str(kMaxNameBytes),
                 static_cast<StreamKind>(Int(1, 2)),
                 static_cast<StreamState>(Int(1, 5)),
                 Bool(),
                 Bool(),
                 Bool(),
                 {}};
    if (s.name.empty()) s.name = "s";
    for (int i = Int(1, 8); i > 0; --i) s.vertex_counts.push_back(U32());
    for (float& v : s.grid_origin_m) v = static_cast<float>(Int(-100000, 100000)) * 1e-5f;
    s.grid_range_m = static_cast<float>(Int(1, 1000000)) * 1e-6f;
    s.position_bits = static_cast<std::uint8_t>(Int(kMinPositionBits, kMaxPositionBits));
    s.compression_bits = static_cast<std::uint8_t>(Int(kMinCompressionBits, kMaxCompressionBits));
    s.delta_format = static_cast<DeltaFormat>(Int(1, 3));
    return s;
  }

  std::mt19937 rng_;
};

TEST(ProtocolRoundTrip, RandomMessagesDecodeToThemselves) {
  RandomMessages random(20240611);
  for (int i = 0; i < 5000; ++i) {
    const Message m = random.Next();
    const Bytes bytes = Encode(m);
    auto decoded = DecodeMessage(bytes);
    ASSERT_TRUE(decoded.ok()) << MessageTypeName(TypeOf(m)) << ": " << decoded.status().ToString();
    ASSERT_TRUE(*decoded == m) << MessageTypeName(TypeOf(m)) << " #" << i;
    EXPECT_EQ(Encode(*decoded), bytes);
  }
}

}  // namespace
}  // namespace handcast::protocol
