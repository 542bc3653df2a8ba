// One client connection, WebSocket or raw TCP, as the rest of the server sees it. The network
// module knows bytes and messages, never geometry: the stream layer hands it immutable shared
// buffers (one per encoded frame, for every viewer) and receives whole inbound messages.
//
// Threading: every connection runs on its own strand. Send*() and Close() may be called from
// any thread; they post to the strand and return at once (never block, never write to a socket
// while holding a lock). The hooks run on the connection's strand and must not block.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "core/status.h"
#include "net/outbound_queue.h"

namespace handcast {

enum class Transport { kWebSocket, kTcp };

struct ConnectionStats {
  std::atomic<std::uint64_t> bytes_sent{0}, bytes_received{0}, messages_sent{0},
      messages_received{0};
  std::atomic<std::uint64_t> frames_dropped{0};
};

class Connection {
 public:
  virtual ~Connection() = default;
  std::uint64_t id() const { return id_; }
  const std::string& remote_address() const { return remote_address_; }
  Transport transport() const { return transport_; }
  const ConnectionStats& stats() const { return stats_; }

  // In order; a peer that lets `max_control` messages pile up is closed (slow consumer).
  virtual void SendControl(SharedBytes bytes) = 0;
  // Newest wins per stream (OutboundQueue).
  virtual void SendFrame(OutboundFrame frame) = 0;
  // Sends what is queued for control (e.g. an ERROR), then closes with `reason`.
  virtual void Close(std::string reason) = 0;
  // Closes the socket at once (pending writes dropped); the server's shutdown uses it.
  virtual void Terminate() = 0;
  // Flow control (OutboundQueue): at most `window` frames of each stream written and not yet
  // acknowledged; 0 (the default) is no window.
  // `sparse`: the client acknowledges only the frames asked for (OutboundQueue).
  virtual void SetFrameWindow(std::size_t /*window*/, bool /*sparse*/) {}
  // Another window for one stream (0: the connection's again), the keyframe lead and which
  // acks are asked for (OutboundQueue::SetStreamWindow); session/frame_window.h.
  virtual void SetStreamWindow(std::uint32_t /*stream_id*/, std::size_t /*window*/,
                               std::size_t /*lead*/, bool /*ack_every_frame*/) {}
  // FRAME_ACK: the frames of `stream_id` up to `sequence` are done with. NetHooks::ack_refused
  // runs (on the connection's strand) when no such frame was ever written to this connection.
  virtual void Acknowledge(std::uint32_t /*stream_id*/, std::uint64_t /*sequence*/) {}
  // A new subscription to `stream_id`: its window starts empty.
  virtual void ResetFrameWindow(std::uint32_t /*stream_id*/) {}
  // Unsubscribed: the stream's frames still queued are dropped.
  virtual void DropStream(std::uint32_t /*stream_id*/) {}

 protected:
  Connection(std::uint64_t id, std::string remote, Transport t)
      : id_(id), remote_address_(std::move(remote)), transport_(t) {}
  ConnectionStats stats_;

 private:
  std::uint64_t id_;
  std::string remote_address_;
  Transport transport_;
};

using ConnectionPtr = std::shared_ptr<Connection>;

struct HttpRequestInfo {
  std::string method;
  std::string target;  // path and query
  std::string remote_address;
};

struct HttpReply {
  int status = 404;
  std::string content_type = "text/plain; charset=utf-8";
  std::string body = "not found\n";
};

// What the network layer asks of the protocol and stream layers.
struct NetHooks {
  std::function<void(const ConnectionPtr&)> on_open;
  std::function<void(const ConnectionPtr&, std::span<const std::uint8_t>)> on_message;
  std::function<void(const ConnectionPtr&, std::string_view reason)> on_close;
  // Connection::Acknowledge of a frame never written to the connection (a hook, not a callback
  // per call: acknowledgements come by the ten thousand per second).
  std::function<void(const ConnectionPtr&, std::uint32_t stream_id, std::uint64_t sequence)>
      ack_refused;
  // Per-viewer fields of a frame, written at send time: `prefix` holds a copy of the first
  // prefix.size() bytes of the shared frame message; patch them (dropped count, send time) and
  // return how many bytes of the shared buffer the prefix replaces (0: send it unchanged).
  std::function<std::size_t(const OutboundItem&, std::uint64_t send_time_us,
                            std::span<std::uint8_t> prefix)>
      patch_frame;
  // TCP framing: the length of the first whole message in `bytes`, 0 while incomplete, an error
  // for bytes that can never be a message (bad magic, oversize length).
  std::function<StatusOr<std::size_t>(std::span<const std::uint8_t> bytes)> tcp_message_length;
  // An ERROR message for a Status, sent before the network layer closes a connection itself.
  std::function<SharedBytes(const Status&)> error_message;
  // Dynamic HTTP routes (/metrics, /healthz, /api/...); static files are served by the network
  // layer itself. Return status 404 to fall through to the static files.
  std::function<HttpReply(const HttpRequestInfo&)> http;
};

// Microseconds since the Unix epoch on the system clock: the clock of every timestamp in the
// protocol (PROTOCOL.md §3, §8), so that processes on one host compare them directly.
std::uint64_t NowMicros();

}  // namespace handcast
