// Splitting a TCP byte stream into messages (PROTOCOL.md section 1). The 8-byte message header
// carries the payload length, so the stream is the plain concatenation of messages; this reader
// takes the bytes of each read as they come (one byte, half a message, several messages) and
// hands out whole messages.
//
// Memory is bounded: the reader holds at most one partial message, never more than
// max_message_bytes. A header is checked (magic, version, size against the type's limit and
// max_message_bytes) as soon as its 8 bytes are in, before any payload is waited for, so an
// oversized or foreign stream is refused at once. Safe for untrusted input.
//
//   MessageReader reader(kMaxControlMessageBytes);   // a server: clients send no frames
//   std::span<const std::uint8_t> input(read_buffer.data(), bytes_read);
//   for (;;) {
//     auto message = reader.Next(input);
//     if (!message.ok()) { /* ERROR reader.error_code(), closing */ break; }
//     if (message->empty()) break;  // all of input consumed; wait for the next read
//     Handle(*message);             // DecodeMessage(*message), ...
//   }
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "core/status.h"
#include "protocol/cpp/message.h"

namespace handcast::protocol {

class MessageReader {
 public:
  // `max_message_bytes` (>= kHeaderBytes) caps every message, below the per-type limits.
  explicit MessageReader(std::size_t max_message_bytes = kMaxFrameMessageBytes);

  // Takes bytes from the front of `input`, advancing it, up to the end of the next whole
  // message, and returns that message (header included). Returns an empty span when `input` ran
  // out first. The message points into `input` when it arrived whole within it (no copy) or into
  // the reader's own buffer; either way it is valid until the next call (and, for the first, as
  // long as the caller's bytes are). A framing error is returned and sticks: every later call
  // returns it, and the connection must be closed (the start of the next message is unknown).
  StatusOr<std::span<const std::uint8_t>> Next(std::span<const std::uint8_t>& input);

  bool failed() const { return !error_.ok(); }
  // kMalformed, kUnsupportedVersion or kTooLarge after a failure; kNone before.
  ErrorCode error_code() const { return error_code_; }
  // Bytes of a partial message held now.
  std::size_t buffered_bytes() const { return delivered_ ? 0 : buffer_.size(); }
  std::size_t max_message_bytes() const { return max_message_bytes_; }

 private:
  Status Fail(Status status, ErrorCode code);

  std::size_t max_message_bytes_;
  std::vector<std::uint8_t> buffer_;  // the partial message, header first
  std::size_t message_bytes_ = 0;     // its whole size once its header is in; else 0
  bool delivered_ = false;            // buffer_ holds a message handed out by the last call
  Status error_;
  ErrorCode error_code_ = ErrorCode::kNone;
};

}  // namespace handcast::protocol
