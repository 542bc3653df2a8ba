// The frame window of one flow-controlled subscription (PROTOCOL.md section 7): how many FRAMEs
// may be written and not yet acknowledged. At most W (SessionOptions::frame_window, 2), and 1
// where the link is the bottleneck:
//
// A second frame in flight only hides the idle gap between a frame's end and the next frame's
// start (the round trip and the viewer's decoding). Where the link or the viewer's decoder is
// slower than the stream, frames queue behind each other instead: on a 3 Mbit/s link a level-2
// frame takes ~110 ms to cross, a slow device takes 200 ms to decode one, and with two in
// flight each waits for the other, doubling the latency for a few per cent more frames.
//
// From the last acknowledgements (median over 8): q, the time a frame took beyond the base
// round trip (ack time − send time − decode time − rtt); D the decoding; P the stream's frame
// period (from the sequences). At window W, q also counts the wait behind the other frame in
// flight, so the frame's own transfer is taken as q − D where the decoder is the slower (D ≥ P)
// and as q / 2 where q exceeds P. The window is 1 when the transfer or the decoding takes a
// frame period or more (the viewer cannot keep the stream's rate, so frames would queue) and
// one frame at a time costs at most 20 % of what pipelining could give (the cycle transfer +
// rtt + D within 1.25 × the larger of transfer and D: a long round trip keeps W); back to W
// when both drop under 0.7 P or the cycle grows 20 % past that bound. A viewer that keeps the
// stream's rate keeps W: its frames do not queue. A narrowing is checked by what it does: if
// at its first judgement (eight acks on) the frames acknowledged per second are below 80 % of
// the rate before it, the delay was one that pipelining hides (a viewer that reads in bursts,
// a busy host), and the window goes back to W and is not narrowed again for 10 s (doubling,
// up to 80 s). Without a measured round trip (no PONG yet) the window stays W.
//
// At one frame in flight the keyframes (every two seconds) are what stand out: one that comes
// while an update is still crossing waits for it. So a narrowed subscription also gets a lead,
// the frames an update takes to cross or decode (the larger, / P, rounded up): updates that close
// to the next keyframe are not sent, and the keyframe finds the link free.
//
// Sparse acks (a client granted capability sparse_acks acknowledges only the FRAMEs that ask for
// it, flag `ack`): a viewer far ahead of the stream — every one of the last eight acks back within
// a frame period of the send, so that each frame is consumed before the next one is written, and
// frames small enough that four of them (median size) are at most 64 KB — needs no per-frame
// pacing, only a bound. Its window becomes as many frames as fit 64 KB, from 4 to 8 (8 for the
// 7.5 KB frames of the WebXR hand's level 1), and it is asked to ack keyframes and the frame that
// fills the window only: one ack in 4 to 8 frames. At hundreds of viewers the acks are most of
// what flow control costs the server: each is a wakeup and two reads (the message, and asio's
// next speculative read that finds the socket empty), and a system call costs microseconds on a
// virtual machine. The 64 KB bound what a link that suddenly falls holds beyond W = 2 (170 ms at
// 3 Mbit/s); level-2 frames of the WebXR hand (~40 KB) never go far ahead. A whole period, not
// less, because the acks of a viewer process that serves many sockets (a load tester, a busy
// browser) come after its own loop's delay too, which says nothing about the link. It goes back
// to W with every frame asked for when two acks in a row come 1.5 frame periods or more after
// their send, or one four periods after (one late ack alone is most often a keyframe's fan-out
// to every viewer). Elsewhere every frame is asked for, as without the capability.
//
// A pure state machine over the acks it is given (no clock of its own), tested with made-up
// acks; the session owns one per flow-controlled subscription.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>

#include "session/ack_sample.h"

namespace handcast {

struct FrameWindow {
  std::size_t window = 2;
  std::size_t lead = 0;  // frames before a keyframe in which no update is sent (0: none)
  // Sparse acks: false asks for the acks of keyframes and window-filling frames only.
  bool ack_every_frame = true;
  bool operator==(const FrameWindow&) const = default;
};

class FrameWindowPolicy {
 public:
  // `sparse`: the client acknowledges only the frames asked for (capability sparse_acks).
  explicit FrameWindowPolicy(std::size_t most = 2, bool sparse = false);
  // A viewer far ahead: as many frames as fit 64 KB, from kFastWindow to kMostFastWindow.
  static constexpr std::size_t kFastWindow = 4;
  static constexpr std::size_t kMostFastWindow = 8;
  std::size_t window() const { return current_.window; }
  std::size_t lead() const { return current_.lead; }
  bool ack_every_frame() const { return current_.ack_every_frame; }
  const FrameWindow& current() const { return current_; }
  // The window to use from now on, when this ack changes it. `rtt_us`: the client's base round
  // trip (the smallest of its recent PING/PONG samples), nullopt while none is measured.
  std::optional<FrameWindow> OnAck(const AckSample& ack, std::optional<std::uint64_t> rtt_us);
  // Frames of another size follow (a change of level): the samples so far no longer apply, and
  // a viewer far ahead is judged again from every frame's ack.
  void Restart() {
    count_ = 0;
    if (!current_.ack_every_frame) current_ = FrameWindow{most_, 0, true};
  }

 private:
  struct Sample {
    std::uint64_t now_us = 0, sequence = 0;
    double transit_us = 0.0;  // ack time − send time − decode time
    double decode_us = 0.0;
    std::uint32_t frames = 1;  // the frames this ack covers (sparse acks)
    double bytes = 0.0;        // the frame's
  };
  static constexpr std::size_t kSamples = 8;
  std::size_t most_;
  bool sparse_;
  FrameWindow current_;
  double period_us_ = 0.0;  // the stream's frame period at the last judgement (0: none yet)
  int late_in_row_ = 0;     // far ahead: acks 1.5 periods late in a row
  std::array<Sample, kSamples> samples_{};
  std::size_t count_ = 0, next_ = 0;
  std::uint64_t highest_sequence_ = 0;
  double fps_before_ = 0.0;            // frames acknowledged per second when last narrowed
  bool checking_ = false;              // the narrowing's first judgement is still to come
  std::uint64_t narrow_after_us_ = 0;  // no narrowing before (after one that was undone)
  std::uint64_t backoff_us_ = 10'000'000;
};

}  // namespace handcast
