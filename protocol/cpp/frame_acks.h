// Which FRAMEs a viewer acknowledges, and what its FRAME_ACK says it covers (PROTOCOL.md
// section 7, flow control). One per subscription, on the client's side.
//
// Without sparse acks (the server did not grant capability sparse_acks) every FRAME is
// acknowledged, in the 29-byte form. With them, only the FRAMEs with flag `ack`, each with flag
// `counted`: the FRAMEs received since the last FRAME_ACK, this one included.
#pragma once

#include <algorithm>
#include <cstdint>
#include <optional>

#include "protocol/cpp/message.h"

namespace handcast::protocol {

class FrameAcks {
 public:
  explicit FrameAcks(bool sparse = false) : sparse_(sparse) {}
  void SetSparse(bool sparse) { sparse_ = sparse; }
  // A new SUBSCRIBE: nothing received yet.
  void Reset() { received_ = 0; }

  // A FRAME of the subscription has been received (and decoded, or dropped). When it is to be
  // acknowledged: the FrameAck::frames value to send (0: the plain form); nullopt when not.
  std::optional<std::uint16_t> OnFrame(const FrameHeader& header) {
    if (!sparse_) return std::uint16_t{0};
    received_ = std::min<std::uint32_t>(received_ + 1, 0xFFFF);
    if (!header.ack) return std::nullopt;
    const auto frames = static_cast<std::uint16_t>(received_);
    received_ = 0;
    return frames;
  }

 private:
  bool sparse_;
  std::uint32_t received_ = 0;
};

}  // namespace handcast::protocol
