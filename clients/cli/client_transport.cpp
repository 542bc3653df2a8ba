#include "client_transport.h"

#include <openssl/ssl.h>
#include <openssl/x509v3.h>

#include <boost/asio.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/ssl.hpp>
#include <boost/beast/websocket.hpp>
#include <boost/beast/websocket/ssl.hpp>
#include <cctype>
#include <deque>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <type_traits>

#include "protocol/cpp/codec.h"
#include "protocol/cpp/framing.h"
#include "protocol/cpp/message.h"

namespace handcast {

namespace beast = boost::beast;
namespace websocket = beast::websocket;
namespace asio = boost::asio;
namespace ssl = asio::ssl;
using tcp = asio::ip::tcp;

std::uint64_t ClientNowMicros() {
  return static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::microseconds>(
                                        std::chrono::system_clock::now().time_since_epoch())
                                        .count());
}

std::vector<std::uint8_t> EncodeClientMessage(const protocol::Message& message) {
  std::vector<std::uint8_t> out;
  protocol::EncodeMessage(message, out);
  return out;
}

std::vector<std::uint8_t> EncodePongFor(const protocol::Ping& ping) {
  const std::uint64_t now = ClientNowMicros();
  return EncodeClientMessage(protocol::Pong{ping.send_us, now, ClientNowMicros()});
}

StatusOr<ClientUrl> ParseClientUrl(const std::string& url) {
  ClientUrl u;
  std::string rest;
  const auto starts = [&](const char* scheme) { return url.rfind(scheme, 0) == 0; };
  if (starts("ws://")) {
    rest = url.substr(5);
  } else if (starts("wss://")) {
    u.tls = true;
    rest = url.substr(6);
  } else if (starts("tcp://") || starts("tls://")) {
    u.websocket = false;
    u.tls = starts("tls://");
    rest = url.substr(6);
  } else {
    return InvalidArgument(
        "--url: expected ws://host:port, wss://host:port, tcp://host:port or tls://host:port, "
        "got '" +
        url + "'");
  }
  rest = rest.substr(0, rest.find('/'));
  const std::size_t colon = rest.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == rest.size())
    return InvalidArgument("--url: expected host:port in '" + url + "'");
  u.host = rest.substr(0, colon);
  u.port = rest.substr(colon + 1);
  if (u.host.front() == '[' && u.host.back() == ']') u.host = u.host.substr(1, u.host.size() - 2);
  return u;
}

namespace {

using TlsSocket = beast::ssl_stream<tcp::socket>;

// One client context per CA file for the whole process (a load tester's thousand connections
// share it: reading the system's store takes milliseconds).
StatusOr<std::shared_ptr<ssl::context>> ClientTlsContext(const std::string& ca_file) {
  static std::mutex mu;
  static std::map<std::string, std::shared_ptr<ssl::context>> contexts;
  std::lock_guard lock(mu);
  if (auto it = contexts.find(ca_file); it != contexts.end()) return it->second;
  auto context = std::make_shared<ssl::context>(ssl::context::tls_client);
  SSL_CTX_set_min_proto_version(context->native_handle(), TLS1_2_VERSION);
  context->set_verify_mode(ssl::verify_peer);
  beast::error_code ec;
  if (ca_file.empty()) {
    context->set_default_verify_paths(ec);
    if (ec) return IoError("TLS: cannot read the system's certificate store: " + ec.message());
  } else {
    if (!std::ifstream(ca_file)) return IoError("--ca: cannot read '" + ca_file + "'");
    context->load_verify_file(ca_file, ec);
    if (ec) return IoError("--ca '" + ca_file + "': not a PEM certificate (" + ec.message() + ")");
  }
  contexts[ca_file] = context;
  return context;
}

// What the server's certificate must name: the URL's host, a DNS name or an IP address.
void ExpectServerName(TlsSocket& stream, const std::string& host) {
  SSL* ssl = stream.native_handle();
  X509_VERIFY_PARAM* param = SSL_get0_param(ssl);
  X509_VERIFY_PARAM_set_hostflags(param, X509_CHECK_FLAG_NO_PARTIAL_WILDCARDS);
  beast::error_code ec;
  (void)asio::ip::make_address(host, ec);
  if (!ec) {
    X509_VERIFY_PARAM_set1_ip_asc(param, host.c_str());
  } else {
    X509_VERIFY_PARAM_set1_host(param, host.c_str(), host.size());
    SSL_set_tlsext_host_name(ssl, host.c_str());  // SNI
  }
}

Status TlsRefused(const ClientUrl& url, const beast::error_code& ec, TlsSocket& stream) {
  const std::string checked =
      url.ca_file.empty() ? "the system's certificate store" : "--ca " + url.ca_file;
  const long verify = SSL_get_verify_result(stream.native_handle());
  if (verify != X509_V_OK)
    return IoError("TLS: the certificate of " + url.host + ":" + url.port + " is not trusted: " +
                   X509_verify_cert_error_string(verify) + " (checked with " + checked + ")");
  return IoError("TLS handshake with " + url.host + ":" + url.port + " failed: " + ec.message() +
                 " (does this port speak TLS? a plain one takes ws:// or tcp://)");
}

Status UpgradeRefused(const ClientUrl& url, const beast::error_code& ec,
                      const websocket::response_type& res) {
  std::string body = res.body();
  while (!body.empty() && std::isspace(static_cast<unsigned char>(body.back()))) body.pop_back();
  return IoError("WebSocket upgrade at " + url.host + ":" + url.port + " refused: " + ec.message() +
                 (body.empty() ? "" : " (" + body + ")"));
}

template <class Stream>
constexpr bool kIsTls = std::is_same_v<Stream, TlsSocket>;

// The client's half of the TLS handshake on a connected socket; `done` gets Ok or the reason.
template <class Done>
void AsyncTlsHandshake(TlsSocket& stream, const ClientUrl& url, Done done) {
  ExpectServerName(stream, url.host);
  stream.async_handshake(ssl::stream_base::client,
                         [&stream, url, done = std::move(done)](beast::error_code ec) mutable {
                           done(ec ? TlsRefused(url, ec, stream) : Status::Ok());
                         });
}

template <class Stream>
class WsClient : public ClientTransport, public std::enable_shared_from_this<WsClient<Stream>> {
 public:
  template <class... Args>
  explicit WsClient(Args&&... args) : ws_(std::forward<Args>(args)...) {}
  // After the socket connected: TLS if asked, then the upgrade, asynchronously.
  void AsyncOpen(const ClientUrl& url, std::function<void(Status)> done) {
    if constexpr (kIsTls<Stream>) {
      AsyncTlsHandshake(ws_.next_layer(), url,
                        [self = this->shared_from_this(), url, done](Status st) {
                          if (!st.ok()) return done(std::move(st));
                          self->AsyncUpgrade(url, done);
                        });
    } else {
      AsyncUpgrade(url, std::move(done));
    }
  }
  tcp::socket& socket() { return beast::get_lowest_layer(ws_); }
  void Start(MessageFn on_message, CloseFn on_close) override {
    on_message_ = std::move(on_message);
    on_close_ = std::move(on_close);
    Read();
  }
  void Send(std::vector<std::uint8_t> message) override {
    queue_.push_back(std::move(message));
    if (queue_.size() == 1) Write();
  }
  void Close() override {
    if (ws_.is_open())
      ws_.async_close(websocket::close_code::normal,
                      [self = this->shared_from_this()](beast::error_code) {});
  }
  std::size_t pending_writes() const override { return queue_.size(); }

 private:
  void AsyncUpgrade(const ClientUrl& url, std::function<void(Status)> done) {
    ws_.set_option(websocket::stream_base::decorator([](websocket::request_type& req) {
      req.set(beast::http::field::sec_websocket_protocol, protocol::kWebSocketSubprotocol);
      req.set(beast::http::field::user_agent, "handcast-cli");
    }));
    ws_.read_message_max(protocol::kMaxFrameMessageBytes);
    auto res = std::make_shared<websocket::response_type>();
    ws_.async_handshake(
        *res, url.host + ":" + url.port, protocol::kWebSocketPath,
        [self = this->shared_from_this(), res, url, done = std::move(done)](beast::error_code ec) {
          if (ec) return done(UpgradeRefused(url, ec, *res));
          self->ws_.binary(true);
          done(Status::Ok());
        });
  }
  void StopReading() override { stop_reading_ = true; }
  void Read() {
    if (stop_reading_) return;
    ws_.async_read(buffer_, [self = this->shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) {
        std::string why =
            ec == websocket::error::closed ? "server closed the connection" : ec.message();
        if (ec == websocket::error::closed && !self->ws_.reason().reason.empty())
          why += ": " +
                 std::string(self->ws_.reason().reason.data(), self->ws_.reason().reason.size());
        if (self->on_close_) self->on_close_(why);
        return;
      }
      const auto d = self->buffer_.cdata();
      self->on_message_({static_cast<const std::uint8_t*>(d.data()), d.size()});
      self->buffer_.consume(self->buffer_.size());
      self->Read();
    });
  }
  void Write() {
    ws_.async_write(asio::buffer(queue_.front()),
                    [self = this->shared_from_this()](beast::error_code ec, std::size_t) {
                      if (ec) return;
                      self->queue_.pop_front();
                      if (!self->queue_.empty()) self->Write();
                    });
  }
  websocket::stream<Stream> ws_;
  bool stop_reading_ = false;
  beast::flat_buffer buffer_;
  std::deque<std::vector<std::uint8_t>> queue_;
  MessageFn on_message_;
  CloseFn on_close_;
};

template <class Stream>
class TcpClient : public ClientTransport, public std::enable_shared_from_this<TcpClient<Stream>> {
 public:
  template <class... Args>
  explicit TcpClient(Args&&... args) : stream_(std::forward<Args>(args)...), buffer_(1 << 16) {}
  // After the socket connected: TLS if asked.
  void AsyncOpen(const ClientUrl& url, std::function<void(Status)> done) {
    if constexpr (kIsTls<Stream>)
      AsyncTlsHandshake(stream_, url, std::move(done));
    else
      done(Status::Ok());
  }
  tcp::socket& socket() { return beast::get_lowest_layer(stream_); }
  void Start(MessageFn on_message, CloseFn on_close) override {
    on_message_ = std::move(on_message);
    on_close_ = std::move(on_close);
    Read();
  }
  void Send(std::vector<std::uint8_t> message) override {
    queue_.push_back(std::move(message));
    if (queue_.size() == 1) Write();
  }
  void Close() override {
    beast::error_code ec;
    socket().shutdown(tcp::socket::shutdown_both, ec);
    socket().close(ec);
  }
  std::size_t pending_writes() const override { return queue_.size(); }

 private:
  void StopReading() override { stop_reading_ = true; }
  void Read() {
    if (stop_reading_) return;
    stream_.async_read_some(asio::buffer(buffer_), [self = this->shared_from_this()](
                                                       beast::error_code ec, std::size_t n) {
      if (ec) {
        if (self->on_close_)
          self->on_close_(ec == asio::error::eof || ec == ssl::error::stream_truncated
                              ? "server closed the connection"
                              : ec.message());
        return;
      }
      std::span<const std::uint8_t> input(self->buffer_.data(), n);
      for (;;) {
        auto m = self->reader_.Next(input);
        if (!m.ok()) {
          if (self->on_close_)
            self->on_close_("bad bytes from the server: " + m.status().message());
          self->Close();
          return;
        }
        if (m->empty()) break;
        self->on_message_(*m);
      }
      self->Read();
    });
  }
  void Write() {
    asio::async_write(stream_, asio::buffer(queue_.front()),
                      [self = this->shared_from_this()](beast::error_code ec, std::size_t) {
                        if (ec) return;
                        self->queue_.pop_front();
                        if (!self->queue_.empty()) self->Write();
                      });
  }
  Stream stream_;
  bool stop_reading_ = false;
  std::vector<std::uint8_t> buffer_;
  protocol::MessageReader reader_{protocol::kMaxFrameMessageBytes};
  std::deque<std::vector<std::uint8_t>> queue_;
  MessageFn on_message_;
  CloseFn on_close_;
};

// Connects `client`'s socket, then opens it (TLS, WebSocket upgrade), all within `timeout`:
// the deadline closes the socket, which ends whichever step is pending. `done` runs once.
template <class Client>
void AsyncOpenClient(asio::io_context& io, std::shared_ptr<Client> client, const ClientUrl& url,
                     std::chrono::milliseconds timeout, ClientTransport::ConnectFn done) {
  beast::error_code ec;
  tcp::resolver resolver(io);
  const auto endpoints = resolver.resolve(url.host, url.port, ec);
  if (ec)
    return asio::post(io, [done, url, ec] {
      done(IoError("cannot resolve " + url.host + ":" + url.port + ": " + ec.message()));
    });
  struct Attempt {
    asio::steady_timer deadline;
    bool expired = false;
    explicit Attempt(asio::io_context& i) : deadline(i) {}
  };
  auto attempt = std::make_shared<Attempt>(io);
  attempt->deadline.expires_after(timeout);
  attempt->deadline.async_wait([client, attempt](beast::error_code e) {
    if (e) return;  // cancelled: the attempt ended in time
    attempt->expired = true;
    beast::error_code ignored;
    client->socket().close(ignored);
  });
  auto finish = [attempt, client, done = std::move(done)](Status st) {
    attempt->deadline.cancel();
    if (!st.ok()) return done(std::move(st));
    done(std::shared_ptr<ClientTransport>(client));
  };
  asio::async_connect(
      client->socket(), endpoints,
      [client, attempt, url, finish](beast::error_code e, const tcp::endpoint&) {
        if (e)
          return finish(IoError("cannot connect to " + url.host + ":" + url.port + ": " +
                                (attempt->expired ? "timed out" : e.message())));
        beast::error_code ignored;
        client->socket().set_option(tcp::no_delay(true), ignored);
        client->AsyncOpen(url, [attempt, url, finish](Status st) {
          if (!st.ok() && attempt->expired)
            st = IoError("cannot connect to " + url.host + ":" + url.port +
                         ": timed out in the handshake");
          finish(std::move(st));
        });
      });
}

}  // namespace

void ClientTransport::AsyncConnect(asio::io_context& io, const ClientUrl& url,
                                   std::chrono::milliseconds timeout, ConnectFn done) {
  if (!url.tls) {
    if (url.websocket)
      return AsyncOpenClient(io, std::make_shared<WsClient<tcp::socket>>(io), url, timeout,
                             std::move(done));
    return AsyncOpenClient(io, std::make_shared<TcpClient<tcp::socket>>(io), url, timeout,
                           std::move(done));
  }
  auto context = ClientTlsContext(url.ca_file);
  if (!context.ok()) return asio::post(io, [done, st = context.status()] { done(st); });
  if (url.websocket)
    return AsyncOpenClient(io, std::make_shared<WsClient<TlsSocket>>(io, **context), url, timeout,
                           std::move(done));
  AsyncOpenClient(io, std::make_shared<TcpClient<TlsSocket>>(io, **context), url, timeout,
                  std::move(done));
}

StatusOr<std::shared_ptr<ClientTransport>> ClientTransport::Connect(
    asio::io_context& io, const ClientUrl& url, std::chrono::milliseconds timeout) {
  std::optional<StatusOr<std::shared_ptr<ClientTransport>>> result;
  AsyncConnect(io, url, timeout,
               [&result](StatusOr<std::shared_ptr<ClientTransport>> r) { result = std::move(r); });
  io.restart();
  while (!result && io.run_one()) {
  }
  io.restart();
  if (!result) return IoError("cannot connect to " + url.host + ":" + url.port + ": timed out");
  return std::move(*result);
}

}  // namespace handcast
