// Protocol bytes arrive from any peer on the network. For any input:
//  - DecodeMessage gives a message or an error with a code, never a crash or a read out of
//    bounds (ASan), and a message re-encodes to exactly the input bytes (strict decoding: one
//    encoding per message), which decodes to the same message; DecodeFrameView agrees with it;
//  - the TCP stream reader, fed the input in chunks whose sizes come from the input itself,
//    gives the same messages and the same error as one read of the whole input, and holds no
//    more than one message.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "protocol/cpp/codec.h"
#include "protocol/cpp/framing.h"
#include "protocol/cpp/message.h"

namespace {

using handcast::protocol::ErrorCode;
namespace protocol = handcast::protocol;

void Check(bool condition) {
  if (!condition) __builtin_trap();
}

void CheckDecode(std::span<const std::uint8_t> bytes) {
  ErrorCode code = ErrorCode::kNone;
  auto message = protocol::DecodeMessage(bytes, &code);
  if (!message.ok()) {
    Check(code != ErrorCode::kNone && !message.status().message().empty());
    return;
  }
  Check(code == ErrorCode::kNone);
  std::vector<std::uint8_t> again;
  protocol::EncodeMessage(*message, again);
  Check(again.size() == bytes.size() && std::equal(again.begin(), again.end(), bytes.begin()));
  auto twice = protocol::DecodeMessage(again);
  Check(twice.ok() && *twice == *message);
  if (const auto* frame = std::get_if<protocol::Frame>(&*message)) {
    auto view = protocol::DecodeFrameView(bytes);
    Check(view.ok() && view->header == frame->header &&
          std::equal(view->payload.begin(), view->payload.end(), frame->payload.begin(),
                     frame->payload.end()));
    std::vector<std::uint8_t> header;
    protocol::EncodeFrameHeader(frame->header, frame->payload.size(), header);
    Check(std::equal(header.begin(), header.end(), bytes.begin()));
  }
}

struct Framed {
  std::vector<std::vector<std::uint8_t>> messages;
  bool failed = false;
  ErrorCode code = ErrorCode::kNone;
};

// Reads `stream` in chunks; `next_size` gives each read's size.
template <typename NextSize>
Framed ReadStream(std::span<const std::uint8_t> stream, std::size_t max_message_bytes,
                  NextSize next_size) {
  protocol::MessageReader reader(max_message_bytes);
  Framed out;
  while (!stream.empty() && !out.failed) {
    std::span<const std::uint8_t> input = stream.first(std::min(next_size(), stream.size()));
    stream = stream.subspan(input.size());
    for (;;) {
      auto message = reader.Next(input);
      Check(reader.buffered_bytes() <= max_message_bytes);
      if (!message.ok()) {
        out.failed = true;
        out.code = reader.error_code();
        break;
      }
      if (message->empty()) break;
      out.messages.emplace_back(message->begin(), message->end());
    }
  }
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> input(data, size);
  CheckDecode(input);
  if (size < 2) return 0;

  // Byte 0 picks the reader's limit and the chunking; the rest is the stream.
  const std::uint8_t control = data[0];
  const std::size_t max_message_bytes =
      (control & 0x80) ? protocol::kMaxControlMessageBytes : protocol::kMaxFrameMessageBytes;
  const std::span<const std::uint8_t> stream = input.subspan(1);
  const Framed whole = ReadStream(stream, max_message_bytes, [&] { return stream.size(); });
  std::uint32_t state = 0x9E3779B9u ^ control;
  const std::size_t largest = std::size_t{1} << (control & 0x0F);
  const Framed chunked = ReadStream(stream, max_message_bytes, [&] {
    state = state * 1664525u + 1013904223u;  // LCG: deterministic per input
    return 1 + (state >> 8) % largest;
  });
  Check(whole.failed == chunked.failed && whole.code == chunked.code);
  Check(whole.messages == chunked.messages);
  for (const auto& message : whole.messages) CheckDecode(message);
  return 0;
}
