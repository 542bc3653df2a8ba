#include "protocol/cpp/framing.h"

#include <algorithm>
#include <cassert>

#include "protocol/cpp/codec.h"

namespace handcast::protocol {

MessageReader::MessageReader(std::size_t max_message_bytes)
    : max_message_bytes_(max_message_bytes) {
  assert(max_message_bytes >= kHeaderBytes);
}

Status MessageReader::Fail(Status status, ErrorCode code) {
  error_ = status.WithContext("TCP stream");
  error_code_ = code;
  buffer_.clear();
  buffer_.shrink_to_fit();
  return error_;
}

StatusOr<std::span<const std::uint8_t>> MessageReader::Next(std::span<const std::uint8_t>& input) {
  if (failed()) return error_;
  if (delivered_) {
    buffer_.clear();  // keeps the capacity for the next partial message
    message_bytes_ = 0;
    delivered_ = false;
  }

  // A message that arrived whole within one read is handed out where it lies.
  if (buffer_.empty() && input.size() >= kHeaderBytes) {
    ErrorCode code = ErrorCode::kNone;
    auto header = DecodeHeader(input, max_message_bytes_, &code);
    if (!header.ok()) return Fail(header.status(), code);
    const std::size_t size = header->message_bytes();
    if (input.size() >= size) {
      const auto message = input.first(size);
      input = input.subspan(size);
      return message;
    }
  }

  // Otherwise gather it: first the header, then (once it passed) exactly the rest.
  while (!input.empty()) {
    const std::size_t target = message_bytes_ != 0 ? message_bytes_ : kHeaderBytes;
    const std::size_t take = std::min(target - buffer_.size(), input.size());
    buffer_.insert(buffer_.end(), input.begin(), input.begin() + take);
    input = input.subspan(take);
    if (message_bytes_ == 0 && buffer_.size() == kHeaderBytes) {
      ErrorCode code = ErrorCode::kNone;
      auto header = DecodeHeader(buffer_, max_message_bytes_, &code);
      if (!header.ok()) return Fail(header.status(), code);
      message_bytes_ = header->message_bytes();
    }
    if (message_bytes_ != 0 && buffer_.size() == message_bytes_) {
      delivered_ = true;
      return std::span<const std::uint8_t>(buffer_);
    }
  }
  return std::span<const std::uint8_t>();
}

}  // namespace handcast::protocol
