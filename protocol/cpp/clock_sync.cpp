#include "protocol/cpp/clock_sync.h"

#include <algorithm>
#include <cassert>

namespace handcast::protocol {

namespace {

// Differences of two µs timestamps as signed values; wraps like the u64 subtraction, which is
// exact for any two times within ±292,000 years of each other.
std::int64_t Diff(std::uint64_t a, std::uint64_t b) { return static_cast<std::int64_t>(a - b); }

}  // namespace

ClockSample MeasureClock(const Pong& pong, std::uint64_t t3_us) {
  const std::uint64_t t0 = pong.ping_send_us, t1 = pong.receive_us, t2 = pong.send_us;
  ClockSample s;
  s.rtt_us = Diff(t3_us, t0) - Diff(t2, t1);
  s.offset_us = (Diff(t1, t0) + Diff(t2, t3_us)) / 2;  // rounds toward zero, as BigInt does
  return s;
}

ClockSample BestClockSample(std::span<const ClockSample> samples) {
  assert(!samples.empty());
  return *std::min_element(
      samples.begin(), samples.end(),
      [](const ClockSample& a, const ClockSample& b) { return a.rtt_us < b.rtt_us; });
}

}  // namespace handcast::protocol
