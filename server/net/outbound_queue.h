// What one connection still has to send, bounded so that a slow or stalled viewer can never
// make the server grow (house style: "bound every queue"; Beast's advanced_server caps its
// queue at 8, chat-multi's unbounded queue is the bug its users hit).
//
// Two classes of message:
//   - control (welcome, errors, stream lists, playback state, pongs): kept in order, at most
//     `max_control` pending; one more means the peer is not reading, and the connection is to be
//     closed (Push returns kOverflow).
//   - frames, per stream: at most `max_frames_per_stream` pending (a chained update picks its
//     payload when it is written: OutboundFrame::chained_reference); the newest wins — pushing onto
//     a full slot drops the oldest pending per-frame update of that stream (a pending keyframe
//     is kept: the updates after it need it) and counts it; a new keyframe supersedes every
//     frame still waiting. The count is reported with the next frame of the stream that goes
//     out (the viewer is told how many it skipped); a keyframe dropped all the same (only
//     keyframes pending) is remembered so the stream layer can send a new one. An update offered
//     again (its sequence already written) is ignored.
// Flow control (PROTOCOL.md section 7, FRAME_ACK): with a frame window W > 0 (a client that
// acknowledges frames), at most W frames of a stream are written and not yet acknowledged; the
// stream's next frames wait in its slot (newest wins, as above) until an acknowledgement frees
// the window; one keyframe sent again with an older sequence (a new level's) goes outside it.
// Without a window (W = 0, clients that do not acknowledge) frames go as soon as the socket takes
// them. Buffers are shared, immutable, one per encoded frame for every viewer (shared_ptr<const>).
// Not thread-safe: each connection touches its queue from its own strand only.
#pragma once

#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <vector>

namespace handcast {

using SharedBytes = std::shared_ptr<const std::vector<std::uint8_t>>;
class Histogram;  // core/metrics.h

// A message made only when a connection needs it, then shared by every connection that does
// (Get() is thread-safe, computes once, and may return null when it cannot be made).
class DeferredBytes {
 public:
  virtual ~DeferredBytes() = default;
  virtual SharedBytes Get() const = 0;
};

struct OutboundFrame {
  std::uint32_t stream_id = 0;
  bool keyframe = false;
  SharedBytes bytes;           // the whole encoded message (header + payload)
  std::uint64_t sequence = 0;  // the FRAME's, for acknowledgements (0: none given)
  // When given: observes capture_us → the time the frame is written to the socket, in seconds.
  std::shared_ptr<Histogram> latency = nullptr;
  std::uint64_t capture_us = 0;
  // An update's distance to its stream's next interval keyframe, in frames (0: unknown or none):
  // a link-bound subscription leaves the link free for the keyframe (SetStreamWindow's lead).
  std::uint32_t frames_to_keyframe = 0;
  // A chained update (PROTOCOL.md section 5, meshopt updates): `bytes` applies only on top of
  // frame `chained_reference` of the stream. Written to a connection whose last frame written of
  // the stream is another (it skipped one, or got a keyframe since), `fallback` goes instead:
  // the same frame against the keyframe, made on first need (null: the frame is dropped and
  // counted, as a frame of a full slot; the next one goes against the keyframe). TCP and
  // WebSocket deliver in order, so the
  // last frame written is the one the viewer decoded before: no acknowledgement is needed.
  std::uint64_t chained_reference = 0;
  std::shared_ptr<const DeferredBytes> fallback = nullptr;
};

struct OutboundItem {
  SharedBytes bytes;
  bool is_frame = false;
  std::uint32_t stream_id = 0;
  std::uint32_t dropped_before = 0;  // frames of this stream skipped since the last one sent
  bool keyframe = false;
  std::uint64_t sequence = 0;
  std::shared_ptr<Histogram> latency = nullptr;  // OutboundFrame's
  std::uint64_t capture_us = 0;
  bool ack_requested = false;  // FRAME flag `ack` for this viewer (sparse acks)
};

class OutboundQueue {
 public:
  enum class PushResult { kQueued, kReplacedOldest, kOverflow };

  OutboundQueue(std::size_t max_control = 64, std::size_t max_frames_per_stream = 2)
      : max_control_(max_control), max_frames_(max_frames_per_stream) {}

  PushResult PushControl(SharedBytes bytes);
  PushResult PushFrame(OutboundFrame frame);

  // The next item to write, in arrival order across classes (control first when both wait).
  std::optional<OutboundItem> Pop();
  bool empty() const { return control_.empty() && pending_frames_ == 0; }
  std::size_t pending_bytes() const { return pending_bytes_; }

  std::uint64_t frames_dropped() const { return frames_dropped_; }
  // True once a keyframe of `stream_id` was dropped; cleared by TakeKeyframeNeeded.
  bool TakeKeyframeNeeded(std::uint32_t stream_id);
  // Forget a stream (unsubscribed): its pending frames and counters go.
  void DropStream(std::uint32_t stream_id);

  // Flow control: the window W (0: none). Frames already in flight stay counted. `sparse`: the
  // client acknowledges only the frames asked for (FRAME flag `ack`, OutboundItem::ack_requested).
  void SetFrameWindow(std::size_t window, bool sparse = false) {
    window_ = window;
    sparse_ = sparse;
  }
  // Another window for one stream (≥ 1; 0: W again), while a window is set. With `lead` > 0,
  // updates within `lead` frames of the next keyframe are not written but wait to be replaced
  // (by the keyframe, or a newer frame): on a link that takes several frame periods per frame
  // they would still be crossing it when the keyframe comes, and hold it back. With sparse acks,
  // `ack_every_frame` false asks for the ack of keyframes and of the frame that fills the window
  // only (a viewer far ahead of the stream: session/frame_window.h); true asks for every one.
  void SetStreamWindow(std::uint32_t stream_id, std::size_t window, std::size_t lead = 0,
                       bool ack_every_frame = true);
  std::size_t frame_window() const { return window_; }
  // An acknowledgement of every written frame of `stream_id` up to `sequence` (one at or below
  // an earlier acknowledgement frees what it covers, such as a keyframe sent again with an old
  // sequence). False, and nothing changes, for a sequence above every frame of the stream
  // written so far.
  bool Acknowledge(std::uint32_t stream_id, std::uint64_t sequence);
  // A new subscription to `stream_id` starts with an empty window of W (frames of an earlier one
  // may never be acknowledged: a client drops what arrives after UNSUBSCRIBE).
  void ResetFrameWindow(std::uint32_t stream_id);
  std::size_t in_flight(std::uint32_t stream_id) const;

 private:
  struct StreamSlot {
    std::uint32_t stream_id = 0;
    std::deque<OutboundFrame> frames;
    std::uint32_t dropped_unreported = 0;
    bool keyframe_needed = false;
    std::vector<std::uint64_t> in_flight;  // sequences written, not yet acknowledged (window)
    std::uint64_t highest_written = 0;
    std::uint64_t last_written = 0;     // the sequence of the frame written last (chained updates)
    std::size_t window = 0;             // SetStreamWindow's (0: the connection's)
    std::size_t lead = 0;               // SetStreamWindow's
    std::uint64_t resent_keyframe = 0;  // a keyframe sent again, in flight outside the window
    bool ack_every_frame = true;        // SetStreamWindow's
    std::uint64_t ack_wanted = 0;       // the newest frame asked for and not yet acknowledged
  };
  StreamSlot& Slot(std::uint32_t stream_id);
  void DropPending(StreamSlot& slot, std::size_t index);

  std::size_t max_control_, max_frames_;
  std::deque<SharedBytes> control_;
  std::vector<StreamSlot> slots_;  // few streams per connection: a flat vector beats a map
  std::size_t next_slot_ = 0;      // round-robin between streams
  std::size_t pending_frames_ = 0;
  std::size_t pending_bytes_ = 0;
  std::uint64_t frames_dropped_ = 0;
  std::size_t window_ = 0;
  bool sparse_ = false;
};

}  // namespace handcast
