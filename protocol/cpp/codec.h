// Encoding and decoding of handcast protocol v1 messages (protocol/PROTOCOL.md, normative).
//
// Decoding is safe for untrusted input: any bytes give a message or an error, never a read out
// of bounds, a crash or a hang. It may produce garbage data: a well-formed message whose values
// make no sense (a stream id that does not exist, a joint index past the rig), which the server
// checks. Every length and count is checked against the bytes that remain before anything is
// read or reserved, so decoding allocates at most a small constant (< 8) times the message size.
// Decoding is strict (exact lengths, undefined flag bits zero, enumerations defined), so every
// message has one encoding and EncodeMessage(DecodeMessage(bytes)) == bytes.
//
// Errors: the Status text names the message and the field ("SUBSCRIBE.stream_name: 129 bytes,
// the limit is 128"); the ErrorCode to send back in an ERROR message is returned through
// `error` when it is not null: kMalformed (StatusCode kParseError), kUnsupportedVersion
// (kUnsupported), kTooLarge and kBadSample (kInvalidArgument).
//
// Encoding appends to a caller's vector (reuse it: clear() keeps the capacity). The encoder
// writes what it is given: a name over its limit, NaN or a message over its size limit is
// encoded faithfully and refused by the peer's decoder with an error that names it (the peer's
// answer is the better diagnostic). Only ERROR's text is truncated to kMaxErrorTextBytes (at a
// UTF-8 boundary), because the code, not the text, is what a program acts on.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "core/status.h"
#include "protocol/cpp/message.h"

namespace handcast::protocol {

// The 8 bytes in front of every message.
struct Header {
  std::uint8_t type = 0;  // raw: DecodeHeader does not require a known type
  std::uint8_t flags = 0;
  std::uint32_t payload_length = 0;
  std::size_t message_bytes() const { return kHeaderBytes + payload_length; }
};

// The size limit of a whole message of this type byte: kMaxFrameMessageBytes for FRAME,
// kMaxControlMessageBytes for every other (also unknown) type.
std::size_t MessageSizeLimit(std::uint8_t type);

// Reads the header at the start of `bytes` (at least kHeaderBytes of them) and checks magic,
// version, and the size against min(MessageSizeLimit(type), max_message_bytes). It does not
// look at the payload: the framing reader calls it before the payload has arrived.
StatusOr<Header> DecodeHeader(std::span<const std::uint8_t> bytes,
                              std::size_t max_message_bytes = kMaxFrameMessageBytes,
                              ErrorCode* error = nullptr);

// Decodes exactly one whole message (header included; no bytes after it). FRAME's payload is
// copied into the message; use DecodeFrameView to avoid the copy.
StatusOr<Message> DecodeMessage(std::span<const std::uint8_t> bytes, ErrorCode* error = nullptr);

// A FRAME without copying its payload: `payload` points into the bytes given, valid as long as
// they are. Any other type is refused with kMalformed ("expected FRAME, got PING").
struct FrameView {
  FrameHeader header;
  std::span<const std::uint8_t> payload;
};
StatusOr<FrameView> DecodeFrameView(std::span<const std::uint8_t> bytes,
                                    ErrorCode* error = nullptr);

// Appends the encoding of `message` to `out`.
void EncodeMessage(const Message& message, std::vector<std::uint8_t>& out);

// The 57 bytes of a FRAME in front of a payload of `payload_size` bytes (<=
// kMaxFramePayloadBytes): header + payload bytes is the whole message. The server encodes each
// frame's payload once into a buffer shared by every viewer and writes this small header per
// viewer at send time (PROTOCOL.md section 5, FRAME: "Why this layout").
void EncodeFrameHeader(const FrameHeader& header, std::size_t payload_size,
                       std::vector<std::uint8_t>& out);
// The same into a fixed buffer the session owns (no allocation).
void EncodeFrameHeader(const FrameHeader& header, std::size_t payload_size,
                       std::span<std::uint8_t, kFrameHeaderBytes> out);
// Sets the per-viewer fields of an encoded FRAME header (a session's copy of the shared one):
// the alternative to encoding the whole header per viewer. `ack`: flag bit 4 (FrameHeader::ack).
void SetFrameViewerFields(std::span<std::uint8_t, kFrameHeaderBytes> header,
                          std::uint32_t dropped_since_last, std::uint64_t send_us,
                          bool ack = false);

}  // namespace handcast::protocol
