// The listening side: one port for HTTP and WebSocket (Boost.Beast), one for raw TCP (the same
// protocol messages, length-delimited by the protocol's header). Beast and Asio are used here
// and in the clients' transport, nowhere else.
//
// With `tls` set both ports speak TLS only (https/wss and tls://): a peer whose first bytes are
// not a TLS handshake is told so in plain text (an HTTP 400 on the HTTP port, a protocol ERROR
// on the TCP port) and closed; a handshake not done within `handshake_timeout` is closed.
//
// Defences: binds 127.0.0.1 unless told otherwise; a limit on connections per address; HTTP
// header size and time limits (slowloris); WebSocket upgrade only with the subprotocol
// "handcast.v1" and, for browsers, an allowed Origin; inbound message size limits; ping/idle
// timeouts for half-open peers; a write that makes no progress for `stall_timeout` closes the
// connection (a viewer that stopped reading); static files never leave their folder.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "net/connection.h"
#include "net/tls_context.h"

namespace handcast {

struct NetOptions {
  std::string bind_address = "127.0.0.1";
  std::uint16_t http_port = 8080;  // 0: any free port (see NetServer::http_port())
  std::uint16_t tcp_port = 8081;   // 0: any free port
  bool enable_tcp = true;
  TlsFiles tls;             // set: both ports in TLS (≥ 1.2); empty: plain text
  std::string static_root;  // files served at / ("" : a placeholder page)
  std::vector<std::string>
      allowed_origins;  // besides this server's own (http://localhost:P, 127.0.0.1:P)
  std::size_t max_connections_per_address = 1024;
  std::size_t max_connections = 8192;
  std::size_t max_inbound_message_bytes = 256 * 1024;
  std::size_t max_control_queue = 64;
  std::size_t max_frames_per_stream = 2;
  // TCP_NOTSENT_LOWAT on every connection: the kernel keeps at most this many bytes written but
  // not yet sent, so a backlog stays in the queue above (newest wins) instead of hiding in the
  // socket buffer (0: the kernel's default, unlimited).
  std::size_t notsent_lowat_bytes = 16384;
  std::chrono::milliseconds http_timeout{10000};      // whole request, headers included
  std::chrono::milliseconds handshake_timeout{5000};  // TLS handshake; WebSocket upgrade
  std::chrono::milliseconds idle_timeout{15000};      // nothing read: closed (the session PINGs)
  std::chrono::milliseconds stall_timeout{5000};      // one write making no progress
  int io_threads = 1;
};

class NetServer {
 public:
  static StatusOr<std::unique_ptr<NetServer>> Start(const NetOptions& options, NetHooks hooks);
  ~NetServer();

  std::uint16_t http_port() const;
  std::uint16_t tcp_port() const;
  std::size_t connection_count() const;
  bool tls() const;
  // Reads the TLS certificate and key again (SIGHUP): connections accepted from now on use the
  // new ones, open connections keep theirs. On an error the old ones stay in use.
  Status ReloadTls();
  // Stops accepting, closes every connection (WebSocket close frames), joins the threads.
  void Stop();

  struct Impl;

 private:
  explicit NetServer(std::shared_ptr<Impl> impl);
  std::shared_ptr<Impl> impl_;
};

// 127.0.0.0/8 or ::1 (an IP address, as `bind_address` takes).
bool IsLoopbackAddress(const std::string& address);

// Resolves `target` (a URL path) inside `root`; empty when it would leave it, names a
// non-regular file, or is malformed. "/" maps to index.html.
std::string ResolveStaticPath(const std::string& root, const std::string& target);

}  // namespace handcast
