#include "net/outbound_queue.h"

#include <algorithm>

namespace handcast {

OutboundQueue::StreamSlot& OutboundQueue::Slot(std::uint32_t stream_id) {
  for (auto& s : slots_)
    if (s.stream_id == stream_id) return s;
  slots_.push_back(StreamSlot{});
  slots_.back().stream_id = stream_id;
  return slots_.back();
}

OutboundQueue::PushResult OutboundQueue::PushControl(SharedBytes bytes) {
  if (control_.size() >= max_control_) return PushResult::kOverflow;
  pending_bytes_ += bytes->size();
  control_.push_back(std::move(bytes));
  return PushResult::kQueued;
}

void OutboundQueue::DropPending(StreamSlot& slot, std::size_t index) {
  const OutboundFrame& old = slot.frames[index];
  if (old.keyframe) slot.keyframe_needed = true;
  pending_bytes_ -= old.bytes->size();
  slot.frames.erase(slot.frames.begin() + static_cast<std::ptrdiff_t>(index));
  --pending_frames_;
  ++slot.dropped_unreported;
  ++frames_dropped_;
}

OutboundQueue::PushResult OutboundQueue::PushFrame(OutboundFrame frame) {
  StreamSlot& slot = Slot(frame.stream_id);
  PushResult result = PushResult::kQueued;
  // An update offered again that this connection already has (the stream re-offers its last
  // one when the pose holds, for a subscription that held it back): nothing to do.
  if (!frame.keyframe && frame.sequence > 0) {
    if (slot.highest_written > 0 && frame.sequence <= slot.highest_written) return result;
    for (auto& pending : slot.frames)
      if (pending.sequence == frame.sequence) {  // waiting: it goes as offered now
        pending.frames_to_keyframe = frame.frames_to_keyframe;
        return result;
      }
  }
  if (frame.keyframe) {
    // A keyframe carries everything: the frames waiting before it are obsolete.
    while (!slot.frames.empty()) DropPending(slot, 0);
    result = slot.dropped_unreported > 0 ? PushResult::kReplacedOldest : PushResult::kQueued;
    slot.keyframe_needed = false;
  } else if (slot.frames.size() >= max_frames_) {
    // Newest wins: the oldest pending per-frame update goes; a pending keyframe stays (the
    // updates after it need it), unless nothing else is left to drop.
    std::size_t victim = 0;
    while (victim < slot.frames.size() && slot.frames[victim].keyframe) ++victim;
    if (victim == slot.frames.size()) victim = 0;
    DropPending(slot, victim);
    result = PushResult::kReplacedOldest;
  }
  pending_bytes_ += frame.bytes->size();
  slot.frames.push_back(std::move(frame));
  ++pending_frames_;
  return result;
}

std::optional<OutboundItem> OutboundQueue::Pop() {
  if (!control_.empty()) {
    OutboundItem item;
    item.bytes = std::move(control_.front());
    control_.pop_front();
    pending_bytes_ -= item.bytes->size();
    return item;
  }
  if (pending_frames_ == 0) return std::nullopt;
  for (std::size_t i = 0; i < slots_.size(); ++i) {
    StreamSlot& slot = slots_[(next_slot_ + i) % slots_.size()];
    if (slot.frames.empty()) continue;
    const std::size_t window = slot.window > 0 ? slot.window : window_;
    // Waits for an ack. With sparse acks a viewer acks only the frames asked for: if none of
    // those is in flight (the window shrank under frames written unasked), one more goes, asked.
    const bool full = window_ > 0 && slot.in_flight.size() >= window;
    if (full && !(sparse_ && slot.ack_wanted == 0)) continue;
    if (window_ > 0 && slot.lead > 0 && !slot.frames.front().keyframe) {
      const std::uint32_t to_keyframe = slot.frames.front().frames_to_keyframe;
      if (to_keyframe > 0 && to_keyframe <= slot.lead) continue;  // the keyframe's turn is near
    }
    next_slot_ = (next_slot_ + i + 1) % slots_.size();
    OutboundFrame f = std::move(slot.frames.front());
    slot.frames.pop_front();
    --pending_frames_;
    pending_bytes_ -= f.bytes->size();
    if (f.fallback && !f.keyframe && slot.last_written != f.chained_reference) {
      // This viewer does not hold the chained update's reference: the one against the keyframe.
      SharedBytes alternative = f.fallback->Get();
      if (!alternative) {
        ++slot.dropped_unreported;
        ++frames_dropped_;
        return Pop();  // the next item, if any
      }
      f.bytes = std::move(alternative);
    }
    slot.last_written = f.sequence;
    OutboundItem item;
    item.bytes = std::move(f.bytes);
    item.is_frame = true;
    item.stream_id = f.stream_id;
    item.keyframe = f.keyframe;
    item.sequence = f.sequence;
    if (window_ > 0) {
      // A keyframe sent again (older than frames already written: a new level's, a keyframe
      // request's) comes with the update after it, whose ack covers both; a viewer may not ack
      // the old sequence at all. So one such keyframe at a time takes no place in the window.
      if (f.keyframe && f.sequence < slot.highest_written && slot.resent_keyframe == 0)
        slot.resent_keyframe = f.sequence;
      else
        slot.in_flight.push_back(f.sequence);
      // Sparse acks: ask for this frame's ack when it is a keyframe (the level's measure of the
      // link), when every frame's is wanted, or when it fills the window (or goes past it).
      if (sparse_ && (f.keyframe || slot.ack_every_frame || slot.in_flight.size() >= window)) {
        item.ack_requested = true;
        slot.ack_wanted = std::max(slot.ack_wanted, f.sequence);
      }
    }
    slot.highest_written = std::max(slot.highest_written, f.sequence);
    item.latency = std::move(f.latency);
    item.capture_us = f.capture_us;
    item.dropped_before = slot.dropped_unreported;
    slot.dropped_unreported = 0;
    return item;
  }
  return std::nullopt;
}

bool OutboundQueue::TakeKeyframeNeeded(std::uint32_t stream_id) {
  for (auto& s : slots_)
    if (s.stream_id == stream_id && s.keyframe_needed) {
      s.keyframe_needed = false;
      return true;
    }
  return false;
}

bool OutboundQueue::Acknowledge(std::uint32_t stream_id, std::uint64_t sequence) {
  for (auto& s : slots_) {
    if (s.stream_id != stream_id) continue;
    if (sequence > s.highest_written) return false;  // never written on this connection
    std::erase_if(s.in_flight, [&](std::uint64_t written) { return written <= sequence; });
    if (s.resent_keyframe != 0 && s.resent_keyframe <= sequence) s.resent_keyframe = 0;
    if (s.ack_wanted <= sequence) s.ack_wanted = 0;
    return true;
  }
  return false;
}

void OutboundQueue::SetStreamWindow(std::uint32_t stream_id, std::size_t window, std::size_t lead,
                                    bool ack_every_frame) {
  StreamSlot& slot = Slot(stream_id);
  slot.window = window;
  slot.lead = lead;
  slot.ack_every_frame = ack_every_frame;
}

void OutboundQueue::ResetFrameWindow(std::uint32_t stream_id) {
  for (auto& s : slots_)
    if (s.stream_id == stream_id) {
      s.in_flight.clear();
      s.resent_keyframe = 0;
      s.window = 0;
      s.lead = 0;
      s.ack_every_frame = true;
      s.ack_wanted = 0;
    }
}

std::size_t OutboundQueue::in_flight(std::uint32_t stream_id) const {
  for (const auto& s : slots_)
    if (s.stream_id == stream_id) return s.in_flight.size() + (s.resent_keyframe != 0 ? 1 : 0);
  return 0;
}

void OutboundQueue::DropStream(std::uint32_t stream_id) {
  auto it = std::find_if(slots_.begin(), slots_.end(),
                         [&](const StreamSlot& s) { return s.stream_id == stream_id; });
  if (it == slots_.end()) return;
  for (const auto& f : it->frames) pending_bytes_ -= f.bytes->size();
  pending_frames_ -= it->frames.size();
  slots_.erase(it);
  next_slot_ = 0;
}

}  // namespace handcast
