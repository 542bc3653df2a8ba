#include "net/net_server.h"

#include <netinet/in.h>
#include <netinet/tcp.h>
#include <spdlog/spdlog.h>

#include <array>
#include <boost/asio.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <deque>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <type_traits>
#include <unordered_map>

#include "net/tls_stream.h"

namespace handcast {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace asio = boost::asio;
using tcp = asio::ip::tcp;

std::uint64_t NowMicros() {
  return static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::microseconds>(
                                        std::chrono::system_clock::now().time_since_epoch())
                                        .count());
}

namespace {

constexpr const char* kSubprotocol = "handcast.v1";
constexpr std::size_t kMaxPrefix = 64;

// The one place that decides which errors are normal (peer closed, cancelled on shutdown) and
// which are worth a log line (after the Beast examples' fail()).
bool IsNormalClose(const beast::error_code& ec) {
  return ec == asio::error::operation_aborted || ec == websocket::error::closed ||
         ec == asio::error::eof || ec == asio::error::connection_reset ||
         ec == asio::error::broken_pipe || ec == beast::error::timeout ||
         ec == http::error::end_of_stream || ec == asio::ssl::error::stream_truncated;
}

void Fail(const beast::error_code& ec, const char* what, std::uint64_t id) {
  if (IsNormalClose(ec)) return;
  spdlog::debug("connection {}: {}: {}", id, what, ec.message());
}

std::string MimeType(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js" || ext == ".mjs") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json") return "application/json";
  if (ext == ".wasm") return "application/wasm";
  if (ext == ".png") return "image/png";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".glb") return "model/gltf-binary";
  return "application/octet-stream";
}

constexpr const char* kPlaceholderPage =
    "<!doctype html><meta charset=utf-8><title>handcast</title>"
    "<h1>handcast</h1><p>The server is running. The web viewer is not installed on this server "
    "(it is built into clients/web/dist by the project's build); the WebSocket endpoint is "
    "<code>/ws</code> with subprotocol <code>handcast.v1</code>, and <a "
    "href=/api/streams>/api/streams</a>, "
    "<a href=/metrics>/metrics</a>, <a href=/healthz>/healthz</a> answer here.</p>";

}  // namespace

bool IsLoopbackAddress(const std::string& address) {
  beast::error_code ec;
  const auto a = asio::ip::make_address(address, ec);
  return !ec && a.is_loopback();
}

std::string ResolveStaticPath(const std::string& root, const std::string& target) {
  if (root.empty() || target.empty() || target[0] != '/') return "";
  std::string path = target.substr(0, target.find_first_of("?#"));
  if (path.find('\0') != std::string::npos || path.find('\\') != std::string::npos) return "";
  // Percent-encoded dots or slashes could hide a traversal: refuse them outright.
  for (std::size_t i = 0; i + 2 < path.size(); ++i)
    if (path[i] == '%') return "";
  std::filesystem::path rel;
  for (const auto& part : std::filesystem::path(path).relative_path()) {
    if (part == ".." || part == ".") return "";
    rel /= part;
  }
  if (path.back() == '/' || rel.empty()) rel /= "index.html";
  std::error_code ec;
  const auto base = std::filesystem::weakly_canonical(root, ec);
  if (ec) return "";
  const auto full = std::filesystem::weakly_canonical(base / rel, ec);
  if (ec) return "";
  const auto inside = full.lexically_relative(base);
  if (inside.empty() || *inside.begin() == "..") return "";  // a symlink out of the folder
  if (!std::filesystem::is_regular_file(full, ec)) return "";
  return full.string();
}

struct NetServer::Impl {
  NetOptions options;
  NetHooks hooks;
  asio::io_context ioc;
  std::optional<tcp::acceptor> http_acceptor, tcp_acceptor;
  std::vector<std::thread> threads;
  std::atomic<std::uint64_t> next_id{1};
  std::atomic<bool> stopping{false};
  mutable std::mutex mu;
  std::unordered_map<std::string, std::size_t> per_address;
  std::unordered_map<std::uint64_t, std::weak_ptr<Connection>> connections;
  // Plain HTTP sessions (not Connections): how Stop() cancels each one.
  std::unordered_map<std::uint64_t, std::function<void()>> http_cancels;
  std::size_t open_sockets = 0;
  // TLS: the context new connections are accepted with (null: plain text). Swapped by
  // ReloadTls(); each connection holds its own reference.
  std::shared_ptr<asio::ssl::context> tls;

  bool Admit(const std::string& address) {
    std::lock_guard lock(mu);
    if (open_sockets >= options.max_connections) return false;
    std::size_t& n = per_address[address];
    if (n >= options.max_connections_per_address) return false;
    ++n;
    ++open_sockets;
    return true;
  }
  void Release(const std::string& address) {
    std::lock_guard lock(mu);
    auto it = per_address.find(address);
    if (it != per_address.end() && --it->second == 0) per_address.erase(it);
    --open_sockets;
  }
  void Register(const ConnectionPtr& c) {
    std::lock_guard lock(mu);
    connections[c->id()] = c;
  }
  std::shared_ptr<asio::ssl::context> CurrentTls() const {
    std::lock_guard lock(mu);
    return tls;
  }
  void Unregister(std::uint64_t id) {
    std::lock_guard lock(mu);
    connections.erase(id);
  }
  void RegisterHttp(std::uint64_t id, std::function<void()> cancel) {
    std::lock_guard lock(mu);
    http_cancels[id] = std::move(cancel);
  }
  void UnregisterHttp(std::uint64_t id) {
    std::lock_guard lock(mu);
    http_cancels.erase(id);
  }
};

namespace {

// Sessions share ownership of the io_context's owner: a connection the stream layer still holds
// after Stop() destroys its socket against a live io_context.
using ImplPtr = std::shared_ptr<NetServer::Impl>;

// Releases an admitted socket's slot in the per-address count exactly once.
struct AdmissionTicket {
  ImplPtr impl;
  std::string address;
  AdmissionTicket(ImplPtr i, std::string a) : impl(i), address(std::move(a)) {}
  AdmissionTicket(const AdmissionTicket&) = delete;
  AdmissionTicket& operator=(const AdmissionTicket&) = delete;
  ~AdmissionTicket() {
    if (impl) impl->Release(address);
  }
};

// The write loop, queue and watchdog shared by both transports. Derived supplies
// StartWrite(buffers) and Shutdown().
template <class Derived>
class QueuedSession : public Connection, public std::enable_shared_from_this<Derived> {
 public:
  void SendControl(SharedBytes bytes) override {
    asio::post(strand_, [self = this->shared_from_this(), b = std::move(bytes)]() mutable {
      if (self->closed_) return;
      if (self->queue_.PushControl(std::move(b)) == OutboundQueue::PushResult::kOverflow) {
        self->Abort("slow consumer: control queue full");
        return;
      }
      self->MaybeWrite();
    });
  }

  void SendFrame(OutboundFrame frame) override {
    asio::post(strand_, [self = this->shared_from_this(), f = std::move(frame)]() mutable {
      if (self->closed_ || self->closing_) return;
      if (self->queue_.PushFrame(std::move(f)) == OutboundQueue::PushResult::kReplacedOldest)
        self->stats_.frames_dropped.fetch_add(1, std::memory_order_relaxed);
      self->MaybeWrite();
    });
  }

  void Close(std::string reason) override {
    asio::post(strand_, [self = this->shared_from_this(), r = std::move(reason)]() mutable {
      if (self->closed_ || self->closing_) return;
      self->closing_ = true;
      self->close_reason_ = std::move(r);
      if (!self->writing_) self->derived().Shutdown();
    });
  }

  void SetFrameWindow(std::size_t window, bool sparse) override {
    asio::post(strand_, [self = this->shared_from_this(), window, sparse] {
      self->queue_.SetFrameWindow(window, sparse);
      self->MaybeWrite();
    });
  }

  void SetStreamWindow(std::uint32_t stream_id, std::size_t window, std::size_t lead,
                       bool ack_every_frame) override {
    asio::post(strand_,
               [self = this->shared_from_this(), stream_id, window, lead, ack_every_frame] {
                 self->queue_.SetStreamWindow(stream_id, window, lead, ack_every_frame);
                 self->MaybeWrite();
               });
  }

  void Acknowledge(std::uint32_t stream_id, std::uint64_t sequence) override {
    // Dispatched: the session calls this from the connection's own read handler (on its strand)
    // for every FRAME_ACK, where it can run at once instead of going round the scheduler.
    asio::dispatch(strand_, [self = this->shared_from_this(), stream_id, sequence] {
      if (self->closed_) return;
      if (!self->queue_.Acknowledge(stream_id, sequence)) {
        if (self->impl_->hooks.ack_refused)
          self->impl_->hooks.ack_refused(self, stream_id, sequence);
        return;
      }
      self->MaybeWrite();  // the window may have room again
    });
  }

  void ResetFrameWindow(std::uint32_t stream_id) override {
    asio::post(strand_, [self = this->shared_from_this(), stream_id] {
      self->queue_.ResetFrameWindow(stream_id);
      self->MaybeWrite();
    });
  }

  void DropStream(std::uint32_t stream_id) override {
    asio::post(strand_, [self = this->shared_from_this(), stream_id] {
      self->queue_.DropStream(stream_id);
      self->MaybeWrite();
    });
  }

  // Closes the socket now, whatever is pending (its operations end with errors): Stop() uses it
  // on connections whose peers did not finish the close in time.
  void Terminate() override {
    asio::post(strand_, [self = this->shared_from_this()] {
      if (self->close_reason_.empty()) self->close_reason_ = "server shutting down";
      self->derived().CloseSocket();
      self->Finished("closed");
    });
  }

 protected:
  QueuedSession(ImplPtr impl, asio::strand<asio::io_context::executor_type> strand,
                std::uint64_t id, std::unique_ptr<AdmissionTicket> ticket, Transport t)
      : Connection(id, ticket->address, t),
        impl_(impl),
        strand_(std::move(strand)),
        ticket_(std::move(ticket)),
        queue_(impl->options.max_control_queue, impl->options.max_frames_per_stream),
        watchdog_(strand_) {}

  Derived& derived() { return static_cast<Derived&>(*this); }

  void Opened() {
    opened_ = true;
    impl_->Register(this->shared_from_this());
    if (impl_->hooks.on_open) impl_->hooks.on_open(this->shared_from_this());
    ArmWatchdog();
  }

  void Received(std::span<const std::uint8_t> bytes) {
    last_read_ = std::chrono::steady_clock::now();
    stats_.bytes_received.fetch_add(bytes.size(), std::memory_order_relaxed);
    stats_.messages_received.fetch_add(1, std::memory_order_relaxed);
    if (impl_->hooks.on_message) impl_->hooks.on_message(this->shared_from_this(), bytes);
  }

  // Ends the connection now (after telling the peer why, if it can still hear).
  void Abort(const std::string& reason) {
    if (closed_) return;
    if (impl_->hooks.error_message && !closing_) {
      closing_ = true;
      close_reason_ = reason;
      // One last control message (the ERROR) may still go out before the close.
      queue_ =
          OutboundQueue(impl_->options.max_control_queue, impl_->options.max_frames_per_stream);
      if (auto bytes = impl_->hooks.error_message(Unsupported(reason))) queue_.PushControl(bytes);
      if (!writing_) MaybeWrite();
      return;
    }
    close_reason_ = reason;
    derived().Shutdown();
  }

  void Finished(const std::string& why) {
    if (closed_) return;
    closed_ = true;
    watchdog_.cancel();
    if (opened_) {
      impl_->Unregister(id());
      if (impl_->hooks.on_close)
        impl_->hooks.on_close(this->shared_from_this(),
                              close_reason_.empty() ? why : close_reason_);
    }
  }

  void MaybeWrite() {
    if (writing_ || closed_) return;
    std::optional<OutboundItem> item = queue_.Pop();
    if (!item) {
      if (closing_) derived().Shutdown();
      return;
    }
    current_ = std::move(*item);
    std::size_t replaced = 0;
    if (current_.is_frame && impl_->hooks.patch_frame) {
      const std::size_t n = std::min(kMaxPrefix, current_.bytes->size());
      std::copy_n(current_.bytes->begin(), n, prefix_.begin());
      replaced = impl_->hooks.patch_frame(current_, NowMicros(),
                                          std::span<std::uint8_t>(prefix_.data(), n));
    }
    const std::array<asio::const_buffer, 2> buffers = {
        asio::buffer(prefix_.data(), replaced),
        asio::buffer(current_.bytes->data() + replaced, current_.bytes->size() - replaced)};
    writing_ = true;
    write_started_ = std::chrono::steady_clock::now();
    derived().StartWrite(buffers);
  }

  void Wrote(const beast::error_code& ec, std::size_t bytes) {
    writing_ = false;
    if (ec) {
      Fail(ec, "write", id());
      derived().Shutdown();
      return;
    }
    stats_.bytes_sent.fetch_add(bytes, std::memory_order_relaxed);
    stats_.messages_sent.fetch_add(1, std::memory_order_relaxed);
    current_ = {};
    MaybeWrite();
  }

  void ArmWatchdog() {
    watchdog_.expires_after(std::chrono::milliseconds(250));
    watchdog_.async_wait([self = this->shared_from_this()](const beast::error_code& ec) {
      if (ec || self->closed_) return;
      const auto now = std::chrono::steady_clock::now();
      if (self->writing_ && now - self->write_started_ > self->impl_->options.stall_timeout) {
        self->close_reason_ = "stalled: a write made no progress for " +
                              std::to_string(self->impl_->options.stall_timeout.count()) + " ms";
        self->derived().Shutdown();
        return;
      }
      if (self->opened_ && now - self->last_read_ > self->impl_->options.idle_timeout) {
        self->close_reason_ = "idle: nothing received for " +
                              std::to_string(self->impl_->options.idle_timeout.count()) + " ms";
        self->derived().Shutdown();
        return;
      }
      self->ArmWatchdog();
    });
  }

  ImplPtr impl_;
  asio::strand<asio::io_context::executor_type> strand_;
  std::unique_ptr<AdmissionTicket> ticket_;
  OutboundQueue queue_;
  OutboundItem current_;
  std::array<std::uint8_t, kMaxPrefix> prefix_{};
  asio::steady_timer watchdog_;
  std::chrono::steady_clock::time_point write_started_,
      last_read_ = std::chrono::steady_clock::now();
  bool writing_ = false, closing_ = false, closed_ = false, opened_ = false;
  std::string close_reason_;
};

// The two kinds of byte stream under every session: plain TCP, or TLS over it (OpenSSL on the
// socket, net/tls_stream.h). Both are Beast tcp_streams at the bottom (the handshake timeouts
// are theirs).
using PlainStream = beast::tcp_stream;
using TlsStream = TlsSocketStream;
template <class Stream>
constexpr bool kIsTls = std::is_same_v<Stream, TlsStream>;

template <class Stream>
tcp::socket& SocketOf(Stream& stream) {
  return beast::get_lowest_layer(stream).socket();
}

// The server's side of a TLS handshake on a fresh connection, within `timeout`: the first bytes
// must be a TLS ClientHello. `plain` runs when they are not (the caller tells the peer in plain
// text, then closes), `done` with the handshake's result. The caller's handlers hold the
// session, which owns `stream` and `buffer`.
template <class Plain, class Done>
void AsyncTlsAccept(TlsStream& stream, beast::flat_buffer& buffer,
                    std::chrono::milliseconds timeout, Plain plain, Done done) {
  beast::get_lowest_layer(stream).expires_after(timeout);
  beast::async_detect_ssl(beast::get_lowest_layer(stream), buffer,
                          [&stream, &buffer, plain = std::move(plain), done = std::move(done)](
                              beast::error_code ec, bool is_tls) mutable {
                            if (ec) return done(ec);
                            if (!is_tls) return plain();
                            stream.async_handshake(
                                buffer.data(), [&stream, &buffer, done = std::move(done)](
                                                   beast::error_code e, std::size_t used) mutable {
                                  if (!e) {
                                    buffer.consume(used);
                                    beast::get_lowest_layer(stream).expires_never();
                                  }
                                  done(e);
                                });
                          });
}

constexpr const char* kTlsOnlyHttp =
    "this port speaks TLS only: use https:// (wss:// for the WebSocket)\n";
constexpr const char* kTlsOnlyTcp = "this port speaks TLS only: connect with tls://host:port";

template <class Stream>
class WsSession : public QueuedSession<WsSession<Stream>> {
  using Base = QueuedSession<WsSession<Stream>>;

 public:
  using Base::shared_from_this;

  WsSession(ImplPtr impl, Stream stream, std::uint64_t id, std::unique_ptr<AdmissionTicket> ticket,
            std::shared_ptr<asio::ssl::context> tls)
      : Base(impl, asio::make_strand(impl->ioc), id, std::move(ticket), Transport::kWebSocket),
        tls_(std::move(tls)),
        ws_(std::move(stream)) {}

  void Run(http::request<http::string_body> req) {
    // The socket came from the HTTP session on the io_context; move it onto our strand.
    asio::dispatch(this->strand_, [self = shared_from_this(), r = std::move(req)]() mutable {
      self->Accept(std::move(r));
    });
  }

  void StartWrite(const std::array<asio::const_buffer, 2>& buffers) {
    ws_.async_write(buffers,
                    asio::bind_executor(this->strand_, [self = shared_from_this()](
                                                           beast::error_code ec, std::size_t n) {
                      self->Wrote(ec, n);
                    }));
  }

  void CloseSocket() {
    beast::error_code ignored;
    SocketOf(ws_).shutdown(tcp::socket::shutdown_both, ignored);
    SocketOf(ws_).close(ignored);
  }

  void Shutdown() {
    if (shut_) return;
    shut_ = true;
    if (!ws_.is_open()) {
      this->Finished("closed");
      return;
    }
    websocket::close_reason cr(this->closing_ ? websocket::close_code::normal
                                              : websocket::close_code::policy_error);
    cr.reason = this->close_reason_.substr(0, 120);
    ws_.async_close(
        cr, asio::bind_executor(this->strand_, [self = shared_from_this()](beast::error_code) {
          self->Finished("closed");
        }));
    // A peer that never answers the close handshake: the handshake timeout ends it.
  }

 private:
  void Accept(http::request<http::string_body> req) {
    const auto& o = this->impl_->options;
    // The idle rule is the watchdog's, as on the TCP port (PROTOCOL.md section 6: the server
    // PINGs every 5 s, nothing read for the idle timeout is half-open). Beast's own idle timer
    // would be re-armed at every message read (a timer cancelled and waited again per FRAME_ACK:
    // measurable at thousands of acks a second); its handshake timeout stays, and also bounds a
    // close that the peer never answers.
    websocket::stream_base::timeout t;
    t.handshake_timeout = o.handshake_timeout;
    t.idle_timeout = websocket::stream_base::none();
    t.keep_alive_pings = false;
    ws_.set_option(t);
    // WebSocket control frames (a peer's ping or pong) are traffic too.
    ws_.control_callback([this](websocket::frame_type, beast::string_view) {
      this->last_read_ = std::chrono::steady_clock::now();
    });
    ws_.read_message_max(o.max_inbound_message_bytes);
    ws_.binary(true);
    ws_.auto_fragment(false);
    ws_.set_option(websocket::stream_base::decorator([](websocket::response_type& res) {
      res.set(http::field::server, "handcast");
      res.set(http::field::sec_websocket_protocol, kSubprotocol);
    }));
    ws_.async_accept(
        req, asio::bind_executor(this->strand_, [self = shared_from_this()](beast::error_code ec) {
          if (ec) {
            Fail(ec, "accept", self->id());
            self->Finished("handshake failed");
            return;
          }
          self->Opened();
          self->Read();
        }));
  }

  void Read() {
    ws_.async_read(
        buffer_, asio::bind_executor(this->strand_, [self = shared_from_this()](
                                                        beast::error_code ec, std::size_t) {
          if (ec) {
            if (ec == websocket::error::message_too_big) {
              self->Abort("message too large (limit " +
                          std::to_string(self->impl_->options.max_inbound_message_bytes) +
                          " bytes)");
              return;
            }
            Fail(ec, "read", self->id());
            self->Finished(ec == websocket::error::closed ? "peer closed" : ec.message());
            return;
          }
          if (!self->ws_.got_binary()) {
            self->Abort("text WebSocket messages are not part of handcast.v1 (send binary)");
            return;
          }
          const auto data = self->buffer_.cdata();
          self->Received({static_cast<const std::uint8_t*>(data.data()), data.size()});
          self->buffer_.consume(self->buffer_.size());
          if (!self->closed_) self->Read();
        }));
  }

  std::shared_ptr<asio::ssl::context> tls_;  // outlives ws_ (declared first): its SSL uses it
  websocket::stream<Stream> ws_;
  beast::flat_buffer buffer_;
  bool shut_ = false;
};

template <class Stream>
class TcpSession : public QueuedSession<TcpSession<Stream>> {
  using Base = QueuedSession<TcpSession<Stream>>;

 public:
  using Base::shared_from_this;

  TcpSession(ImplPtr impl, Stream stream, std::uint64_t id, std::unique_ptr<AdmissionTicket> ticket,
             std::shared_ptr<asio::ssl::context> tls)
      : Base(impl, asio::make_strand(impl->ioc), id, std::move(ticket), Transport::kTcp),
        tls_(std::move(tls)),
        stream_(std::move(stream)) {}

  void Run() {
    asio::dispatch(this->strand_, [self = shared_from_this()] {
      if constexpr (kIsTls<Stream>) {
        // The handshake's handlers run on the stream's executor: back onto the strand, where
        // everything after Opened() runs.
        AsyncTlsAccept(
            self->stream_, self->buffer_, self->impl_->options.handshake_timeout,
            [self] { asio::dispatch(self->strand_, [self] { self->RefusePlain(); }); },
            [self](beast::error_code ec) {
              asio::dispatch(self->strand_, [self, ec] {
                if (ec) {
                  Fail(ec, "tls handshake", self->id());
                  self->CloseSocket();
                  return;
                }
                self->Opened();
                self->Drain();  // bytes that came with the handshake, if any
              });
            });
      } else {
        self->Opened();
        self->Read();
      }
    });
  }

  void StartWrite(const std::array<asio::const_buffer, 2>& buffers) {
    auto done = asio::bind_executor(
        this->strand_,
        [self = shared_from_this()](beast::error_code ec, std::size_t n) { self->Wrote(ec, n); });
    // Over TLS: the patched prefix and the start of the frame in one record, the rest of a
    // frame over 16 KB from the shared buffer as it is (TlsSocketStream::async_write_some).
    asio::async_write(stream_, buffers, std::move(done));
  }

  void CloseSocket() {
    beast::error_code ignored;
    SocketOf(stream_).shutdown(tcp::socket::shutdown_both, ignored);
    SocketOf(stream_).close(ignored);
  }

  void Shutdown() {
    CloseSocket();
    this->Finished("closed");
  }

 private:
  // Plain bytes on the TLS port: one protocol ERROR in plain text (what a tcp:// client can
  // read), then the close.
  void RefusePlain() {
    SharedBytes bytes;
    if (this->impl_->hooks.error_message)
      bytes = this->impl_->hooks.error_message(Unsupported(kTlsOnlyTcp));
    if (!bytes) return CloseSocket();
    asio::async_write(beast::get_lowest_layer(stream_), asio::buffer(*bytes),
                      asio::bind_executor(this->strand_, [self = shared_from_this(), bytes](
                                                             beast::error_code, std::size_t) {
                        self->CloseSocket();
                      }));
  }

  void Read() {
    const std::size_t limit = this->impl_->options.max_inbound_message_bytes + 64;
    if (buffer_.size() >= limit) {
      this->Abort("message too large (limit " +
                  std::to_string(this->impl_->options.max_inbound_message_bytes) + " bytes)");
      return;
    }
    stream_.async_read_some(
        buffer_.prepare(std::min<std::size_t>(16384, limit - buffer_.size())),
        asio::bind_executor(this->strand_, [self = shared_from_this()](beast::error_code ec,
                                                                       std::size_t n) {
          if (ec) {
            Fail(ec, "read", self->id());
            self->close_reason_ = self->close_reason_.empty() ? "peer closed" : self->close_reason_;
            self->Shutdown();
            return;
          }
          self->buffer_.commit(n);
          self->Drain();
        }));
  }

  // Hands every whole message in the buffer to the protocol layer.
  void Drain() {
    while (!this->closed_ && !this->closing_) {
      const auto data = buffer_.cdata();
      std::span<const std::uint8_t> bytes(static_cast<const std::uint8_t*>(data.data()),
                                          data.size());
      if (bytes.empty()) break;
      auto length = this->impl_->hooks.tcp_message_length(bytes);
      if (!length.ok()) {
        this->Abort(length.status().message());
        return;
      }
      if (*length == 0) break;
      if (*length > this->impl_->options.max_inbound_message_bytes) {
        this->Abort("message too large (limit " +
                    std::to_string(this->impl_->options.max_inbound_message_bytes) + " bytes)");
        return;
      }
      this->Received(bytes.first(*length));
      buffer_.consume(*length);
    }
    if (!this->closed_ && !this->closing_) Read();
  }

  std::shared_ptr<asio::ssl::context> tls_;  // outlives stream_ (declared first)
  Stream stream_;
  beast::flat_buffer buffer_;
};

// Plain HTTP on the WebSocket port: the viewer's files, /healthz, /metrics, /api/*.
template <class Stream>
class HttpSession : public std::enable_shared_from_this<HttpSession<Stream>> {
 public:
  using std::enable_shared_from_this<HttpSession<Stream>>::shared_from_this;

  HttpSession(ImplPtr impl, Stream stream, std::unique_ptr<AdmissionTicket> ticket,
              std::shared_ptr<asio::ssl::context> tls)
      : impl_(impl),
        tls_(std::move(tls)),
        stream_(std::move(stream)),
        ticket_(std::move(ticket)),
        remote_(ticket_->address),
        id_(impl->next_id++) {}
  ~HttpSession() { impl_->UnregisterHttp(id_); }

  void Run() {
    std::weak_ptr<HttpSession> weak = shared_from_this();
    const auto executor = stream_.get_executor();
    impl_->RegisterHttp(id_, [weak, executor] {
      if (auto self = weak.lock())
        asio::post(executor, [self] {
          if (self->upgraded_) return;  // the WebSocket session owns the stream now
          beast::error_code ignored;
          SocketOf(self->stream_).shutdown(tcp::socket::shutdown_both, ignored);
          SocketOf(self->stream_).close(ignored);
        });
    });
    asio::dispatch(executor, [self = shared_from_this()] {
      if constexpr (kIsTls<Stream>) {
        AsyncTlsAccept(
            self->stream_, self->buffer_, self->impl_->options.handshake_timeout,
            [self] { self->RefusePlain(); },
            [self](beast::error_code ec) {
              if (ec) {
                Fail(ec, "tls handshake", 0);
                self->CloseSend();
                return;
              }
              self->Read();
            });
      } else {
        self->Read();
      }
    });
  }

 private:
  void CloseSend() {
    beast::error_code ignored;
    SocketOf(stream_).shutdown(tcp::socket::shutdown_send, ignored);
  }

  // A plain HTTP request on the TLS port: answered in plain text, then closed (nginx does the
  // same), so that an http:// or ws:// client reads why.
  void RefusePlain() {
    auto res = std::make_shared<http::response<http::string_body>>(http::status::bad_request, 11);
    res->set(http::field::server, "handcast");
    res->set(http::field::content_type, "text/plain; charset=utf-8");
    res->keep_alive(false);
    res->body() = kTlsOnlyHttp;
    res->prepare_payload();
    http::async_write(
        beast::get_lowest_layer(stream_), *res,
        [self = shared_from_this(), res](beast::error_code, std::size_t) { self->CloseSend(); });
  }

  void Read() {
    parser_.emplace();
    parser_->header_limit(8 * 1024);
    parser_->body_limit(16 * 1024);
    // slowloris: the whole request in time
    beast::get_lowest_layer(stream_).expires_after(impl_->options.http_timeout);
    http::async_read(stream_, buffer_, *parser_,
                     [self = shared_from_this()](beast::error_code ec, std::size_t) {
                       if (ec) {
                         Fail(ec, "http read", 0);
                         self->CloseSend();
                         return;
                       }
                       self->Handle(self->parser_->release());
                     });
  }

  bool OriginAllowed(const http::request<http::string_body>& req) const {
    const auto origin = req[http::field::origin];
    if (origin.empty()) return true;  // not a browser: the token decides
    const std::string o(origin);
    // This server's own pages, and the origins it was told of (e.g. the other edges of a cluster).
    const auto& allowed = impl_->options.allowed_origins;
    if (std::find(allowed.begin(), allowed.end(), o) != allowed.end()) return true;
    const std::string scheme = kIsTls<Stream> ? "https://" : "http://";
    const std::string port = ":" + std::to_string(impl_->options.http_port);
    return o == scheme + "localhost" + port || o == scheme + "127.0.0.1" + port ||
           o == scheme + "[::1]" + port || (kIsTls<Stream> && SameHost(req, o));
  }

  // Over TLS the page's origin is the name in the server's certificate, which the Host header
  // carries too: a page served by this very server (https://NAME:PORT) may open its WebSocket.
  static bool SameHost(const http::request<http::string_body>& req, const std::string& origin) {
    const auto host = req[http::field::host];
    return !host.empty() && origin == "https://" + std::string(host);
  }

  void Handle(http::request<http::string_body> req) {
    if (websocket::is_upgrade(req)) {
      if (!OriginAllowed(req))
        return Reply(req, http::status::forbidden, "text/plain", "origin not allowed\n");
      const std::string protocols(req[http::field::sec_websocket_protocol]);
      if (protocols.find(kSubprotocol) == std::string::npos)
        return Reply(
            req, http::status::bad_request, "text/plain",
            "unsupported protocol version: request the WebSocket subprotocol handcast.v1\n");
      beast::get_lowest_layer(stream_).expires_never();
      // The upgraded connection takes over this stream and its admission slot.
      upgraded_ = true;
      auto ws = std::make_shared<WsSession<Stream>>(impl_, std::move(stream_), impl_->next_id++,
                                                    std::move(ticket_), tls_);
      ws->Run(std::move(req));
      return;
    }
    if (req.method() != http::verb::get && req.method() != http::verb::head)
      return Reply(req, http::status::method_not_allowed, "text/plain", "GET or HEAD only\n");
    const std::string target(req.target());
    if (impl_->hooks.http) {
      HttpReply r = impl_->hooks.http({std::string(req.method_string()), target, remote_});
      if (r.status != 404)
        return Reply(req, static_cast<http::status>(r.status), r.content_type, std::move(r.body));
    }
    if (impl_->options.static_root.empty()) {
      if (target == "/" || target == "/index.html")
        return Reply(req, http::status::ok, "text/html; charset=utf-8", kPlaceholderPage);
      return Reply(req, http::status::not_found, "text/plain", "not found\n");
    }
    const std::string path = ResolveStaticPath(impl_->options.static_root, target);
    if (path.empty()) return Reply(req, http::status::not_found, "text/plain", "not found\n");
    std::ifstream in(path, std::ios::binary);
    std::string body((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    Reply(req, http::status::ok, MimeType(path), std::move(body));
  }

  void Reply(const http::request<http::string_body>& req, http::status status,
             const std::string& type, std::string body) {
    auto res = std::make_shared<http::response<http::string_body>>(status, req.version());
    res->set(http::field::server, "handcast");
    res->set(http::field::content_type, type);
    res->set(http::field::cache_control, "no-store");
    res->keep_alive(req.keep_alive());
    if (req.method() != http::verb::head) res->body() = std::move(body);
    res->prepare_payload();
    http::async_write(stream_, *res,
                      [self = shared_from_this(), res](beast::error_code ec, std::size_t) {
                        if (ec || !res->keep_alive()) {
                          self->CloseSend();
                          return;
                        }
                        self->Read();
                      });
  }

  ImplPtr impl_;
  std::shared_ptr<asio::ssl::context> tls_;  // outlives stream_ (declared first)
  Stream stream_;
  std::unique_ptr<AdmissionTicket> ticket_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  std::string remote_;
  std::uint64_t id_;
  bool upgraded_ = false;
};

template <class Accept>
void AcceptLoop(NetServer::Impl* impl, tcp::acceptor& acceptor, Accept on_socket) {
  acceptor.async_accept(
      asio::make_strand(impl->ioc),
      [impl, &acceptor, on_socket](beast::error_code ec, tcp::socket socket) {
        if (ec) {
          if (ec != asio::error::operation_aborted) spdlog::warn("accept: {}", ec.message());
          if (impl->stopping || ec == asio::error::operation_aborted) return;
        } else {
          beast::error_code ignored;
          socket.set_option(tcp::no_delay(true), ignored);
          if (const int lowat = static_cast<int>(impl->options.notsent_lowat_bytes); lowat > 0)
            (void)setsockopt(socket.native_handle(), IPPROTO_TCP, TCP_NOTSENT_LOWAT, &lowat,
                             sizeof lowat);
          const auto endpoint = socket.remote_endpoint(ignored);
          on_socket(std::move(socket), endpoint.address().to_string());
        }
        AcceptLoop(impl, acceptor, on_socket);
      });
}

StatusOr<std::uint16_t> Listen(asio::io_context& ioc, std::optional<tcp::acceptor>& acceptor,
                               const std::string& address, std::uint16_t port, const char* what) {
  beast::error_code ec;
  const auto addr = asio::ip::make_address(address, ec);
  if (ec)
    return InvalidArgument(std::string(what) + ": bind address '" + address + "': " + ec.message());
  acceptor.emplace(ioc);
  const tcp::endpoint endpoint(addr, port);
  acceptor->open(endpoint.protocol(), ec);
  if (!ec) acceptor->set_option(asio::socket_base::reuse_address(true), ec);
  if (!ec) acceptor->bind(endpoint, ec);
  if (!ec) acceptor->listen(asio::socket_base::max_listen_connections, ec);
  if (ec)
    return IoError(std::string(what) + ": cannot listen on " + address + ":" +
                   std::to_string(port) + ": " + ec.message());
  return acceptor->local_endpoint().port();
}

}  // namespace

NetServer::NetServer(std::shared_ptr<Impl> impl) : impl_(std::move(impl)) {}

NetServer::~NetServer() { Stop(); }

StatusOr<std::unique_ptr<NetServer>> NetServer::Start(const NetOptions& options, NetHooks hooks) {
  if (!hooks.tcp_message_length && options.enable_tcp)
    return InvalidArgument("net: TCP needs a tcp_message_length hook");
  auto impl = std::make_shared<Impl>();
  impl->options = options;
  impl->hooks = std::move(hooks);
  HANDCAST_ASSIGN_OR_RETURN(
      impl->options.http_port,
      Listen(impl->ioc, impl->http_acceptor, options.bind_address, options.http_port, "http"));
  if (options.enable_tcp) {
    HANDCAST_ASSIGN_OR_RETURN(
        impl->options.tcp_port,
        Listen(impl->ioc, impl->tcp_acceptor, options.bind_address, options.tcp_port, "tcp"));
  }
  if (options.tls.enabled()) {
    HANDCAST_ASSIGN_OR_RETURN(impl->tls, MakeServerTlsContext(options.tls));
    spdlog::info("tls: {}", DescribeServerCertificate(*impl->tls));
  }
  Impl* raw = impl.get();
  std::weak_ptr<Impl> weak = impl;
  // Over the limits, a socket is closed as it goes out of scope; an admitted one carries its
  // ticket (HTTP session, then the WebSocket session it upgrades to) until it ends.
  AcceptLoop(raw, *raw->http_acceptor, [weak](tcp::socket socket, std::string remote) {
    ImplPtr self = weak.lock();
    if (!self || !self->Admit(remote)) return;
    auto ticket = std::make_unique<AdmissionTicket>(self, std::move(remote));
    if (auto tls = self->CurrentTls())
      std::make_shared<HttpSession<TlsStream>>(
          self, TlsStream(PlainStream(std::move(socket)), *tls), std::move(ticket), tls)
          ->Run();
    else
      std::make_shared<HttpSession<PlainStream>>(self, PlainStream(std::move(socket)),
                                                 std::move(ticket), nullptr)
          ->Run();
  });
  if (raw->tcp_acceptor) {
    AcceptLoop(raw, *raw->tcp_acceptor, [weak](tcp::socket socket, std::string remote) {
      ImplPtr self = weak.lock();
      if (!self || !self->Admit(remote)) return;
      auto ticket = std::make_unique<AdmissionTicket>(self, std::move(remote));
      if (auto tls = self->CurrentTls())
        std::make_shared<TcpSession<TlsStream>>(self,
                                                TlsStream(PlainStream(std::move(socket)), *tls),
                                                self->next_id++, std::move(ticket), tls)
            ->Run();
      else
        std::make_shared<TcpSession<PlainStream>>(self, PlainStream(std::move(socket)),
                                                  self->next_id++, std::move(ticket), nullptr)
            ->Run();
    });
  }
  const int threads = std::max(1, options.io_threads);
  for (int i = 0; i < threads; ++i) raw->threads.emplace_back([raw] { raw->ioc.run(); });
  return std::unique_ptr<NetServer>(new NetServer(std::move(impl)));
}

std::uint16_t NetServer::http_port() const { return impl_->options.http_port; }
std::uint16_t NetServer::tcp_port() const { return impl_->options.tcp_port; }

bool NetServer::tls() const { return impl_->options.tls.enabled(); }

Status NetServer::ReloadTls() {
  if (!impl_->options.tls.enabled())
    return InvalidArgument("tls: not serving TLS, nothing to reload");
  HANDCAST_ASSIGN_OR_RETURN(auto context, MakeServerTlsContext(impl_->options.tls));
  spdlog::info("tls: reloaded: {}", DescribeServerCertificate(*context));
  std::lock_guard lock(impl_->mu);
  impl_->tls = std::move(context);
  return Status::Ok();
}

std::size_t NetServer::connection_count() const {
  std::lock_guard lock(impl_->mu);
  return impl_->connections.size();
}

void NetServer::Stop() {
  if (!impl_ || impl_->stopping.exchange(true)) return;
  asio::post(impl_->ioc, [impl = impl_] {
    beast::error_code ignored;
    if (impl->http_acceptor) impl->http_acceptor->close(ignored);
    if (impl->tcp_acceptor) impl->tcp_acceptor->close(ignored);
  });
  auto open_connections = [this] {
    std::vector<ConnectionPtr> open;
    std::lock_guard lock(impl_->mu);
    for (auto& [id, weak] : impl_->connections)
      if (auto c = weak.lock()) open.push_back(std::move(c));
    return open;
  };
  // Tell every client (close frames), and cancel the plain HTTP sessions.
  for (auto& c : open_connections()) c->Close("server shutting down");
  std::vector<std::function<void()>> cancels;
  {
    std::lock_guard lock(impl_->mu);
    for (auto& [id, cancel] : impl_->http_cancels) cancels.push_back(cancel);
  }
  for (auto& cancel : cancels) cancel();
  // Give the close handshakes a moment; then close what is left, so that no operation stays
  // pending: the loop runs out of work, its threads return, and no handler is left holding a
  // session (which would keep this server's state alive after Stop).
  auto wait_for = [](auto done, std::chrono::milliseconds limit) {
    const auto deadline = std::chrono::steady_clock::now() + limit;
    while (!done() && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    return done();
  };
  wait_for([this] { return connection_count() == 0; }, std::chrono::seconds(2));
  for (auto& c : open_connections()) c->Terminate();
  if (!wait_for([this] { return impl_->ioc.stopped(); }, std::chrono::seconds(2))) {
    spdlog::warn("net: shutdown: operations still pending after 4 s; stopping the loop");
    impl_->ioc.stop();
  }
  for (auto& t : impl_->threads)
    if (t.joinable()) t.join();
  impl_->threads.clear();
}

}  // namespace handcast
