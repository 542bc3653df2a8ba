// The protocol session every handcast listener serves (PROTOCOL.md sections 4-8): the client
// table, HELLO/WELCOME and the token, PING/PONG and each client's clock, ERROR (counted by
// code), control messages to one stream's subscribers or to everyone, and the HTTP routes
// (/healthz, /api/streams, /metrics). What differs between the single server and an edge node
// — where streams come from, what subscribing, playback control and publishing do — is the
// SessionBackend's, which owns its Session and is called without the session's lock held.
//
// Threading: the network hooks run on each connection's strand (one message at a time per
// connection, open and close included); every other member may be called from any thread.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "core/metrics.h"
#include "net/connection.h"
#include "protocol/cpp/clock_sync.h"
#include "protocol/cpp/message.h"
#include "session/frame_window.h"
#include "session/lod_controller.h"

namespace handcast {

// One encoded message as a shared buffer (the form the connections' queues take).
SharedBytes EncodeShared(const protocol::Message& m);
// The hooks every listener shares: per-viewer FRAME fields at send time, TCP framing, the ERROR
// for a connection the network layer closes itself.
NetHooks ProtocolFramingHooks();
// HELLO's version and token checks (PROTOCOL.md section 4): the ERROR to close with, if refused.
std::optional<protocol::Error> CheckHello(const protocol::Hello& hello, const std::string& token,
                                          bool token_for_viewing);

// The text of the refusal of a SUBSCRIBE to a stream with root frames (PROTOCOL.md section 5) from
// a client without capability root_frames: it would show the hand at its root's bind place.
std::string RootFramesRefusal(const std::string& stream_name);

// The text of the refusal of SUBSCRIBE.options (PROTOCOL.md section 5, variants), or "" when the
// stream offers every option asked for: a bit this server does not know, or one the stream does
// not offer (`offered`, its record's options; `why_not` says why the stream lacks it).
std::string OptionsRefusal(std::uint32_t options, std::uint32_t offered,
                           const std::string& stream_name, const std::string& why_not);

// An ERROR to answer a request with (the session sends and counts it).
using Refusal = std::optional<protocol::Error>;
Refusal Refuse(protocol::ErrorCode code, std::string text, protocol::MessageType related,
               std::uint32_t stream_id = 0);

// What the backend learns of the client that sent a request.
struct ClientView {
  std::uint64_t id = 0;
  std::uint8_t roles = 0;
  std::uint32_t capabilities = 0;
  std::int64_t clock_offset_us = 0;  // client − server, from the PONGs; 0 until measured
  bool controller() const { return (roles & protocol::kRoleController) != 0; }
  bool publisher() const { return (roles & protocol::kRolePublisher) != 0; }
};

class SessionBackend {
 public:
  virtual ~SessionBackend() = default;
  // WELCOME's capabilities beyond the session's own (delta frames, stretch, normals).
  virtual std::uint32_t Capabilities() const = 0;
  virtual protocol::StreamList List() const = 0;
  // SUBSCRIBE: the stream's id once subscribed (the session then sends the stream's control
  // messages to the client too), or why not.
  struct Subscribed {
    std::uint32_t stream_id = 0;
    Refusal refusal;
  };
  virtual Subscribed Subscribe(const ConnectionPtr& c, const ClientView& client,
                               const protocol::Subscribe& s) = 0;
  virtual void Unsubscribe(const ConnectionPtr& c, std::uint32_t stream_id) = 0;
  virtual Refusal RequestKeyframe(const ConnectionPtr& c, const protocol::KeyframeRequest& r) = 0;
  virtual Refusal Control(const ConnectionPtr& c, const ClientView& client,
                          const protocol::PlaybackControl& pc) = 0;
  virtual Refusal Record(const ConnectionPtr& c, const ClientView& client,
                         const protocol::RecordControl& r) = 0;
  virtual Refusal Publish(const ConnectionPtr& c, const ClientView& client,
                          const protocol::PublishSample& p) = 0;
  // The connection is gone; `subscriptions` are the streams it was subscribed to.
  virtual void Closed(const ConnectionPtr& c, std::span<const std::uint32_t> subscriptions,
                      std::string_view reason) = 0;
  // HTTP: /healthz answers 503 with the reason while this says one; /api/streams's "streams"
  // entries (StreamRecordJson plus the backend's own fields) and any top-level fields.
  virtual std::optional<std::string> Unhealthy() const { return std::nullopt; }
  virtual std::string StreamsJson() const = 0;
  // The backend's own /metrics families, after the session's.
  virtual void WriteMetrics(MetricsWriter& out) const = 0;
};

struct SessionOptions {
  std::string token;  // empty: no token needed
  bool token_for_viewing = false;
  std::chrono::seconds ping_interval{5};
  // Flow control for clients that acknowledge frames (PROTOCOL.md section 7): FRAMEs of a
  // subscription written and not yet acknowledged, at most.
  std::size_t frame_window = 2;
  double max_acks_per_second = 1000.0;  // per connection; beyond: dropped, rate_limited
};

class Session {
 public:
  Session(SessionBackend& backend, SessionOptions options);
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  // Hooks for NetServer::Start (the framing hooks, the client table, the HTTP routes).
  NetHooks Hooks();

  void Send(const ConnectionPtr& c, const protocol::Message& m);
  // Sends (and counts) an ERROR; `closing` closes the connection after it.
  void SendError(const ConnectionPtr& c, const protocol::Error& e);
  void SendError(const ConnectionPtr& c, protocol::ErrorCode code, std::string text,
                 std::uint8_t related = 0, std::uint32_t stream_id = 0, bool closing = false);
  // To every welcomed client.
  void Broadcast(const protocol::Message& m);
  void Broadcast(const SharedBytes& bytes);
  // To the clients subscribed to `stream_id`, and to `also` if it is not one of them.
  void SendToSubscribers(std::uint32_t stream_id, const protocol::Message& m,
                         const ConnectionPtr& also = nullptr);
  void SendToSubscribers(std::uint32_t stream_id, const SharedBytes& bytes,
                         const ConnectionPtr& also = nullptr);
  // Whether client `connection_id` is subscribed to `stream_id`.
  bool IsSubscribed(std::uint64_t connection_id, std::uint32_t stream_id) const;
  // A stream that went away (removed, or re-offered under a new id): no client is subscribed to
  // `stream_id` any more.
  void ForgetStream(std::uint32_t stream_id);
  // The periodic work: a PING to every welcomed client every `ping_interval` (their PONGs give
  // the clock offsets; a TCP client that only reads answers, so it is not taken for half-open).
  // The backend calls it from its own loop, at least once a second.
  void Housekeeping();

  std::size_t client_count() const;
  std::uint64_t errors_sent(protocol::ErrorCode code) const;
  std::string MetricsText() const;

 private:
  // A subscription whose level the server chooses (SUBSCRIBE auto_lod).
  struct AutoLod {
    protocol::Subscribe request;  // as the backend is asked for it (a fixed level)
    LodController controller;
  };
  struct Client {
    bool welcomed = false;
    ClientView view;
    std::vector<std::uint32_t> subscriptions;
    std::vector<protocol::ClockSample> clock;            // the last PONGs' measurements
    std::map<std::uint32_t, AutoLod> auto_lod;           // by stream id
    std::map<std::uint32_t, FrameWindowPolicy> windows;  // flow-controlled subscriptions
    // FRAME_ACK rate limit: a token bucket; a flood is dropped and told once a second.
    double ack_tokens = 0.0;
    std::chrono::steady_clock::time_point ack_refill{}, last_ack_error{};
    std::uint64_t acks_dropped = 0;
  };
  void OnOpen(const ConnectionPtr& c);
  void OnMessage(const ConnectionPtr& c, std::span<const std::uint8_t> bytes);
  void OnClose(const ConnectionPtr& c, std::string_view reason);
  void OnHello(const ConnectionPtr& c, const protocol::Hello& hello);
  void OnSubscribe(const ConnectionPtr& c, const ClientView& client, const protocol::Subscribe& s);
  void OnFrameAck(const ConnectionPtr& c, const protocol::FrameAck& ack);
  HttpReply OnHttp(const HttpRequestInfo& r) const;
  // The clients' live connections, chosen under the lock and returned to send to outside it.
  template <typename Pick>
  std::vector<ConnectionPtr> Select(Pick pick) const;

  SessionBackend& backend_;
  SessionOptions options_;
  mutable std::mutex mu_;
  std::unordered_map<std::uint64_t, Client> clients_;  // by connection id
  std::map<std::uint64_t, std::weak_ptr<Connection>> connections_;
  std::chrono::steady_clock::time_point next_ping_ = std::chrono::steady_clock::now();
  std::atomic<std::uint64_t> connections_total_{0}, frame_acks_{0}, lod_changes_up_{0},
      lod_changes_down_{0}, windows_narrowed_{0}, windows_widened_{0}, sparse_on_{0},
      sparse_off_{0};
  static constexpr std::size_t kErrorCodes = static_cast<std::size_t>(protocol::kLastErrorCode) + 1;
  std::array<std::atomic<std::uint64_t>, kErrorCodes> errors_by_code_{};
};

}  // namespace handcast
