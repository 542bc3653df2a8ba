#include "client_transport.h"

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <deque>

#include "protocol/cpp/codec.h"
#include "protocol/cpp/framing.h"
#include "protocol/cpp/message.h"

namespace handcast {

namespace beast = boost::beast;
namespace websocket = beast::websocket;
namespace asio = boost::asio;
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
  if (url.rfind("ws://", 0) == 0)
    rest = url.substr(5);
  else if (url.rfind("tcp://", 0) == 0) {
    u.websocket = false;
    rest = url.substr(6);
  } else
    return InvalidArgument("--url: expected ws://host:port or tcp://host:port, got '" + url + "'");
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

Status ConnectSocket(asio::io_context& io, tcp::socket& socket, const ClientUrl& url,
                     std::chrono::milliseconds timeout) {
  beast::error_code ec;
  tcp::resolver resolver(io);
  const auto endpoints = resolver.resolve(url.host, url.port, ec);
  if (ec) return IoError("cannot resolve " + url.host + ":" + url.port + ": " + ec.message());
  // A connect with a deadline: run the io_context until it completes or the timer fires.
  bool done = false;
  asio::steady_timer timer(io, timeout);
  asio::async_connect(socket, endpoints, [&](beast::error_code e, const tcp::endpoint&) {
    ec = e;
    done = true;
    timer.cancel();
  });
  timer.async_wait([&](beast::error_code e) {
    if (!e && !done) {
      beast::error_code ignored;
      socket.close(ignored);
    }
  });
  io.restart();
  while (!done && io.run_one()) {
  }
  io.restart();
  if (!done || ec)
    return IoError("cannot connect to " + url.host + ":" + url.port + ": " +
                   (done ? ec.message() : "timed out"));
  socket.set_option(tcp::no_delay(true), ec);
  return Status::Ok();
}

Status UpgradeRefused(const ClientUrl& url, const beast::error_code& ec,
                      const websocket::response_type& res) {
  return IoError("WebSocket upgrade at " + url.host + ":" + url.port + " refused: " + ec.message() +
                 (res.body().empty() ? "" : " (" + res.body() + ")"));
}

class WsClient : public ClientTransport, public std::enable_shared_from_this<WsClient> {
 public:
  explicit WsClient(asio::io_context& io) : ws_(io) {}
  Status Open(asio::io_context& io, const ClientUrl& url, std::chrono::milliseconds timeout) {
    HANDCAST_RETURN_IF_ERROR(ConnectSocket(io, ws_.next_layer(), url, timeout));
    PrepareUpgrade();
    beast::error_code ec;
    websocket::response_type res;
    ws_.handshake(res, url.host + ":" + url.port, protocol::kWebSocketPath, ec);
    if (ec) return UpgradeRefused(url, ec, res);
    ws_.binary(true);
    return Status::Ok();
  }
  // After the socket connected: the upgrade, asynchronously.
  void AsyncUpgrade(const ClientUrl& url, std::function<void(Status)> done) {
    PrepareUpgrade();
    auto res = std::make_shared<websocket::response_type>();
    ws_.async_handshake(
        *res, url.host + ":" + url.port, protocol::kWebSocketPath,
        [self = shared_from_this(), res, url, done = std::move(done)](beast::error_code ec) {
          if (ec) return done(UpgradeRefused(url, ec, *res));
          self->ws_.binary(true);
          done(Status::Ok());
        });
  }
  tcp::socket& socket() { return ws_.next_layer(); }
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
                      [self = shared_from_this()](beast::error_code) {});
  }
  std::size_t pending_writes() const override { return queue_.size(); }

 private:
  void PrepareUpgrade() {
    ws_.set_option(websocket::stream_base::decorator([](websocket::request_type& req) {
      req.set(beast::http::field::sec_websocket_protocol, protocol::kWebSocketSubprotocol);
      req.set(beast::http::field::user_agent, "handcast-cli");
    }));
    ws_.read_message_max(protocol::kMaxFrameMessageBytes);
  }
  void StopReading() override { stop_reading_ = true; }
  void Read() {
    if (stop_reading_) return;
    ws_.async_read(buffer_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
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
                    [self = shared_from_this()](beast::error_code ec, std::size_t) {
                      if (ec) return;
                      self->queue_.pop_front();
                      if (!self->queue_.empty()) self->Write();
                    });
  }
  websocket::stream<tcp::socket> ws_;
  bool stop_reading_ = false;
  beast::flat_buffer buffer_;
  std::deque<std::vector<std::uint8_t>> queue_;
  MessageFn on_message_;
  CloseFn on_close_;
};

class TcpClient : public ClientTransport, public std::enable_shared_from_this<TcpClient> {
 public:
  explicit TcpClient(asio::io_context& io) : socket_(io), buffer_(1 << 16) {}
  Status Open(asio::io_context& io, const ClientUrl& url, std::chrono::milliseconds timeout) {
    return ConnectSocket(io, socket_, url, timeout);
  }
  tcp::socket& socket() { return socket_; }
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
    socket_.shutdown(tcp::socket::shutdown_both, ec);
    socket_.close(ec);
  }
  std::size_t pending_writes() const override { return queue_.size(); }

 private:
  void StopReading() override { stop_reading_ = true; }
  void Read() {
    if (stop_reading_) return;
    socket_.async_read_some(asio::buffer(buffer_), [self = shared_from_this()](beast::error_code ec,
                                                                               std::size_t n) {
      if (ec) {
        if (self->on_close_)
          self->on_close_(ec == asio::error::eof ? "server closed the connection" : ec.message());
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
    asio::async_write(socket_, asio::buffer(queue_.front()),
                      [self = shared_from_this()](beast::error_code ec, std::size_t) {
                        if (ec) return;
                        self->queue_.pop_front();
                        if (!self->queue_.empty()) self->Write();
                      });
  }
  tcp::socket socket_;
  bool stop_reading_ = false;
  std::vector<std::uint8_t> buffer_;
  protocol::MessageReader reader_{protocol::kMaxFrameMessageBytes};
  std::deque<std::vector<std::uint8_t>> queue_;
  MessageFn on_message_;
  CloseFn on_close_;
};

// Connects `socket` to `url` asynchronously; `done` gets Ok or the error, once.
void AsyncConnectSocket(asio::io_context& io, tcp::socket& socket, const ClientUrl& url,
                        std::chrono::milliseconds timeout, std::function<void(Status)> done) {
  beast::error_code ec;
  tcp::resolver resolver(io);
  const auto endpoints = resolver.resolve(url.host, url.port, ec);
  if (ec)
    return asio::post(io, [done, url, ec] {
      done(IoError("cannot resolve " + url.host + ":" + url.port + ": " + ec.message()));
    });
  auto timer = std::make_shared<asio::steady_timer>(io, timeout);
  auto finished = std::make_shared<bool>(false);
  timer->async_wait([&socket, finished](beast::error_code e) {
    if (!e && !*finished) {
      beast::error_code ignored;
      socket.close(ignored);
    }
  });
  asio::async_connect(
      socket, endpoints,
      [&socket, timer, finished, url, done = std::move(done)](beast::error_code e,
                                                              const tcp::endpoint&) {
        *finished = true;
        timer->cancel();
        if (e) {
          const std::string why =
              e == asio::error::operation_aborted || e == asio::error::bad_descriptor ? "timed out"
                                                                                      : e.message();
          return done(IoError("cannot connect to " + url.host + ":" + url.port + ": " + why));
        }
        beast::error_code ignored;
        socket.set_option(tcp::no_delay(true), ignored);
        done(Status::Ok());
      });
}

}  // namespace

void ClientTransport::AsyncConnect(asio::io_context& io, const ClientUrl& url,
                                   std::chrono::milliseconds timeout, ConnectFn done) {
  if (url.websocket) {
    auto c = std::make_shared<WsClient>(io);
    AsyncConnectSocket(io, c->socket(), url, timeout,
                       [c, url, done = std::move(done)](Status st) mutable {
                         if (!st.ok()) return done(std::move(st));
                         c->AsyncUpgrade(url, [c, done = std::move(done)](Status up) {
                           if (!up.ok()) return done(std::move(up));
                           done(std::shared_ptr<ClientTransport>(c));
                         });
                       });
    return;
  }
  auto c = std::make_shared<TcpClient>(io);
  AsyncConnectSocket(io, c->socket(), url, timeout, [c, done = std::move(done)](Status st) {
    if (!st.ok()) return done(std::move(st));
    done(std::shared_ptr<ClientTransport>(c));
  });
}

StatusOr<std::shared_ptr<ClientTransport>> ClientTransport::Connect(
    asio::io_context& io, const ClientUrl& url, std::chrono::milliseconds timeout) {
  if (url.websocket) {
    auto c = std::make_shared<WsClient>(io);
    HANDCAST_RETURN_IF_ERROR(c->Open(io, url, timeout));
    return std::shared_ptr<ClientTransport>(c);
  }
  auto c = std::make_shared<TcpClient>(io);
  HANDCAST_RETURN_IF_ERROR(c->Open(io, url, timeout));
  return std::shared_ptr<ClientTransport>(c);
}

}  // namespace handcast
