// One FRAME_ACK as the session's per-subscription controllers read it (the frame window and the
// adaptive level): the viewer's figures plus when the server read it.
#pragma once

#include <cstdint>

namespace handcast {

struct AckSample {
  std::uint64_t now_us = 0;  // when the server read it (server clock)
  std::uint64_t sequence = 0;
  int lod = 0;
  std::uint32_t bytes = 0;
  std::uint32_t decode_us = 0;
  std::uint64_t send_us = 0;  // the FRAME's, echoed (0: unknown)
  std::uint32_t frames = 1;   // FRAMEs this ack covers (FRAME_ACK flag counted; else 1)
};

}  // namespace handcast
