#include "session/lod_controller.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace handcast {
namespace {

constexpr double kBehind = 0.85;        // delivery below this: step down
constexpr double kKeepingUp = 0.95;     // delivery at least this: may step up
constexpr double kDownHeadroom = 1.25;  // a lower level must fit in what was delivered
constexpr double kUpHeadroom = 1.2;     // the next level must fit the measured capacity
// A level's frames are predicted from another's by vertex count to this power: per vertex they
// shrink as the mesh refines (the deltas of a smoother surface code in fewer bits).
constexpr double kBytesPerVertexExponent = 0.9;
constexpr std::uint64_t kMinFrames = 6;  // frames in a window before it is judged
constexpr std::uint64_t kUndoneWithinUs = 3'000'000;
constexpr std::uint64_t kStableUs = 30'000'000;
constexpr std::uint64_t kCapacityMemoryUs = 5'000'000;  // largest frames kept this long
constexpr int kLateRun = 3;                             // late acks in a row: judged at once

// An ack later than this is late: four frame periods, and at least 100 ms.
double LateBoundUs(double period_us) { return std::max(4.0 * period_us, 100'000.0); }

double Median(std::vector<double>& v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

std::string Format(const char* fmt, double a, double b = 0.0, double c = 0.0) {
  char buf[160];
  std::snprintf(buf, sizeof buf, fmt, a, b, c);
  return buf;
}

}  // namespace

LodController::LodController(std::vector<std::uint32_t> vertex_counts, int highest,
                             LodControllerOptions options)
    : vertex_counts_(std::move(vertex_counts)),
      options_(options),
      hold_us_(options.min_hold_us),
      seen_bytes_(vertex_counts_.size(), 0.0) {
  const int top = static_cast<int>(vertex_counts_.size()) - 1;
  highest_ = std::clamp(highest, 0, std::max(top, 0));
}

double LodController::Scale(int from, int to) const {
  const double a = vertex_counts_[static_cast<std::size_t>(from)];
  const double b = vertex_counts_[static_cast<std::size_t>(to)];
  return a > 0.0 ? b / a : 1.0;
}

double LodController::PredictBytes(double frame_bytes, int to) const {
  const double seen = seen_bytes_[static_cast<std::size_t>(to)];
  if (seen > 0.0) return seen;  // measured while the viewer was at that level
  return frame_bytes * std::pow(Scale(level_, to), kBytesPerVertexExponent);
}

std::optional<LodChange> LodController::OnAck(const AckSample& ack) {
  // A frame of the level before the last change, or a keyframe sent again (a new level's first
  // frame is its last interval keyframe, with an older sequence): not this level's delivery.
  if (ack.lod != level_ || ack.sequence < highest_sequence_) return std::nullopt;
  highest_sequence_ = ack.sequence;
  Window& w = window_;
  if (changed_us_ == 0) changed_us_ = ack.now_us;  // the first ack: the level is held from now
  if (w.frames == 0) {
    w.start_us = ack.now_us;
    w.first_sequence = ack.sequence;
  } else if (ack.sequence <= w.last_sequence) {
    return std::nullopt;  // an older frame (a keyframe sent again): counted once
  }
  w.last_sequence = ack.sequence;
  // A sparse ack covers the frames received since the last one (theirs taken as its size).
  const std::uint32_t covered = std::max<std::uint32_t>(ack.frames, 1);
  w.frames += covered;
  w.bytes += static_cast<std::uint64_t>(ack.bytes) * covered;
  w.frame_bytes.push_back(ack.bytes);
  w.decode_us.push_back(ack.decode_us);
  if (ack.send_us != 0 && ack.now_us > ack.send_us) {
    const double delay = static_cast<double>(ack.now_us - ack.send_us);
    w.ack_delay_us.push_back(delay);
    if (ack.bytes >= w.largest_bytes) {
      const double transit = std::max(100.0, delay - ack.decode_us);
      w.largest_bytes = ack.bytes;
      w.largest_bps = ack.bytes * 8.0 * 1e6 / transit;
    }
    late_in_row_ = (period_us_ > 0.0 && delay > LateBoundUs(period_us_)) ? late_in_row_ + 1 : 0;
  }
  const bool late_run = late_in_row_ >= kLateRun && level_ > 0 && w.frames >= kLateRun;
  if (!late_run && (ack.now_us - w.start_us < options_.window_us || w.frames < kMinFrames))
    return std::nullopt;
  std::optional<LodChange> change = Decide(ack.now_us, late_run);
  window_ = Window{};
  late_in_row_ = 0;
  return change;
}

double LodController::CapacityBps(std::uint64_t now_us) const {
  const Largest* best = nullptr;
  for (const Largest& l : largest_)
    if (now_us - l.at_us <= kCapacityMemoryUs && (!best || l.bytes > best->bytes)) best = &l;
  return best ? best->bps : 0.0;
}

std::optional<LodChange> LodController::Switch(int lod, std::uint64_t now_us, std::string reason) {
  LodChange change{lod, level_, std::move(reason)};
  if (lod < level_) {
    largest_.clear();  // measured before the link fell: no measure of it now
    if (last_up_us_ != 0 && now_us - last_up_us_ < kUndoneWithinUs)
      hold_us_ = std::min(hold_us_ * 2, options_.max_hold_us);  // the probe failed
    last_down_us_ = now_us;
  } else {
    last_up_us_ = now_us;
  }
  level_ = lod;
  changed_us_ = now_us;
  return change;
}

std::optional<LodChange> LodController::Decide(std::uint64_t now_us, bool late_run) {
  Window& w = window_;
  const double seconds = std::max(1e-3, static_cast<double>(now_us - w.start_us) * 1e-6);
  const double produced = static_cast<double>(w.last_sequence - w.first_sequence + 1);
  const double delivery = static_cast<double>(w.frames) / produced;
  // Frames the stream made per second (a short run's span says little of it: the last window's).
  const double rate_hz = late_run && period_us_ > 0.0 ? 1e6 / period_us_ : produced / seconds;
  const double period_us = 1e6 / rate_hz;
  const double delivered_bps = static_cast<double>(w.bytes) * 8.0 / seconds;
  const double ack_delay_us = Median(w.ack_delay_us);
  const double frame_bytes = Median(w.frame_bytes);
  const double decode_us = Median(w.decode_us);
  period_us_ = period_us;
  seen_bytes_[static_cast<std::size_t>(level_)] = frame_bytes;
  if (w.largest_bytes > 0.0) {
    std::erase_if(largest_, [&](const Largest& l) { return now_us - l.at_us > kCapacityMemoryUs; });
    largest_.push_back({now_us, w.largest_bytes, w.largest_bps});
  }
  const double capacity_bps = CapacityBps(now_us);
  if (last_down_us_ != 0 && now_us - last_down_us_ > kStableUs) hold_us_ = options_.min_hold_us;

  const bool late = late_run || ack_delay_us > LateBoundUs(period_us);
  if ((delivery < kBehind || late) && level_ > 0) {
    // What the viewer took in, spent on a lower level's frames (scaled by vertex count).
    int target = 0;
    for (int l = level_ - 1; l > 0; --l) {
      const double need_bps = PredictBytes(frame_bytes, l) * 8.0 * rate_hz * kDownHeadroom;
      const double need_decode = decode_us * Scale(level_, l) * rate_hz * kDownHeadroom;
      if (need_bps <= delivered_bps && need_decode <= 1e6) {
        target = l;
        break;
      }
    }
    return Switch(target, now_us,
                  late ? Format("frames acknowledged %.0f ms after sending (%.0f frames/s)",
                                ack_delay_us * 1e-3, rate_hz)
                       : Format("%.0f of %.0f frames/s acknowledged", delivery * rate_hz, rate_hz));
  }
  if (delivery >= kKeepingUp && !late && level_ < highest_ && now_us - changed_us_ >= hold_us_) {
    const int next = level_ + 1;
    const double need_bps = PredictBytes(frame_bytes, next) * 8.0 * rate_hz * kUpHeadroom;
    const double need_decode = decode_us * Scale(level_, next) * rate_hz * kUpHeadroom;
    if (capacity_bps >= need_bps && need_decode <= 1e6)
      return Switch(next, now_us,
                    Format("keeping up: link %.1f Mbit/s, decode %.1f ms, level %.0f fits",
                           capacity_bps * 1e-6, decode_us * 1e-3, next));
  }
  return std::nullopt;
}

}  // namespace handcast
