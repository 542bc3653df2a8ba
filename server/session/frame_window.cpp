#include "session/frame_window.h"

#include <algorithm>
#include <cmath>

namespace handcast {
namespace {

constexpr double kBound = 1.0;  // transfer or decoding ≥ P: the viewer cannot keep the rate
constexpr double kFree = 0.7;   // both < 0.7 P: it can again, with room
constexpr double kPipelineGain = 1.25;  // one at a time may cost this much over pipelining
constexpr double kHysteresis = 1.2;
constexpr double kKeptRate = 0.8;  // a narrowing that keeps less of the frame rate is undone
constexpr std::uint64_t kMaxBackoffUs = 80'000'000;
constexpr double kMaxLead = 30.0;              // frames (half a second at 60 Hz)
constexpr std::uint64_t kMinSpanUs = 100'000;  // the samples' span before the period is judged
constexpr double kFastShare = 1.0;             // every ack within this share of a period: far ahead
constexpr double kFastBytes = 64 * 1024;  // at most this much in a far-ahead window (median frame)
constexpr double kLate = 1.5;             // periods: an ack this late counts toward leaving
constexpr int kLateToLeave = 2;           // acks that late in a row end it
constexpr double kVeryLate = 4.0;         // periods: one ack this late ends it

template <std::size_t N>
double Median(std::array<double, N> v, std::size_t n) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(n / 2);
  std::nth_element(v.begin(), mid, v.begin() + static_cast<std::ptrdiff_t>(n));
  return *mid;
}

}  // namespace

FrameWindowPolicy::FrameWindowPolicy(std::size_t most, bool sparse)
    : most_(std::max<std::size_t>(most, 1)), sparse_(sparse), current_{most_, 0, true} {}

std::optional<FrameWindow> FrameWindowPolicy::OnAck(const AckSample& ack,
                                                    std::optional<std::uint64_t> rtt_us) {
  // An old frame (a keyframe sent again) or one without the send time: not a transfer sample.
  if (ack.sequence <= highest_sequence_ || ack.send_us == 0 || ack.now_us < ack.send_us)
    return std::nullopt;
  highest_sequence_ = ack.sequence;
  const double delay = static_cast<double>(ack.now_us - ack.send_us);
  samples_[next_] = {ack.now_us,
                     ack.sequence,
                     std::max(0.0, delay - ack.decode_us),
                     static_cast<double>(ack.decode_us),
                     std::max<std::uint32_t>(ack.frames, 1),
                     static_cast<double>(ack.bytes)};
  next_ = (next_ + 1) % kSamples;
  count_ = std::min(count_ + 1, kSamples);
  // A viewer far ahead whose acks come 1.5 frame periods late twice in a row (one alone is a
  // keyframe's fan-out to every viewer), or four periods late once: every frame's ack again.
  if (!current_.ack_every_frame && period_us_ > 0.0) {
    late_in_row_ = delay >= kLate * period_us_ ? late_in_row_ + 1 : 0;
    if (late_in_row_ >= kLateToLeave || delay >= kVeryLate * period_us_) {
      current_ = FrameWindow{most_, 0, true};
      count_ = 0;
      late_in_row_ = 0;
      return current_;
    }
  }
  if (count_ < kSamples || !rtt_us || most_ == 1) return std::nullopt;

  std::array<double, kSamples> transit{}, decode{}, bytes{};
  std::uint64_t first_us = ~0ull, last_us = 0, first_seq = ~0ull, last_seq = 0;
  double frames = 0.0, first_frames = 0.0, slowest_ack = 0.0;
  for (std::size_t i = 0; i < kSamples; ++i) {
    const Sample& s = samples_[i];
    transit[i] = s.transit_us;
    decode[i] = s.decode_us;
    bytes[i] = s.bytes;
    slowest_ack = std::max(slowest_ack, s.transit_us + s.decode_us);
    frames += s.frames;
    if (s.now_us < first_us) first_frames = s.frames;
    first_us = std::min(first_us, s.now_us);
    last_us = std::max(last_us, s.now_us);
    first_seq = std::min(first_seq, s.sequence);
    last_seq = std::max(last_seq, s.sequence);
  }
  if (last_us - first_us < kMinSpanUs || last_seq == first_seq) return std::nullopt;
  // The stream's frame period: sequences advance once per frame made, delivered or not.
  const double period =
      static_cast<double>(last_us - first_us) / static_cast<double>(last_seq - first_seq);
  period_us_ = period;
  if (!current_.ack_every_frame) return std::nullopt;  // far ahead: left above, at a late ack
  if (sparse_ && current_.window == most_ && most_ > 1 && slowest_ack < kFastShare * period &&
      static_cast<double>(kFastWindow) * Median(bytes, kSamples) <= kFastBytes) {
    // As many frames as fit the 64 KB, from 4 to 8: the acks asked for are one per window.
    const double fit = kFastBytes / std::max(1.0, Median(bytes, kSamples));
    const auto fast = static_cast<std::size_t>(std::clamp(
        std::floor(fit), static_cast<double>(kFastWindow), static_cast<double>(kMostFastWindow)));
    current_ = FrameWindow{std::max(fast, most_), 0, false};
    count_ = 0;
    return current_;
  }
  const double rtt = static_cast<double>(*rtt_us);
  const double q = std::max(0.0, Median(transit, kSamples) - rtt);
  const double d = Median(decode, kSamples);
  const std::size_t window = current_.window;
  // The frame's own transfer. At W a frame may also have waited behind the other one in flight:
  // on the link (then q is about twice the transfer) or in a decoder slower than the stream
  // (then up to one decoding).
  double transfer = q;
  if (window > 1 && d >= period)
    transfer = std::max(0.0, q - d);
  else if (window > 1 && q > period)
    transfer = q / 2.0;
  const double slowest = std::max(transfer, d);
  const double cycle = transfer + rtt + d;  // one frame at a time
  const double bound = kPipelineGain * slowest;
  // Frames acknowledged per second, to check a narrowing by what it did.
  const double fps = (frames - first_frames) * 1e6 / static_cast<double>(last_us - first_us);
  FrameWindow want = current_;
  if (window > 1 && slowest >= kBound * period && cycle <= bound &&
      ack.now_us >= narrow_after_us_) {
    want.window = 1;
    fps_before_ = fps;
    checking_ = true;
  }
  if (window == 1 && (slowest < kFree * period || cycle > kHysteresis * bound)) want.window = most_;
  // The first judgement after a narrowing checks it (later changes of the rate are the
  // stream's: its frames grow and shrink with the motion).
  const bool check = window == 1 && checking_;
  if (window == 1) checking_ = false;
  if (check && fps < kKeptRate * fps_before_) {
    // One at a time cost more frames than it should: a delay that pipelining hides (a viewer
    // that reads in bursts, a busy host), not a slow link or decoder. Back, and not again soon.
    want.window = most_;
    narrow_after_us_ = ack.now_us + backoff_us_;
    backoff_us_ = std::min(backoff_us_ * 2, kMaxBackoffUs);
  }
  want.lead = want.window == 1
                  ? static_cast<std::size_t>(std::clamp(std::ceil(slowest / period), 1.0, kMaxLead))
                  : 0;
  if (want == current_) return std::nullopt;
  if (want.window != current_.window) count_ = 0;  // judge the new window by its own frames
  current_ = want;
  return current_;
}

}  // namespace handcast
