// The one place that ties the network to the streams: it speaks the protocol to every
// connection (handshake, subscriptions, publishing, playback control, ping), owns the streams
// and ticks them on their own threads, and answers the HTTP routes (/healthz, /metrics,
// /api/streams). The network threads never run the frame pipeline; the tick threads never
// write to a socket (they hand shared buffers to the connections' queues).
#pragma once

#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "net/connection.h"
#include "protocol/cpp/clock_sync.h"
#include "protocol/cpp/message.h"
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
  // More /metrics text (the cluster role's NATS figures), appended to the hub's.
  std::function<std::string()> extra_metrics;
};

// The hooks every handcast listener shares (the single server, a compute node, an edge): FRAME
// per-viewer fields at send time, TCP message framing, ERROR for a connection the network layer
// closes itself.
NetHooks ProtocolFramingHooks();
SharedBytes EncodeShared(const protocol::Message& m);
// HELLO's version and token checks (PROTOCOL.md section 4); the ERROR to close with when refused.
std::optional<protocol::Error> CheckHello(const protocol::Hello& hello, const std::string& token,
                                          bool token_for_viewing);
std::uint64_t RandomSessionId();

class Hub {
 public:
  explicit Hub(HubOptions options);
  ~Hub();

  void AddStream(std::unique_ptr<Stream> stream);
  // Starts the tick threads (streams spread over them).
  void Start();
  void Stop();
  // Network hooks for NetServer::Start.
  NetHooks Hooks();

  std::size_t stream_count() const;
  // The streams, fixed after Start() (the hub owns them).
  std::vector<Stream*> streams() const;
  protocol::StreamList List() const;
  // The hub's clock for replays (seconds since it was made).
  double NowSeconds() const;
  // PLAYBACK_CONTROL from a client with (`allowed`) or without the controller role, or forwarded
  // by an edge node. Applies it, sends PLAYBACK_STATE to the stream's subscribers (and `also`)
  // and re-advertises the stream; the new state in `state` when given. An ERROR when refused.
  std::optional<protocol::Error> Control(const protocol::PlaybackControl& pc, bool allowed,
                                         const ConnectionPtr& also,
                                         protocol::PlaybackState* state = nullptr);
  std::string StreamsJson() const;
  std::string MetricsText() const;

 private:
  struct Client {
    bool welcomed = false;
    std::uint8_t roles = 0;
    std::uint32_t capabilities = 0;
    std::vector<std::uint32_t> subscriptions;
    std::vector<std::uint32_t> publishing;
    double tokens = 0.0;  // rate-limit bucket
    std::chrono::steady_clock::time_point
        last_rate_error{};  // one rate_limited ERROR a second at most
    std::uint64_t rate_dropped = 0;
    // The client's clock against ours, from the PONGs to our PINGs (PROTOCOL.md section 8): a
    // publisher's capture_us is converted with it.
    std::vector<protocol::ClockSample> clock;
    std::int64_t clock_offset_us = 0;  // client − server; 0 until measured
    std::chrono::steady_clock::time_point refill = std::chrono::steady_clock::now();
  };
  void OnOpen(const ConnectionPtr& c);
  void OnMessage(const ConnectionPtr& c, std::span<const std::uint8_t> bytes);
  void OnClose(const ConnectionPtr& c, std::string_view reason);
  void Send(const ConnectionPtr& c, const protocol::Message& m);
  void SendError(const ConnectionPtr& c, protocol::ErrorCode code, std::string text,
                 std::uint8_t related = 0, std::uint32_t stream_id = 0, bool closing = false);
  Stream* Find(std::uint32_t id, const std::string& name);
  void Broadcast(const protocol::Message& m);
  void HandlePublish(const ConnectionPtr& c, Client& client, const protocol::PublishSample& p,
                     std::unique_lock<std::mutex>& lock);
  void HandleRecord(const ConnectionPtr& c, const protocol::RecordControl& r, bool allowed);
  void TickLoop(int thread_index, int thread_count);
  // Housekeeping on tick thread 0: publishers gone too long, PLAYBACK_STATE once a second, a
  // PING to every client every 5 s (clock offsets; and a TCP peer that answers stays alive).
  void Housekeeping();
  void SendToSubscribers(std::uint32_t stream_id, const protocol::Message& m,
                         const ConnectionPtr& also = nullptr);

  HubOptions options_;
  std::vector<std::unique_ptr<Stream>> streams_;                      // fixed after Start()
  std::map<const Stream*, std::unique_ptr<SampleDecoder>> decoders_;  // fixed after Start()
  mutable std::mutex clients_mu_;
  std::map<std::uint64_t, Client> clients_;
  std::map<std::uint64_t, std::weak_ptr<Connection>> connections_;
  std::vector<std::thread> tick_threads_;
  std::atomic<bool> running_{false};
  std::map<Stream*, std::chrono::steady_clock::time_point>
      publisher_gone_since_;  // under clients_mu_
  std::atomic<std::uint32_t> next_stream_id_{1};
  std::chrono::steady_clock::time_point next_playback_report_ = std::chrono::steady_clock::now();
  std::chrono::steady_clock::time_point next_ping_ = std::chrono::steady_clock::now();
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  // Counters for /metrics.
  std::atomic<std::uint64_t> errors_by_code_[16] = {};
  std::atomic<std::uint64_t> connections_total_{0}, samples_received_{0}, samples_clamped_{0},
      samples_without_hand_{0}, samples_rate_limited_{0};
  std::atomic<std::uint64_t> streams_expired_{0};
};

}  // namespace handcast
