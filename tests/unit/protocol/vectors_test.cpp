// The C++ codec against the golden bytes of protocol/vectors/ (PROTOCOL.md section 12): every
// vector decodes to its message and encodes to its exact bytes, every invalid vector is refused
// with its code, and no cut of a valid message decodes or crashes.
#include <gtest/gtest.h>

#include <cstdint>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "core/file_io.h"
#include "protocol/cpp/codec.h"
#include "protocol/cpp/framing.h"
#include "protocol/cpp/message.h"

namespace handcast::protocol {
namespace {

using nlohmann::json;
using Bytes = std::vector<std::uint8_t>;

json LoadVectors(const std::string& file) {
  const std::string path = std::string(HANDCAST_SOURCE_DIR) + "/protocol/vectors/" + file;
  auto text = ReadFileToString(path);
  EXPECT_TRUE(text.ok()) << text.status().ToString();
  if (!text.ok()) return json::array();
  return json::parse(*text).at("vectors");
}

Bytes FromHex(const std::string& hex) {
  Bytes out;
  for (std::size_t i = 0; i + 1 < hex.size(); i += 2)
    out.push_back(static_cast<std::uint8_t>(std::stoul(hex.substr(i, 2), nullptr, 16)));
  return out;
}

std::string ToHex(std::span<const std::uint8_t> bytes) {
  static const char* digits = "0123456789abcdef";
  std::string out;
  for (std::uint8_t b : bytes) {
    out += digits[b >> 4];
    out += digits[b & 15];
  }
  return out;
}

// --- JSON descriptions -> messages (the shape of PROTOCOL.md section 12) -------------------
std::uint64_t U64(const json& j) { return std::stoull(j.get<std::string>()); }

template <typename E>
E EnumNamed(const std::string& name, const char* (*name_of)(E)) {
  for (int v = 0; v < 256; ++v) {
    const char* n = name_of(static_cast<E>(v));
    if (n != nullptr && name == n) return static_cast<E>(v);
  }
  ADD_FAILURE() << "no value named " << name;
  return E{};
}

template <std::size_t N>
std::array<float, N> Floats(const json& j) {
  std::array<float, N> out{};
  EXPECT_EQ(j.size(), N);
  for (std::size_t i = 0; i < N && i < j.size(); ++i)
    out[i] = static_cast<float>(j[i].get<double>());
  return out;
}

StreamInfo StreamInfoFromJson(const json& d) {
  StreamInfo s;
  s.stream_id = d.at("stream_id");
  s.name = d.at("name");
  s.rig = d.at("rig");
  s.kind = EnumNamed(d.at("kind").get<std::string>(), StreamKindName);
  s.state = EnumNamed(d.at("state").get<std::string>(), StreamStateName);
  s.has_stretch = d.at("has_stretch");
  s.publisher_present = d.at("publisher_present");
  s.recording = d.at("recording");
  s.root_frames = d.at("root_frames");
  s.vertex_counts = d.at("vertex_counts").get<std::vector<std::uint32_t>>();
  s.grid_origin_m = Floats<3>(d.at("grid_origin_m"));
  s.grid_range_m = static_cast<float>(d.at("grid_range_m").get<double>());
  s.position_bits = d.at("position_bits");
  s.compression_bits = d.at("compression_bits");
  s.delta_format = EnumNamed(d.at("delta_format").get<std::string>(), DeltaFormatName);
  s.options = d.value<std::uint32_t>("options", 0);
  return s;
}

Message MessageFromJson(const json& d) {
  const std::string type = d.at("type");
  if (type == "HELLO")
    return Hello{d.at("protocol_version"), d.at("roles"), d.at("capabilities"), d.at("token"),
                 d.at("client_name")};
  if (type == "WELCOME")
    return Welcome{d.at("protocol_version"), d.at("roles"), U64(d.at("session_id")),
                   d.at("capabilities"), U64(d.at("server_time_us"))};
  if (type == "ERROR")
    return Error{static_cast<ErrorCode>(d.at("code").get<int>()), d.at("related_type"),
                 d.at("stream_id"), d.at("text"), d.at("closing")};
  if (type == "PING") return Ping{U64(d.at("send_us"))};
  if (type == "PONG")
    return Pong{U64(d.at("ping_send_us")), U64(d.at("receive_us")), U64(d.at("send_us"))};
  if (type == "STATUS") return StatusReport{d.at("text")};
  if (type == "STREAM_LIST") {
    StreamList m;
    for (const auto& s : d.at("streams")) m.streams.push_back(StreamInfoFromJson(s));
    return m;
  }
  if (type == "STREAM_ADVERTISE") return StreamAdvertise{StreamInfoFromJson(d.at("stream"))};
  if (type == "STREAM_REMOVED") return StreamRemoved{d.at("stream_id")};
  if (type == "SUBSCRIBE")
    return Subscribe{d.at("stream_id"),
                     d.at("stream_name"),
                     d.at("lod"),
                     d.at("want_stretch"),
                     d.at("want_normals"),
                     d.at("auto_lod"),
                     d.value<std::uint32_t>("options", 0)};
  if (type == "UNSUBSCRIBE") return Unsubscribe{d.at("stream_id")};
  if (type == "KEYFRAME_REQUEST") return KeyframeRequest{d.at("stream_id")};
  if (type == "FRAME") {
    Frame m;
    FrameHeader& h = m.header;
    h.stream_id = d.at("stream_id");
    h.sequence = U64(d.at("sequence"));
    h.lod = d.at("lod");
    h.keyframe = d.at("keyframe");
    h.stretch = d.at("stretch");
    h.normals = d.at("normals");
    h.root = d.at("root");
    h.ack = d.value("ack", false);
    h.capture_us = U64(d.at("capture_us"));
    h.receipt_us = U64(d.at("receipt_us"));
    h.encode_done_us = U64(d.at("encode_done_us"));
    h.dropped_since_last = d.at("dropped_since_last");
    h.send_us = U64(d.at("send_us"));
    m.payload = FromHex(d.at("payload_hex"));
    return m;
  }
  if (type == "FRAME_ACK")
    return FrameAck{d.at("stream_id"),
                    U64(d.at("sequence")),
                    d.at("lod"),
                    d.at("bytes"),
                    d.at("decode_us"),
                    U64(d.at("send_us")),
                    d.value<std::uint16_t>("frames", 0)};
  if (type == "PLAYBACK_CONTROL")
    return PlaybackControl{d.at("stream_id"),
                           EnumNamed(d.at("action").get<std::string>(), PlaybackActionName),
                           d.at("value")};
  if (type == "PLAYBACK_STATE")
    return PlaybackState{d.at("stream_id"), d.at("playing"),    d.at("loop"),
                         d.at("speed"),     d.at("position_s"), d.at("duration_s")};
  if (type == "RECORD_CONTROL")
    return RecordControl{d.at("stream_id"),
                         EnumNamed(d.at("action").get<std::string>(), RecordActionName),
                         d.at("name")};
  if (type == "PUBLISH_SAMPLE") {
    PublishSample m;
    m.stream_id = d.at("stream_id");
    m.stream_name = d.at("stream_name");
    m.capture_us = U64(d.at("capture_us"));
    const std::string format = d.at("format");
    if (format == "json") m.body = SampleJson{d.at("text")};
    if (format == "leap") m.body = SampleLeap{d.at("text")};
    if (format == "angles") {
      SampleAngles body;
      for (const auto& j : d.at("joints"))
        body.joints.push_back({j.at("index"), Floats<3>(j.at("angles_rad"))});
      if (!d.at("root").is_null())
        body.root =
            RootPose{Floats<3>(d["root"].at("position_m")), Floats<4>(d["root"].at("rotation"))};
      m.body = body;
    }
    if (format == "joint_poses") {
      SampleJointPoses body;
      for (const auto& j : d.at("joints"))
        body.joints.push_back(
            {j.at("index"), Floats<3>(j.at("position_m")), Floats<4>(j.at("orientation"))});
      m.body = body;
    }
    EXPECT_EQ(SampleFormatName(FormatOf(m.body)), format);
    return m;
  }
  ADD_FAILURE() << "unknown type " << type;
  return Ping{};
}

TEST(ProtocolVectors, EveryVectorEncodesToItsExactBytes) {
  const json vectors = LoadVectors("messages.json");
  ASSERT_GE(vectors.size(), 30u);
  for (const auto& v : vectors) {
    SCOPED_TRACE(v.at("name").get<std::string>());
    const Message message = MessageFromJson(v.at("message"));
    EXPECT_STREQ(MessageTypeName(TypeOf(message)),
                 v.at("message").at("type").get<std::string>().c_str());
    Bytes out = {0xAA};  // EncodeMessage appends
    EncodeMessage(message, out);
    EXPECT_EQ(out[0], 0xAA);
    EXPECT_EQ(ToHex(std::span(out).subspan(1)), v.at("hex").get<std::string>());
  }
}

TEST(ProtocolVectors, EveryVectorDecodesToItsMessage) {
  for (const auto& v : LoadVectors("messages.json")) {
    SCOPED_TRACE(v.at("name").get<std::string>());
    const Bytes bytes = FromHex(v.at("hex"));
    ErrorCode code = ErrorCode::kMalformed;
    auto decoded = DecodeMessage(bytes, &code);
    ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
    EXPECT_EQ(code, ErrorCode::kNone);
    EXPECT_TRUE(*decoded == MessageFromJson(v.at("message")));
  }
}

TEST(ProtocolVectors, EveryMessageTypeHasAVector) {
  std::set<std::string> seen;
  for (const auto& v : LoadVectors("messages.json")) seen.insert(v.at("message").at("type"));
  for (int t = 0; t < 256; ++t) {
    if (const char* name = MessageTypeName(static_cast<MessageType>(t))) {
      EXPECT_TRUE(seen.count(name)) << name << " has no vector";
    }
  }
  std::set<std::string> formats;
  for (const auto& v : LoadVectors("messages.json")) {
    if (v.at("message").at("type") == "PUBLISH_SAMPLE") formats.insert(v["message"].at("format"));
  }
  EXPECT_EQ(formats, (std::set<std::string>{"json", "angles", "joint_poses", "leap"}));
}

TEST(ProtocolVectors, InvalidVectorsAreRefusedWithTheirCode) {
  const json vectors = LoadVectors("invalid.json");
  ASSERT_GE(vectors.size(), 50u);
  for (const auto& v : vectors) {
    SCOPED_TRACE(v.at("name").get<std::string>() + ": " + v.at("why").get<std::string>());
    const Bytes bytes = FromHex(v.at("hex"));
    ErrorCode code = ErrorCode::kNone;
    auto decoded = DecodeMessage(bytes, &code);
    ASSERT_FALSE(decoded.ok());
    EXPECT_EQ(static_cast<int>(code), v.at("code").get<int>()) << decoded.status().ToString();
    EXPECT_STREQ(ErrorCodeName(code), v.at("error").get<std::string>().c_str());
    EXPECT_FALSE(decoded.status().message().empty());
  }
}

// The framing reader refuses the same headers with the same codes, from the header alone.
TEST(ProtocolVectors, InvalidHeadersAreRefusedByTheStreamReaderToo) {
  for (const auto& v : LoadVectors("invalid.json")) {
    const std::string error = v.at("error");
    if (error != "too_large" && error != "unsupported_version") continue;
    SCOPED_TRACE(v.at("name").get<std::string>());
    const Bytes bytes = FromHex(v.at("hex"));
    MessageReader reader;
    std::span<const std::uint8_t> input(bytes);
    auto message = reader.Next(input);
    ASSERT_FALSE(message.ok());
    EXPECT_EQ(static_cast<int>(reader.error_code()), v.at("code").get<int>());
  }
}

TEST(ProtocolVectors, EveryCutOfAValidMessageIsRefused) {
  for (const auto& v : LoadVectors("messages.json")) {
    SCOPED_TRACE(v.at("name").get<std::string>());
    const Bytes bytes = FromHex(v.at("hex"));
    for (std::size_t n = 0; n < bytes.size(); ++n) {
      const Bytes cut(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(n));
      ErrorCode code = ErrorCode::kNone;
      EXPECT_FALSE(DecodeMessage(cut, &code).ok()) << "cut at " << n;
      EXPECT_EQ(code, ErrorCode::kMalformed) << "cut at " << n;
    }
  }
}

// A cut whose header is patched to the cut length passes the length check and reaches the field
// decoders with every possible shortfall: refused, or (where the cut happens to end a variable
// part, like a text body) decoded to a message that re-encodes to exactly those bytes.
TEST(ProtocolVectors, EveryCutWithAConsistentHeaderIsRefusedOrCanonical) {
  for (const auto& v : LoadVectors("messages.json")) {
    SCOPED_TRACE(v.at("name").get<std::string>());
    const Bytes bytes = FromHex(v.at("hex"));
    for (std::size_t n = kHeaderBytes; n < bytes.size(); ++n) {
      Bytes cut(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(n));
      const auto payload_length = static_cast<std::uint32_t>(n - kHeaderBytes);
      for (int i = 0; i < 4; ++i) cut[4 + i] = static_cast<std::uint8_t>(payload_length >> (8 * i));
      auto decoded = DecodeMessage(cut);
      if (!decoded.ok()) continue;
      Bytes again;
      EncodeMessage(*decoded, again);
      EXPECT_EQ(ToHex(again), ToHex(cut)) << "cut at " << n;
    }
  }
}

// Every one-byte change of a valid message is refused or decodes to a message whose encoding
// is exactly the changed bytes (strict decoding: one encoding per message).
TEST(ProtocolVectors, EveryByteFlipIsRefusedOrCanonical) {
  for (const auto& v : LoadVectors("messages.json")) {
    SCOPED_TRACE(v.at("name").get<std::string>());
    const Bytes bytes = FromHex(v.at("hex"));
    for (std::size_t i = 0; i < bytes.size(); ++i) {
      for (std::uint8_t x : {0x01, 0x80, 0xFF}) {
        Bytes changed = bytes;
        changed[i] ^= x;
        auto decoded = DecodeMessage(changed);
        if (!decoded.ok()) continue;
        Bytes again;
        EncodeMessage(*decoded, again);
        EXPECT_EQ(ToHex(again), ToHex(changed)) << "byte " << i << " ^ " << int{x};
      }
    }
  }
}

}  // namespace
}  // namespace handcast::protocol
