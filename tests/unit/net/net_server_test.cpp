// The network layer on loopback, with real sockets: WebSocket and TCP echo through the hooks,
// the handshake rules, HTTP routes and static files, and a stalled viewer that is dropped while
// a healthy one keeps receiving.
#include "net/net_server.h"

#include <gtest/gtest.h>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <thread>

namespace handcast {
namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace asio = boost::asio;
using tcp = asio::ip::tcp;

// Test framing for TCP: a 4-byte little-endian length, then the bytes.
StatusOr<std::size_t> LengthPrefixed(std::span<const std::uint8_t> b) {
  if (b.size() < 4) return std::size_t{0};
  const std::uint32_t n =
      b[0] | (b[1] << 8) | (b[2] << 16) | (static_cast<std::uint32_t>(b[3]) << 24);
  if (n > 1000000) return InvalidArgument("length " + std::to_string(n) + " too large");
  return b.size() >= 4 + n ? std::size_t{4 + n} : std::size_t{0};
}

struct Recorder {
  std::mutex mu;
  std::condition_variable cv;
  std::vector<ConnectionPtr> open;
  std::vector<std::string> closed;
  void Open(const ConnectionPtr& c) {
    std::lock_guard l(mu);
    open.push_back(c);
    cv.notify_all();
  }
  void Close(std::string_view why) {
    std::lock_guard l(mu);
    closed.emplace_back(why);
    cv.notify_all();
  }
  template <class Pred>
  bool WaitFor(Pred p, int ms = 5000) {
    std::unique_lock l(mu);
    return cv.wait_for(l, std::chrono::milliseconds(ms), p);
  }
};

class NetServerTest : public ::testing::Test {
 protected:
  void StartServer(NetOptions o = {}) {
    o.http_port = 0;
    o.tcp_port = 0;
    NetHooks h;
    h.on_open = [this](const ConnectionPtr& c) { rec_.Open(c); };
    h.on_close = [this](const ConnectionPtr&, std::string_view why) { rec_.Close(why); };
    h.on_message = [](const ConnectionPtr& c, std::span<const std::uint8_t> b) {  // echo
      c->SendControl(std::make_shared<const std::vector<std::uint8_t>>(b.begin(), b.end()));
    };
    h.tcp_message_length = LengthPrefixed;
    h.error_message = [](const Status& s) {
      const std::string m = "ERR " + s.message();
      return std::make_shared<const std::vector<std::uint8_t>>(m.begin(), m.end());
    };
    h.http = [](const HttpRequestInfo& r) {
      HttpReply reply;
      if (r.target == "/healthz") reply = {200, "text/plain", "ok\n"};
      return reply;
    };
    auto s = NetServer::Start(o, std::move(h));
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    server_ = std::move(s).value();
  }

  websocket::stream<tcp::socket> ConnectWs(const char* subprotocol = "handcast.v1") {
    websocket::stream<tcp::socket> ws(ioc_);
    ws.next_layer().connect({asio::ip::make_address("127.0.0.1"), server_->http_port()});
    ws.set_option(websocket::stream_base::decorator([subprotocol](websocket::request_type& req) {
      req.set(http::field::sec_websocket_protocol, subprotocol);
    }));
    ws.handshake("127.0.0.1", "/ws");
    ws.binary(true);
    return ws;
  }

  http::response<http::string_body> Get(const std::string& target) {
    tcp::socket s(ioc_);
    s.connect({asio::ip::make_address("127.0.0.1"), server_->http_port()});
    http::request<http::string_body> req(http::verb::get, target, 11);
    req.set(http::field::host, "127.0.0.1");
    http::write(s, req);
    beast::flat_buffer buf;
    http::response<http::string_body> res;
    http::read(s, buf, res);
    return res;
  }

  asio::io_context ioc_;
  Recorder rec_;
  std::unique_ptr<NetServer> server_;
};

TEST_F(NetServerTest, WebSocketAndTcpEchoThroughTheHooks) {
  StartServer();
  auto ws = ConnectWs();
  const std::vector<std::uint8_t> msg = {1, 2, 3, 4, 5};
  ws.write(asio::buffer(msg));
  beast::flat_buffer buf;
  ws.read(buf);
  EXPECT_EQ(beast::buffers_to_string(buf.data()), std::string("\x01\x02\x03\x04\x05"));

  tcp::socket t(ioc_);
  t.connect({asio::ip::make_address("127.0.0.1"), server_->tcp_port()});
  // Two messages in one write, then one split across writes: framing handles both.
  const std::vector<std::uint8_t> two = {2, 0, 0, 0, 'h', 'i', 3, 0, 0, 0, 'a', 'b', 'c'};
  asio::write(t, asio::buffer(two));
  asio::write(t, asio::buffer(std::vector<std::uint8_t>{1, 0, 0}));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  asio::write(t, asio::buffer(std::vector<std::uint8_t>{0, 'z'}));
  std::vector<std::uint8_t> got(3 * 4 + 2 + 3 + 1);
  asio::read(t, asio::buffer(got));  // the echo returns each whole message, prefix included
  EXPECT_EQ(std::string(got.begin(), got.end()),
            std::string("\x02\0\0\0hi\x03\0\0\0abc\x01\0\0\0z", 18));
  EXPECT_TRUE(rec_.WaitFor([&] { return rec_.open.size() == 2; }));
  EXPECT_EQ(server_->connection_count(), 2u);
}

TEST_F(NetServerTest, WebSocketNeedsTheVersionedSubprotocolAndAnAllowedOrigin) {
  StartServer();
  EXPECT_THROW(ConnectWs("handcast.v0"), beast::system_error);
  websocket::stream<tcp::socket> ws(ioc_);
  ws.next_layer().connect({asio::ip::make_address("127.0.0.1"), server_->http_port()});
  ws.set_option(websocket::stream_base::decorator([](websocket::request_type& req) {
    req.set(http::field::sec_websocket_protocol, "handcast.v1");
    req.set(http::field::origin, "http://evil.example");
  }));
  EXPECT_THROW(ws.handshake("127.0.0.1", "/ws"), beast::system_error);
  EXPECT_EQ(rec_.open.size(), 0u);
}

TEST_F(NetServerTest, ListedOriginsAreAllowedBesideTheServersOwn) {
  NetOptions o;
  o.allowed_origins = {"http://127.0.0.1:1234"};
  StartServer(o);
  auto handshake = [&](const std::string& origin) {
    websocket::stream<tcp::socket> ws(ioc_);
    ws.next_layer().connect({asio::ip::make_address("127.0.0.1"), server_->http_port()});
    ws.set_option(websocket::stream_base::decorator([origin](websocket::request_type& req) {
      req.set(http::field::sec_websocket_protocol, "handcast.v1");
      req.set(http::field::origin, origin);
    }));
    try {
      ws.handshake("127.0.0.1", "/ws");
      return true;
    } catch (const beast::system_error&) {
      return false;
    }
  };
  EXPECT_TRUE(handshake("http://127.0.0.1:1234"));
  EXPECT_TRUE(handshake("http://127.0.0.1:" + std::to_string(server_->http_port())));
  EXPECT_FALSE(handshake("http://127.0.0.1:1235"));
  EXPECT_FALSE(handshake("http://evil.example"));
}

TEST_F(NetServerTest, HttpRoutesStaticFilesAndNoTraversal) {
  const auto root = std::filesystem::temp_directory_path() / "handcast-static";
  std::filesystem::create_directories(root / "js");
  std::ofstream(root / "index.html") << "<h1>viewer</h1>";
  std::ofstream(root / "js" / "app.js") << "console.log(1)";
  std::ofstream(root.parent_path() / "handcast-secret.txt") << "secret";
  NetOptions o;
  o.static_root = root.string();
  StartServer(o);
  EXPECT_EQ(Get("/healthz").body(), "ok\n");
  auto index = Get("/");
  EXPECT_EQ(index.result(), http::status::ok);
  EXPECT_EQ(index.body(), "<h1>viewer</h1>");
  EXPECT_EQ(Get("/js/app.js")[http::field::content_type], "text/javascript; charset=utf-8");
  for (const char* bad :
       {"/../handcast-secret.txt", "/js/../../handcast-secret.txt", "/%2e%2e/handcast-secret.txt",
        "/js/..%2f..%2fhandcast-secret.txt", "/nope.html"}) {
    auto r = Get(bad);
    EXPECT_EQ(r.result(), http::status::not_found) << bad;
    EXPECT_EQ(r.body().find("secret"), std::string::npos) << bad;
  }
  EXPECT_EQ(ResolveStaticPath(root.string(), "/../handcast-secret.txt"), "");
  EXPECT_NE(ResolveStaticPath(root.string(), "/js/app.js?v=2"), "");
}

TEST_F(NetServerTest, SlowlorisHttpClientIsCutOff) {
  NetOptions o;
  o.http_timeout = std::chrono::milliseconds(300);
  StartServer(o);
  tcp::socket s(ioc_);
  s.connect({asio::ip::make_address("127.0.0.1"), server_->http_port()});
  asio::write(s, asio::buffer(std::string("GET / HTTP/1.1\r\nHost: x\r\n")));  // never finishes
  std::array<char, 64> buf;
  beast::error_code ec;
  const auto start = std::chrono::steady_clock::now();
  s.read_some(asio::buffer(buf), ec);  // the server closes
  EXPECT_TRUE(ec == asio::error::eof || ec == asio::error::connection_reset) << ec.message();
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(3));
}

TEST_F(NetServerTest, OversizeTcpMessageGetsAnErrorThenClose) {
  StartServer();
  tcp::socket t(ioc_);
  t.connect({asio::ip::make_address("127.0.0.1"), server_->tcp_port()});
  asio::write(t, asio::buffer(std::vector<std::uint8_t>{0xff, 0xff, 0xff, 0x7f}));
  std::string got;
  beast::error_code ec;
  std::array<char, 256> buf;
  for (;;) {
    const std::size_t n = t.read_some(asio::buffer(buf), ec);
    if (ec) break;
    got.append(buf.data(), n);
  }
  EXPECT_NE(got.find("ERR length"), std::string::npos) << got;
  EXPECT_TRUE(rec_.WaitFor([&] { return !rec_.closed.empty(); }));
}

TEST_F(NetServerTest, StalledViewerIsDroppedWhileAHealthyOneKeepsUp) {
  NetOptions o;
  o.stall_timeout = std::chrono::milliseconds(400);
  o.max_frames_per_stream = 2;
  StartServer(o);
  tcp::socket stalled(ioc_), healthy(ioc_);
  stalled.connect({asio::ip::make_address("127.0.0.1"), server_->tcp_port()});
  stalled.set_option(asio::socket_base::receive_buffer_size(4096));
  healthy.connect({asio::ip::make_address("127.0.0.1"), server_->tcp_port()});
  ASSERT_TRUE(rec_.WaitFor([&] { return rec_.open.size() == 2; }));
  std::vector<ConnectionPtr> conns;
  {
    std::lock_guard l(rec_.mu);
    conns = rec_.open;
  }
  // 1 MB frames at ~100 Hz for 2 s: the stalled socket's buffers fill, its write stalls.
  std::atomic<bool> reading{true};
  std::atomic<std::size_t> healthy_bytes{0};
  std::thread reader([&] {
    std::vector<char> buf(1 << 16);
    beast::error_code ec;
    while (reading) {
      const std::size_t n = healthy.read_some(asio::buffer(buf), ec);
      if (ec) break;
      healthy_bytes += n;
    }
  });
  auto frame = std::make_shared<const std::vector<std::uint8_t>>(1 << 20, 0xab);
  for (int i = 0; i < 200; ++i) {
    for (auto& c : conns) c->SendFrame({1, false, frame});
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_TRUE(rec_.WaitFor([&] {
    for (auto& r : rec_.closed)
      if (r.find("stalled") != std::string::npos) return true;
    return false;
  }));
  EXPECT_EQ(server_->connection_count(), 1u);              // the healthy one stays
  EXPECT_GT(healthy_bytes.load(), std::size_t{50} << 20);  // and received most frames
  EXPECT_GT(conns[0]->stats().frames_dropped + conns[1]->stats().frames_dropped, 0u);
  reading = false;
  beast::error_code ignored;
  healthy.shutdown(tcp::socket::shutdown_both, ignored);  // wakes the reader; close after join
  reader.join();
  healthy.close(ignored);
}

TEST_F(NetServerTest, ConnectionsPerAddressAreLimited) {
  NetOptions o;
  o.max_connections_per_address = 2;
  StartServer(o);
  std::vector<tcp::socket> socks;
  for (int i = 0; i < 3; ++i) {
    socks.emplace_back(ioc_);
    socks.back().connect({asio::ip::make_address("127.0.0.1"), server_->tcp_port()});
  }
  ASSERT_TRUE(rec_.WaitFor([&] { return rec_.open.size() == 2; }));
  std::array<char, 8> buf;
  beast::error_code ec;
  socks[2].read_some(asio::buffer(buf), ec);  // refused: closed at once
  EXPECT_TRUE(ec == asio::error::eof || ec == asio::error::connection_reset) << ec.message();
}

TEST_F(NetServerTest, StopSendsCloseFramesToWebSocketClients) {
  StartServer();
  auto ws = ConnectWs();
  ASSERT_TRUE(rec_.WaitFor([&] { return rec_.open.size() == 1; }));
  std::thread stopper([&] { server_->Stop(); });
  beast::flat_buffer buf;
  beast::error_code ec;
  ws.read(buf, ec);
  EXPECT_EQ(ec, websocket::error::closed) << ec.message();
  stopper.join();
}

}  // namespace
}  // namespace handcast
