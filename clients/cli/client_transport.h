// The command-line clients' side of the wire: one connection to handcast-server over
// WebSocket (ws://host:port, path /ws, subprotocol handcast.v1) or raw TCP (tcp://host:port),
// either in TLS (wss://, tls://) or plain, asynchronous on one io_context, whole protocol
// messages in and out. Beast and Asio are used here and in server/net/ only.
//
// TLS: 1.2 or later; the server's chain is checked against `ca_file` (--ca FILE, PEM) or, by
// default, the system's certificate store, and its name against the URL's host (a DNS name, or
// an IP address in the certificate's subjectAltName).
#pragma once

#include <boost/asio/io_context.hpp>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/status.h"
#include "protocol/cpp/message.h"

namespace handcast {

struct ClientUrl {
  bool websocket = true;
  bool tls = false;  // wss:// or tls://
  std::string host;
  std::string port;
  std::string ca_file;  // not from the URL: --ca FILE ("" : the system's certificate store)
};
StatusOr<ClientUrl> ParseClientUrl(const std::string& url);

// Microseconds since the Unix epoch, the protocol's clock (PROTOCOL.md §3).
std::uint64_t ClientNowMicros();
// One protocol message, encoded.
std::vector<std::uint8_t> EncodeClientMessage(const protocol::Message& message);
// The PONG that answers `ping` now (every client answers the server's PINGs: PROTOCOL.md
// section 6; a TCP client that never sends is otherwise taken for half-open).
std::vector<std::uint8_t> EncodePongFor(const protocol::Ping& ping);

class ClientTransport {
 public:
  using MessageFn = std::function<void(std::span<const std::uint8_t>)>;
  using CloseFn = std::function<void(const std::string& why)>;

  // Connects and (WebSocket) completes the upgrade, within `timeout`; a clear error otherwise
  // ("cannot connect to 127.0.0.1:8080: Connection refused").
  static StatusOr<std::shared_ptr<ClientTransport>> Connect(boost::asio::io_context& io,
                                                            const ClientUrl& url,
                                                            std::chrono::milliseconds timeout);
  // The same without blocking: `done` runs on `io`'s thread with the open transport or the
  // error, within `timeout` (a load tester opens thousands this way on one thread).
  using ConnectFn = std::function<void(StatusOr<std::shared_ptr<ClientTransport>>)>;
  static void AsyncConnect(boost::asio::io_context& io, const ClientUrl& url,
                           std::chrono::milliseconds timeout, ConnectFn done);
  virtual ~ClientTransport() = default;
  virtual void Start(MessageFn on_message, CloseFn on_close) = 0;
  virtual void Send(std::vector<std::uint8_t> message) = 0;  // queued, in order
  virtual void Close() = 0;
  // Stops reading (the socket stays open and unread: a stalled viewer, for load tests).
  virtual void StopReading() = 0;
  virtual std::size_t pending_writes() const = 0;
};

}  // namespace handcast
