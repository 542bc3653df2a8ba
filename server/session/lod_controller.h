// Adaptive level of detail for one viewer's subscription (SUBSCRIBE with auto_lod, PROTOCOL.md
// section 7): from the viewer's FRAME_ACKs, the highest level that its link and its decoder
// carry at the stream's rate, with headroom. Fast down, slow up:
//
//   - Measured over windows of at least `window` (and a few frames): delivery = frames
//     acknowledged / frames the stream produced (the span of sequences), the bytes acknowledged
//     per second, the decode time (median), the time from send to ack (median), and the link's
//     capacity: bytes / (ack time − send time − decode time) of the largest frame acknowledged
//     in the last few seconds (a keyframe, every two seconds). Small frames are no measure of a
//     link: a token bucket or a router's burst lets them through at line rate, so every small
//     frame reads as a fast link; the largest frames are the nearest to the link's sustained
//     rate that a viewer which is keeping up shows. A step down forgets them (they were
//     measured before the link fell).
//   - Down when the viewer falls behind (delivery < 0.85, or acks come back later than four
//     frame periods and 100 ms): to the highest lower level whose frames, scaled from this
//     level's by vertex count, fit in what was delivered, with 25 % headroom (else level 0).
//     Three late acks in a row do not wait for the window's end.
//   - Up one level when delivery is ≥ 0.95, the level has been held for the hold time, and the
//     next level's frames (as measured there before, else scaled by vertex count) fit in the
//     capacity and the decode time with 20 % headroom. The hold time starts at 2 s and doubles
//     (up to 32 s) each time a step up has to be undone within 3 s; 30 s without undoing resets
//     it.
//
// A pure state machine over the acks it is given (no clock of its own), so it is tested with
// made-up acks; the session owns one per auto subscription.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "session/ack_sample.h"

namespace handcast {

struct LodChange {
  int lod = 0;
  int previous = 0;
  std::string reason;
};

struct LodControllerOptions {
  std::uint64_t window_us = 500'000;
  std::uint64_t min_hold_us = 2'000'000;
  std::uint64_t max_hold_us = 32'000'000;
};

class LodController {
 public:
  // `vertex_counts`: the stream's levels; `highest`: the highest level the viewer accepts.
  LodController(std::vector<std::uint32_t> vertex_counts, int highest,
                LodControllerOptions options = {});
  int level() const { return level_; }
  int highest() const { return highest_; }
  // The level to switch to, and why, when this ack completes a window that calls for it.
  std::optional<LodChange> OnAck(const AckSample& ack);

 private:
  struct Window {
    std::uint64_t start_us = 0;
    std::uint64_t first_sequence = 0, last_sequence = 0;
    std::uint64_t frames = 0, bytes = 0;
    std::vector<double> decode_us, ack_delay_us, frame_bytes;
    double largest_bytes = 0.0, largest_bps = 0.0;  // the window's largest frame, its rate
  };
  struct Largest {
    std::uint64_t at_us = 0;
    double bytes = 0.0, bps = 0.0;
  };
  std::optional<LodChange> Decide(std::uint64_t now_us, bool late_run);
  // The link's capacity: the rate of the largest frame of the recent windows (0: unknown).
  double CapacityBps(std::uint64_t now_us) const;
  std::optional<LodChange> Switch(int lod, std::uint64_t now_us, std::string reason);
  double Scale(int from, int to) const;
  // The frame size expected at level `to`, from this level's `frame_bytes`.
  double PredictBytes(double frame_bytes, int to) const;

  std::vector<std::uint32_t> vertex_counts_;
  int highest_ = 0;
  LodControllerOptions options_;
  int level_ = 0;
  Window window_;
  std::uint64_t hold_us_ = 0;
  std::uint64_t changed_us_ = 0;  // the last change, or the first ack (0: none yet)
  std::uint64_t last_up_us_ = 0;
  std::uint64_t last_down_us_ = 0;
  std::uint64_t highest_sequence_ = 0;  // of the acks judged so far
  std::vector<double> seen_bytes_;  // per level: the median frame size when last there (0: never)
  std::vector<Largest> largest_;    // per window judged, the last few seconds'
  double period_us_ = 0.0;          // the stream's frame period, from the last window
  int late_in_row_ = 0;             // acks later than the late bound, in a row
};

}  // namespace handcast
