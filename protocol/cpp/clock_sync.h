// Round trip and clock offset from a PING/PONG exchange (PROTOCOL.md section 8, the NTP on-wire
// formula). The origin sent PING at t0 = pong.ping_send_us (its clock); the answerer read it at
// t1 = pong.receive_us and wrote the PONG at t2 = pong.send_us (its clock); the origin read the
// PONG at t3 (its clock).
#pragma once

#include <cstdint>
#include <span>

#include "protocol/cpp/message.h"

namespace handcast::protocol {

struct ClockSample {
  std::int64_t rtt_us = 0;     // (t3 - t0) - (t2 - t1)
  std::int64_t offset_us = 0;  // ((t1 - t0) + (t2 - t3)) / 2: answerer's clock - origin's clock
};

ClockSample MeasureClock(const Pong& pong, std::uint64_t t3_us);

// The sample to trust among recent ones: the one with the smallest round trip (its offset has
// the smallest error bound, rtt / 2). `samples` must not be empty.
ClockSample BestClockSample(std::span<const ClockSample> samples);

}  // namespace handcast::protocol
