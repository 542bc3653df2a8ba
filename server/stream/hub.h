// The single server: owns the streams and ticks them on their own threads, and is the backend of
// the protocol session (session/session.h) that speaks to every connection: subscribing,
// publishing, playback control and recording act on the streams here. The network threads never
// run the frame pipeline; the tick threads never write to a socket (they hand shared buffers to
// the connections' queues).
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "session/session.h"
#include "stream/stream.h"

namespace handcast {

struct HubOptions {
  std::string token;  // empty: no token needed
  bool token_for_viewing = false;
  int tick_threads = 0;                    // 0: one per core
  double max_samples_per_second = 1000.0;  // per publisher connection (rate limit)
  bool clamp_to_limits = true;  // angles outside a rig's limits: clamped (counted) or refused
  // RECORD_CONTROL writes here only (empty: recording on request is off).
  std::string recordings_dir;
  // A live stream whose publisher left holds its last pose (publisher_gone) this long, then is
  // removed (STREAM_REMOVED) and offered again under a new id, waiting. 0: held until it returns.
  double publisher_timeout_s = 60.0;
  // More /metrics families (the compute role's NATS figures), after the hub's.
  std::function<void(MetricsWriter&)> extra_metrics;
};

class Hub final : public SessionBackend {
 public:
  explicit Hub(HubOptions options);
  ~Hub() override;

  void AddStream(std::unique_ptr<Stream> stream);
  // Starts the tick threads (streams spread over them).
  void Start();
  void Stop();
  // Network hooks for NetServer::Start.
  NetHooks Hooks() { return session_.Hooks(); }
  Session& session() { return session_; }

  std::size_t stream_count() const;
  // The streams, fixed after Start() (the hub owns them).
  std::vector<Stream*> streams() const;
  protocol::StreamList List() const override;
  // The hub's clock for replays (seconds since it was made).
  double NowSeconds() const;
  // PLAYBACK_CONTROL from a client with (`allowed`) or without the controller role, or forwarded
  // by an edge node. Applies it, sends PLAYBACK_STATE to the stream's subscribers (and `also`)
  // and re-advertises the stream; the new state in `state` when given. An ERROR when refused.
  Refusal Control(const protocol::PlaybackControl& pc, bool allowed, const ConnectionPtr& also,
                  protocol::PlaybackState* state = nullptr);

  // SessionBackend.
  std::uint32_t Capabilities() const override;
  Subscribed Subscribe(const ConnectionPtr& c, const ClientView& client,
                       const protocol::Subscribe& s) override;
  void Unsubscribe(const ConnectionPtr& c, std::uint32_t stream_id) override;
  Refusal RequestKeyframe(const ConnectionPtr& c, const protocol::KeyframeRequest& r) override;
  Refusal Control(const ConnectionPtr& c, const ClientView& client,
                  const protocol::PlaybackControl& pc) override;
  Refusal Record(const ConnectionPtr& c, const ClientView& client,
                 const protocol::RecordControl& r) override;
  Refusal Publish(const ConnectionPtr& c, const ClientView& client,
                  const protocol::PublishSample& p) override;
  void Closed(const ConnectionPtr& c, std::span<const std::uint32_t> subscriptions,
              std::string_view reason) override;
  std::string StreamsJson() const override;
  void WriteMetrics(MetricsWriter& out) const override;

 private:
  // A connection that publishes (or tried to): its rate-limit bucket and the streams it holds.
  struct Publisher {
    std::vector<std::uint32_t> publishing;
    double tokens = 0.0;
    std::chrono::steady_clock::time_point refill{};
    std::chrono::steady_clock::time_point last_rate_error{};  // one rate_limited a second
    std::uint64_t rate_dropped = 0;
    // STATUS warnings (PROTOCOL.md section 5, STATUS): what went wrong since the last one, sent
    // at most once a second to a publisher with capability status.
    struct Warnings {
      std::uint64_t samples_clamped = 0, angles_clamped = 0, samples_refused = 0,
                    samples_dropped = 0;
      std::string last_refusal;
      std::uint64_t vertices_clamped_seen = 0, frames_clamped_seen = 0;  // the stream's, as told
      bool any() const { return samples_clamped + samples_refused + samples_dropped > 0; }
    };
    std::map<std::uint32_t, Warnings> warnings;  // by stream id
    std::chrono::steady_clock::time_point last_status{};
  };
  // Adds to the publisher's warnings and sends a STATUS when one is due (the caller holds no
  // lock).
  void WarnPublisher(const ConnectionPtr& c, const ClientView& client, Stream* s,
                     std::uint64_t clamped_angles, const std::string& refusal, bool dropped);
  Stream* Find(std::uint32_t id, const std::string& name) const;
  void TickLoop(int thread_index, int thread_count);
  // Housekeeping on tick thread 0: publishers gone too long, PLAYBACK_STATE once a second, the
  // session's PINGs.
  void Housekeeping();

  HubOptions options_;
  Session session_;
  std::vector<std::unique_ptr<Stream>> streams_;                      // fixed after Start()
  std::map<const Stream*, std::unique_ptr<SampleDecoder>> decoders_;  // fixed after Start()
  std::mutex publishers_mu_;
  std::map<std::uint64_t, Publisher> publishers_;  // by connection
  std::map<Stream*, std::chrono::steady_clock::time_point> publisher_gone_since_;
  std::vector<std::thread> tick_threads_;
  std::atomic<bool> running_{false};
  std::atomic<std::uint32_t> next_stream_id_{1};
  std::chrono::steady_clock::time_point next_playback_report_ = std::chrono::steady_clock::now();
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  // Counters for /metrics.
  std::atomic<std::uint64_t> samples_received_{0}, samples_clamped_{0}, samples_refused_{0},
      samples_without_hand_{0}, samples_rate_limited_{0}, streams_expired_{0};
};

}  // namespace handcast
