// A stream: one posed rig driven by one source, encoded once per tick and level of detail and
// shared by every viewer that subscribed to it. Stream::Tick is the frame pipeline, written in
// one place:
//
//   sample (live slot or replay) → RunDeform (pose → skin → subdivide → wrinkles → normals)
//   → encode (Draco keyframe or per-frame update) → publish (one shared buffer to every viewer)
//
// Variants (PROTOCOL.md section 5, SUBSCRIBE): a viewer subscribes to a (level, variant); the
// variant is its subscription options (protocol::kOption*; 0 the default). A stream with
// wrinkles offers the variant no_wrinkles. A tick computes each (level, variant) that has a
// subscriber, and only those: one RunDeform per level serves both variants (skin and subdivide
// once; the wrinkles only on the wrinkled copy, DeformOutputs), and each (level, variant) has its
// own encoder, keyframes and held last update, shared by all its viewers.
//
// Prepared once: the rig, its weights, one DeformPlan + DeformFrame per level of detail and one
// FrameEncoder per (level, variant). A tick allocates only the shared message buffers it hands
// to the network.
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "codec/frame_encoder.h"
#include "core/metrics.h"
#include "deform/deform_plan.h"
#include "deform/rig_setup.h"
#include "net/connection.h"
#include "protocol/cpp/message.h"
#include "source/sample_log.h"
#include "stream/sample_source.h"

namespace handcast {

struct StreamSettings {
  std::string name;
  std::string rig;                          // rig spec: configs/rigs/*.json, a .glb, builtin:finger
  std::vector<int> lod_levels = {0, 1, 2};  // subdivision level of each level of detail
  bool wrinkles = true;
  bool stretch = true;  // send the stretch map (compression scalar)
  double rate_hz = 60.0;
  int keyframe_interval = 120;  // ticks between keyframes (late joiners get one at once)
  // Box filled from the rig when range_m == 0. Per-frame updates are kFromKeyframe by default
  // (FrameCodecOptions; the integer change since the last keyframe, smaller than kPositions'
  // floats; docs/performance.md): the stream record carries the grid a client needs for them
  // (PROTOCOL.md section 5). Config key "delta_format" picks another format.
  // Keyframes carry no NORMAL (issue 11; docs/performance.md): every client computes the
  // normals from the keyframe's triangles as it does for every update, with the server's formula
  // (area-weighted, welded); NORMAL was 44 % of a level-2 keyframe's bytes and 14 % of its
  // encode time. codec.normals = true sends them (the FRAME flag `normals` says so).
  // Meshopt updates (issue 11; docs/performance.md has the figures): a viewer granted capability
  // meshopt_updates gets them instead of the Draco updates, the chained one when it holds the
  // frame before, else the one against the keyframe (OutboundFrame::chained_reference).
  // Encoded only while such a viewer watches; with kFromKeyframe only (where every viewer of a
  // level holds the same keyframe). codec.meshopt_updates = false turns them off.
  FrameCodecOptions codec = [] {
    FrameCodecOptions o;
    o.normals = false;
    o.meshopt_updates = true;
    return o;
  }();
  // Live streams' joint_poses samples: the semantic checks and the bound (pose/joint_poses.h).
  JointPoseChecks pose_checks;
  // Live streams' leap samples: which hand, mirrored or not (source/leap_to_angles.h).
  LeapConversionOptions leap;
  // Source: exactly one of live, replay samples.
  bool live = false;
  std::shared_ptr<const std::vector<JointSample>> replay_samples;
  std::string replay_origin;  // file it came from, for the stream list
  bool replay_loop = true;
  double replay_speed = 1.0;
  // Live streams: record every sample the stream renders to this handcast log (append-only,
  // flushed per record). An existing file is never overwritten: ".1", ".2", ... are tried.
  std::string record_path;
};

// Per level of detail, for /metrics (latency histograms a dashboard can plot).
struct LodTimings {
  std::shared_ptr<Histogram> encode_seconds;  // one frame's encoding (keyframe or update)
  // Sample capture → the frame written to a viewer's socket (observed by the network layer).
  std::shared_ptr<Histogram> capture_to_send_seconds;
};

struct StreamCounters {
  std::atomic<std::uint64_t> ticks{0}, frames_encoded{0}, keyframes{0}, bytes_encoded{0};
  std::atomic<std::uint64_t> frames_sent{0}, pipeline_us_total{0}, encode_us_total{0};
  // Vertices the encoder clamped into the box (summed over the frames encoded, every level),
  // and the frames with any: a hand the box does not hold (never silent: /metrics, the log
  // once per stream, STATUS to the publisher).
  std::atomic<std::uint64_t> clamped_vertices{0}, clamped_frames{0};
};

class Stream {
 public:
  static StatusOr<std::unique_ptr<Stream>> Create(std::uint32_t id, const StreamSettings& settings,
                                                  const std::string& cache_dir);

  std::uint32_t id() const { return id_.load(std::memory_order_acquire); }
  const std::string& name() const { return settings_.name; }
  const StreamSettings& settings() const { return settings_; }
  bool is_live() const { return live_ != nullptr; }
  const Rig& rig() const { return loaded_.rig; }
  protocol::StreamInfo Info() const;
  const StreamCounters& counters() const { return counters_; }
  const LodTimings& timings(std::size_t lod) const { return lods_[lod].timings; }
  std::chrono::nanoseconds period() const;

  // The subscription options the stream offers (protocol::kOption*; its record's `options`).
  std::uint32_t offered_options() const { return offered_options_; }

  // Viewers. Thread-safe. `options`: the variant (protocol::kOption*; each must be offered, else
  // invalid argument naming it, and the subscription, if any, stays as it was). `meshopt`: the
  // viewer decodes meshopt updates (capability meshopt_updates).
  Status Subscribe(const ConnectionPtr& connection, int lod, std::uint32_t options = 0,
                   bool meshopt = false);
  // A bool where the options go is a mistake (it would ask for option bit 0): refused.
  Status Subscribe(const ConnectionPtr& connection, int lod, bool) = delete;
  void Unsubscribe(std::uint64_t connection_id);
  void RequestKeyframe(std::uint64_t connection_id);
  std::size_t subscriber_count() const;

  // Publisher and playback. Thread-safe.
  LiveSource* live_source() { return live_.get(); }        // null for a replay
  ReplaySource* replay_source() { return replay_.get(); }  // null for a live stream
  std::optional<protocol::PlaybackState> Playback(double now_s) const;
  bool TakePublisherSlot(std::uint64_t connection_id);  // false: another publisher holds it
  void ReleasePublisherSlot(std::uint64_t connection_id);
  bool publisher_present() const { return publisher_.load() != 0; }
  // Recording (live streams): every sample the stream renders, to a handcast log (append-only,
  // flushed per record). An existing file is never overwritten: ".1", ".2", ... are tried.
  // StartRecording refuses while recording; CloseRecording (stop) flushes and closes it (no-op
  // when not recording). Thread-safe.
  Status StartRecording(const std::string& path);
  std::string recording_path() const;  // "" when not recording
  Status CloseRecording();
  // The stream as at start under a new id (PROTOCOL.md: ids are not reused): subscribers dropped,
  // the pose back to bind (on the next tick), no samples received (state waiting). A recording
  // goes on: the next publisher's samples are appended after the gap. For a live stream whose
  // publisher did not come back in time. Thread-safe.
  void Reassign(std::uint32_t new_id);

  // The frame pipeline for one tick (called by the scheduler's thread for this stream only).
  void Tick(double now_s, std::uint64_t now_us);

 private:
  // One (level, variant)'s encoding state.
  struct Variant {
    std::uint32_t options = 0;  // protocol::kOption*
    std::optional<FrameEncoder> encoder;
    std::vector<std::uint8_t> payload;
    std::uint64_t ticks_since_keyframe = 0;
    // kFromKeyframe: the last interval keyframe's message. A late joiner (or a viewer that asked
    // for a keyframe) gets it and then this tick's update, so every viewer of the level shares
    // one keyframe, the reference of the updates (no keyframe encoded on demand).
    SharedBytes last_keyframe;
    std::uint64_t last_keyframe_sequence = 0;
    // The last update sent, offered once more when the pose holds: a link-bound viewer may have
    // held it back for a keyframe that a held pose does not bring (OutboundQueue's lead).
    SharedBytes last_update;
    std::uint64_t last_update_sequence = 0;
    // The same for meshopt updates: the chained message, its reference, and the one against
    // the keyframe (made on demand).
    SharedBytes last_meshopt;
    std::uint64_t last_meshopt_reference = 0;
    std::shared_ptr<const DeferredBytes> last_meshopt_fallback;
  };
  // At most this many variants (the default, no_wrinkles).
  static constexpr std::size_t kMaxVariants = 2;
  struct Lod {
    int level = 0;
    std::unique_ptr<DeformPlan> plan;
    DeformFrame frame;
    std::vector<Variant> variants;  // [0] the default; then one per offered option set
    LodTimings timings;             // every variant's (the metrics are per level, as before)
  };
  struct Target {  // a subscriber as one tick sees it
    ConnectionPtr connection;
    int lod = 0;
    std::size_t variant = 0;  // index in Lod::variants
    bool needs_keyframe = false;
    bool meshopt = false;
  };
  struct Subscriber {
    std::weak_ptr<Connection> connection;
    std::uint64_t connection_id = 0;
    int lod = 0;
    std::size_t variant = 0;
    bool needs_keyframe = true;
    bool meshopt = false;
  };
  // What a tick shares between the (level, variant)s it encodes.
  struct TickFrame {
    const SourceSample* sample = nullptr;
    const FrameRoot* root = nullptr;
    std::uint64_t sequence = 0;
    std::uint32_t stream_id = 0;
  };
  Stream() = default;
  // Encodes one (level, variant) from this tick's geometry and sends it to its targets.
  void EncodeAndSend(const TickFrame& tick, std::size_t l, std::size_t v,
                     std::span<const glm::vec3> positions, std::span<const glm::vec3> normals,
                     bool any_keyframe);
  void NoteClamped(std::size_t clamped, std::size_t lod);  // the tick's
  // `root`: a root frame (the payload after the root transform).
  SharedBytes FrameMessage(protocol::FrameHeader header, std::span<const std::uint8_t> payload,
                           const FrameRoot* root) const;

  std::atomic<std::uint32_t> id_{0};
  StreamSettings settings_;
  LoadedRig loaded_;
  SkinWeights weights_;
  RigStageConfig stages_;
  std::vector<Lod> lods_;
  std::uint32_t offered_options_ = 0;
  std::unique_ptr<LiveSource> live_;
  std::unique_ptr<ReplaySource> replay_;
  std::uint64_t sequence_ = 0;
  mutable std::mutex subscribers_mu_;
  std::vector<Subscriber> subscribers_;
  std::vector<Target> targets_;  // Tick's scratch
  std::atomic<std::uint64_t> publisher_{0};
  mutable std::mutex recorder_mu_;  // the tick appends, control messages start and stop
  std::unique_ptr<SampleLogWriter> recorder_;
  // recorder_ != nullptr, readable without recorder_mu_ (which the tick holds while it writes
  // and syncs the log): Info() runs on network threads.
  std::atomic<bool> recording_{false};
  JointSample record_scratch_;
  JointSample local_scratch_;  // root frames: the sample without its root motion
  bool clamp_logged_ = false;  // the tick thread's
  StreamCounters counters_;
};

}  // namespace handcast
