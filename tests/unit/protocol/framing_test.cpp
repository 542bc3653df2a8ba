// The TCP stream reader: any split of the byte stream gives the same messages; headers are
// refused as soon as their 8 bytes are in; memory stays within one message.
#include "protocol/cpp/framing.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "core/file_io.h"
#include "protocol/cpp/codec.h"
#include "protocol/cpp/message.h"

namespace handcast::protocol {
namespace {

using Bytes = std::vector<std::uint8_t>;

// Every valid vector, one after another, and each message's bytes.
std::vector<Bytes> VectorMessages() {
  auto text =
      ReadFileToString(std::string(HANDCAST_SOURCE_DIR) + "/protocol/vectors/messages.json");
  EXPECT_TRUE(text.ok());
  std::vector<Bytes> messages;
  if (!text.ok()) return messages;
  const nlohmann::json doc = nlohmann::json::parse(*text);
  for (const auto& v : doc.at("vectors")) {
    const std::string hex = v.at("hex");
    Bytes bytes;
    for (std::size_t i = 0; i + 1 < hex.size(); i += 2)
      bytes.push_back(static_cast<std::uint8_t>(std::stoul(hex.substr(i, 2), nullptr, 16)));
    messages.push_back(bytes);
  }
  return messages;
}

Bytes Concatenate(const std::vector<Bytes>& messages) {
  Bytes all;
  for (const Bytes& m : messages) all.insert(all.end(), m.begin(), m.end());
  return all;
}

struct ReadResult {
  std::vector<Bytes> messages;
  int zero_copy = 0;  // messages handed out in place, pointing into the chunk
  std::size_t max_buffered = 0;
  Status status;
};

// Feeds `stream` in chunks of the sizes `next_size` gives, as a socket's reads would.
template <typename NextSize>
ReadResult ReadInChunks(const Bytes& stream, NextSize next_size,
                        std::size_t max_message_bytes = kMaxFrameMessageBytes) {
  MessageReader reader(max_message_bytes);
  ReadResult result;
  std::size_t at = 0;
  while (at < stream.size() && result.status.ok()) {
    const std::size_t n = std::min(next_size(), stream.size() - at);
    const Bytes chunk(stream.begin() + static_cast<std::ptrdiff_t>(at),
                      stream.begin() + static_cast<std::ptrdiff_t>(at + n));
    at += n;
    std::span<const std::uint8_t> input(chunk);
    while (true) {
      auto message = reader.Next(input);
      result.max_buffered = std::max(result.max_buffered, reader.buffered_bytes());
      if (!message.ok()) {
        result.status = message.status();
        break;
      }
      if (message->empty()) {
        EXPECT_TRUE(input.empty());
        break;
      }
      if (message->data() >= chunk.data() && message->data() < chunk.data() + chunk.size())
        ++result.zero_copy;
      result.messages.emplace_back(message->begin(), message->end());
    }
  }
  return result;
}

TEST(ProtocolFraming, OneReadHandsOutEveryMessageInPlace) {
  const auto messages = VectorMessages();
  ASSERT_FALSE(messages.empty());
  const Bytes stream = Concatenate(messages);
  const ReadResult r = ReadInChunks(stream, [&] { return stream.size(); });
  ASSERT_TRUE(r.status.ok()) << r.status.ToString();
  EXPECT_EQ(r.messages, messages);
  EXPECT_EQ(r.zero_copy, static_cast<int>(messages.size()));
  EXPECT_EQ(r.max_buffered, 0u);
}

TEST(ProtocolFraming, OneByteReadsGiveTheSameMessages) {
  const auto messages = VectorMessages();
  const ReadResult r = ReadInChunks(Concatenate(messages), [] { return std::size_t{1}; });
  ASSERT_TRUE(r.status.ok()) << r.status.ToString();
  EXPECT_EQ(r.messages, messages);
  EXPECT_EQ(r.zero_copy, 0);
  std::size_t largest = 0;
  for (const Bytes& m : messages) largest = std::max(largest, m.size());
  EXPECT_LE(r.max_buffered, largest);
}

TEST(ProtocolFraming, RandomReadSizesGiveTheSameMessages) {
  const auto messages = VectorMessages();
  const Bytes stream = Concatenate(messages);
  for (unsigned seed = 1; seed <= 200; ++seed) {
    std::mt19937 rng(seed);
    const int largest = seed % 2 ? 16 : 400;  // splits inside headers; several messages a read
    const ReadResult r = ReadInChunks(stream, [&] {
      return static_cast<std::size_t>(std::uniform_int_distribution<int>(1, largest)(rng));
    });
    ASSERT_TRUE(r.status.ok()) << "seed " << seed << ": " << r.status.ToString();
    ASSERT_EQ(r.messages, messages) << "seed " << seed;
  }
}

TEST(ProtocolFraming, EveryMessageDecodesAfterFraming) {
  const auto messages = VectorMessages();
  std::mt19937 rng(7);
  const ReadResult r = ReadInChunks(Concatenate(messages), [&] {
    return static_cast<std::size_t>(std::uniform_int_distribution<int>(1, 64)(rng));
  });
  for (const Bytes& m : r.messages) EXPECT_TRUE(DecodeMessage(m).ok());
}

TEST(ProtocolFraming, ALargeFrameArrivesInSocketSizedReads) {
  FrameHeader h;
  h.stream_id = 1;
  h.keyframe = true;
  Bytes payload(kMaxFramePayloadBytes);
  for (std::size_t i = 0; i < payload.size(); ++i) payload[i] = static_cast<std::uint8_t>(i * 7);
  Bytes stream;
  EncodeFrameHeader(h, payload.size(), stream);
  stream.insert(stream.end(), payload.begin(), payload.end());
  EncodeMessage(Ping{42}, stream);
  const ReadResult r = ReadInChunks(stream, [] { return std::size_t{65536}; });
  ASSERT_TRUE(r.status.ok()) << r.status.ToString();
  ASSERT_EQ(r.messages.size(), 2u);
  EXPECT_EQ(r.messages[0].size(), kMaxFrameMessageBytes);
  auto view = DecodeFrameView(r.messages[0]);
  ASSERT_TRUE(view.ok()) << view.status().ToString();
  EXPECT_TRUE(std::equal(view->payload.begin(), view->payload.end(), payload.begin()));
  EXPECT_EQ(std::get<Ping>(DecodeMessage(r.messages[1]).value()).send_us, 42u);
}

Bytes Header(std::uint8_t type, std::uint32_t payload_length) {
  Bytes b = {kMagic, kHeaderVersion, type, 0};
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<std::uint8_t>(payload_length >> (8 * i)));
  return b;
}

TEST(ProtocolFraming, OversizeLengthIsRefusedAtTheEighthByte) {
  Bytes stream = Header(0x23, kMaxFrameMessageBytes - kHeaderBytes + 1);
  stream.resize(stream.size() + 100, 0);  // payload bytes that must never be waited for
  MessageReader reader;
  std::size_t consumed = 0;
  StatusOr<std::span<const std::uint8_t>> message = std::span<const std::uint8_t>();
  for (std::size_t i = 0; i < stream.size(); ++i) {
    std::span<const std::uint8_t> input(stream.data() + i, 1);
    message = reader.Next(input);
    consumed += 1 - input.size();
    if (!message.ok()) break;
  }
  ASSERT_FALSE(message.ok());
  EXPECT_EQ(consumed, kHeaderBytes);
  EXPECT_EQ(reader.error_code(), ErrorCode::kTooLarge);
  EXPECT_EQ(message.status().message(), "TCP stream: FRAME: 4194305 bytes, the limit is 4194304");
  EXPECT_EQ(reader.buffered_bytes(), 0u);

  // The error sticks: the next message's start is unknown.
  const Bytes ping = [] {
    Bytes b;
    EncodeMessage(Ping{1}, b);
    return b;
  }();
  std::span<const std::uint8_t> more(ping);
  EXPECT_FALSE(reader.Next(more).ok());
  EXPECT_TRUE(reader.failed());
}

TEST(ProtocolFraming, ReceiverLimitRefusesFramesFromClients) {
  Bytes stream;
  EncodeFrameHeader(FrameHeader{}, 100000, stream);
  MessageReader reader(kMaxControlMessageBytes);
  std::span<const std::uint8_t> input(stream);
  EXPECT_FALSE(reader.Next(input).ok());
  EXPECT_EQ(reader.error_code(), ErrorCode::kTooLarge);

  Bytes status;
  EncodeMessage(StatusReport{std::string(kMaxControlMessageBytes - kHeaderBytes, 'x')}, status);
  MessageReader ok_reader(kMaxControlMessageBytes);
  std::span<const std::uint8_t> all(status);
  auto message = ok_reader.Next(all);
  ASSERT_TRUE(message.ok());
  EXPECT_EQ(message->size(), kMaxControlMessageBytes);
}

TEST(ProtocolFraming, ForeignStreamsAreRefusedFromTheirFirstHeader) {
  const std::string http = "GET /ws HTTP/1.1\r\nHost: x\r\n\r\n";
  const Bytes stream(http.begin(), http.end());
  const ReadResult r = ReadInChunks(stream, [] { return std::size_t{3}; });
  ASSERT_FALSE(r.status.ok());
  EXPECT_EQ(r.status.message(),
            "TCP stream: header.magic: 0x47, expected 0xc8 (not a handcast message)");

  Bytes v2 = Header(0x04, 8);
  v2[1] = 2;
  MessageReader reader;
  std::span<const std::uint8_t> input(v2);
  EXPECT_FALSE(reader.Next(input).ok());
  EXPECT_EQ(reader.error_code(), ErrorCode::kUnsupportedVersion);
}

// The reader frames; it does not judge payloads: an unknown type of a legal size comes out
// whole, and DecodeMessage refuses it (the connection can go on).
TEST(ProtocolFraming, UnknownTypesAreFramedAndLeftToTheDecoder) {
  Bytes stream = Header(0x7F, 3);
  stream.insert(stream.end(), {1, 2, 3});
  EncodeMessage(Ping{9}, stream);
  const ReadResult r = ReadInChunks(stream, [] { return std::size_t{5}; });
  ASSERT_TRUE(r.status.ok());
  ASSERT_EQ(r.messages.size(), 2u);
  ErrorCode code = ErrorCode::kNone;
  EXPECT_FALSE(DecodeMessage(r.messages[0], &code).ok());
  EXPECT_EQ(code, ErrorCode::kMalformed);
  EXPECT_TRUE(DecodeMessage(r.messages[1]).ok());
}

TEST(ProtocolFraming, AHeaderOnlyMessageIsDeliveredWhenItsHeaderCompletes) {
  Bytes stream;
  EncodeMessage(StatusReport{""}, stream);
  ASSERT_EQ(stream.size(), kHeaderBytes);
  const ReadResult r = ReadInChunks(stream, [] { return std::size_t{1}; });
  ASSERT_TRUE(r.status.ok());
  ASSERT_EQ(r.messages.size(), 1u);
  EXPECT_EQ(r.messages[0], stream);
}

}  // namespace
}  // namespace handcast::protocol
