// TLS on both ports (https/wss and tls://), as users meet it: certificates made in the test by
// `openssl` (make_test_certificates.sh), the real server and every real client. Each client
// over TLS on both ports; plain clients on the TLS ports refused with a reason while TLS viewers
// go on; TLS clients on plain ports refused cleanly; untrusted, wrong-host and expired
// certificates refused; a handshake that never finishes closed; the insecure bind refused; and
// SIGHUP loading a renewed certificate without dropping a connection.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <boost/asio.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "support/assets.h"
#include "support/server_process.h"
#include "test_client.h"

namespace {

using handcast::test::TestClient;
namespace protocol = handcast::protocol;
using Server = handcast::testing::ServerProcess;
using handcast::testing::Shell;
using Clock = std::chrono::steady_clock;

const std::string kSource = HANDCAST_SOURCE_DIR;
const std::string kFingerRig = kSource + "/configs/rigs/finger.json";

std::string Temp(const std::string& name) { return handcast::testing::TempPath(name); }

// The certificates, made once per test process.
const std::string& CertDir() {
  static const std::string dir = [] {
    const std::string d = Temp("certs");
    std::filesystem::create_directories(d);
    const auto made = Shell(kSource + "/tests/integration/make_test_certificates.sh " + d);
    EXPECT_EQ(made.exit_code, 0) << made.output;
    return d;
  }();
  return dir;
}
std::string Pem(const std::string& name) { return CertDir() + "/" + name; }
std::string Ca() { return Pem("ca.crt"); }

// The finger curling (replay, levels 0 and 1) and a live stream; TLS with certificate `cert`
// (and its key) unless it is empty.
std::string Config(const std::string& name, const std::string& cert, const std::string& key) {
  const std::string path = Temp(name + ".json");
  nlohmann::json doc = {
      {"format", "handcast-server"},
      {"version", 1},
      {"streams",
       {{{"name", "finger"},
         {"rig", kFingerRig},
         {"source", {{"type", "flex-cycle"}, {"seconds", 2}}},
         {"lods", {0, 1}}},
        {{"name", "live"}, {"rig", kFingerRig}, {"source", {{"type", "live"}}}, {"lods", {0}}}}}};
  if (!cert.empty()) doc["tls"] = {{"cert", cert}, {"key", key}, {"handshake_timeout_s", 1.0}};
  std::ofstream(path) << doc.dump(2);
  return path;
}
std::string TlsConfig(const std::string& cert_name) {
  return Config("tls-" + cert_name, Pem(cert_name + ".crt"), Pem(cert_name + ".key"));
}

std::string View(const std::string& url, const std::string& args) {
  return std::string(HANDCAST_VIEW_BIN) + " --url " + url + " " + args;
}

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in, nullptr, false);
}

bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// A TLS viewer of the finger at level 0, receiving.
std::unique_ptr<TestClient> Viewer(const std::string& url, std::string* why) {
  auto c = TestClient::Connect(url, protocol::kRoleViewer, why, "", TestClient::kViewerCapabilities,
                               Ca());
  if (!c) return nullptr;
  for (const auto& s : c->streams)
    if (s.name == "finger") c->Subscribe(s.stream_id, 0);
  if (!c->WaitFor([&] { return c->frames.size() >= 5; }, std::chrono::seconds(10))) {
    *why = "no frames";
    return nullptr;
  }
  return c;
}

// Still receiving: `n` more frames within 5 s, never closed.
::testing::AssertionResult KeepsReceiving(TestClient& c, std::size_t n = 20) {
  const std::size_t before = c.frames.size();
  if (!c.WaitFor([&] { return c.frames.size() >= before + n; }, std::chrono::seconds(5)))
    return ::testing::AssertionFailure() << "the TLS viewer stopped: " << c.frames.size() - before
                                         << " frames, closed '" << c.closed() << "'";
  return ::testing::AssertionSuccess();
}

// Connects to 127.0.0.1:`port`, sends `bytes`, and reads until the server closes (or `limit`).
struct RawResult {
  std::string received;
  double closed_after_s = -1;  // -1: still open at the limit
};
RawResult Raw(const std::string& port, const std::string& bytes,
              std::chrono::milliseconds limit = std::chrono::seconds(5)) {
  namespace asio = boost::asio;
  asio::io_context io;
  asio::ip::tcp::socket s(io);
  s.connect({asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(std::stoi(port))});
  const auto start = Clock::now();
  if (!bytes.empty()) asio::write(s, asio::buffer(bytes));
  RawResult r;
  std::array<char, 4096> buf;
  std::function<void()> read = [&] {
    s.async_read_some(asio::buffer(buf), [&](boost::system::error_code ec, std::size_t n) {
      if (ec) {
        r.closed_after_s = std::chrono::duration<double>(Clock::now() - start).count();
        return;
      }
      r.received.append(buf.data(), n);
      read();
    });
  };
  read();
  io.run_for(limit);
  return r;
}

// The serial number of the certificate a TLS port presents (openssl s_client).
std::string ServedSerial(const std::string& port) {
  return Shell("openssl s_client -connect 127.0.0.1:" + port +
               " </dev/null 2>/dev/null | openssl x509 -noout -serial")
      .output;
}
std::string FileSerial(const std::string& pem) {
  return Shell("openssl x509 -noout -serial -in " + pem).output;
}

TEST(Tls, EveryClientOverTlsOnBothPorts) {
  Server server("--config " + TlsConfig("server"));
  ASSERT_TRUE(server.up()) << server.output;
  ASSERT_TRUE(server.tls) << server.Output();
  // handcast-view: wss:// and tls:// by IP address, wss:// by DNS name (SNI, host name check).
  for (const std::string& url :
       {server.ws(), server.tcp(), "wss://localhost:" + server.http_port}) {
    const std::string json = Temp("tls-view.json");
    auto v =
        Shell(View(url, "--ca " + Ca() + " --stream finger --lod 1 --frames 30 --json " + json));
    ASSERT_EQ(v.exit_code, 0) << url << ": " << v.output;
    EXPECT_GE(ReadJson(json)["frames"].get<int>(), 30) << url;
  }
  // handcast-send over each port, seen by a viewer over the other.
  const std::string log = Temp("tls-curl.jsonl");
  {
    std::ofstream out(log);
    out << R"({"format": "handcast-log", "version": 1, "rig": "finger", "rate_hz": 60})"
        << "\n";
    for (int i = 0; i < 90; ++i)
      out << R"({"t": )" << i / 60.0 << R"(, "angles": {"index-finger-phalanx-intermediate": [)"
          << (i % 60) * 1.5 << ", 0, 0]}}\n";
  }
  for (const auto& [send_url, view_url] :
       {std::pair{server.ws(), server.tcp()}, std::pair{server.tcp(), server.ws()}}) {
    std::thread sender([&, send_url = send_url] {
      auto r = Shell(std::string(HANDCAST_SEND_BIN) + " --url " + send_url + " --ca " + Ca() +
                     " --stream live --log " + log + " --rig " + kFingerRig);
      EXPECT_EQ(r.exit_code, 0) << send_url << ": " << r.output;
    });
    const std::string json = Temp("tls-live.json");
    auto v = Shell(View(view_url, "--ca " + Ca() + " --stream live --seconds 1.2 --json " + json));
    sender.join();
    EXPECT_EQ(v.exit_code, 0) << v.output;
    EXPECT_GT(ReadJson(json)["frames"].get<int>(), 10) << send_url << " → " << view_url;
  }
  // handcast-load: a few viewers over each port.
  for (const std::string& url : {server.ws(), server.tcp()}) {
    const std::string json = Temp("tls-load.json");
    auto l = Shell(std::string(HANDCAST_LOAD_BIN) + " --url " + url + " --ca " + Ca() +
                   " --stream finger --viewers 8 --seconds 1 --warmup 0.3 --json " + json);
    ASSERT_EQ(l.exit_code, 0) << url << ": " << l.output;
    const auto s = ReadJson(json);
    EXPECT_EQ(s["viewers"], 8) << url;
    EXPECT_EQ(s["errors"], 0) << url;
  }
  // The tests' own client (the clients' transport) over both.
  for (const std::string& url : {server.ws(), server.tcp()}) {
    std::string why;
    auto c = Viewer(url, &why);
    ASSERT_TRUE(c) << url << ": " << why;
    EXPECT_TRUE(KeepsReceiving(*c));
  }
}

TEST(Tls, PlainClientsOnTlsPortsAreToldWhyAndTlsViewersGoOn) {
  Server server("--config " + TlsConfig("server"));
  ASSERT_TRUE(server.up()) << server.output;
  std::string why;
  auto ws_viewer = Viewer(server.ws(), &why);
  ASSERT_TRUE(ws_viewer) << why;
  auto tcp_viewer = Viewer(server.tcp(), &why);
  ASSERT_TRUE(tcp_viewer) << why;

  const std::string ws_plain = "ws://127.0.0.1:" + server.http_port,
                    tcp_plain = "tcp://127.0.0.1:" + server.tcp_port;
  auto ws = Shell(View(ws_plain, "--stream finger --frames 1"));
  EXPECT_NE(ws.exit_code, 0);
  EXPECT_TRUE(Contains(ws.output, "this port speaks TLS only")) << ws.output;
  auto tcp = Shell(View(tcp_plain, "--stream finger --frames 1"));
  EXPECT_NE(tcp.exit_code, 0);
  EXPECT_TRUE(Contains(tcp.output, "this port speaks TLS only")) << tcp.output;
  // Plain HTTP: a 400 in plain text, then the close.
  auto http = Raw(server.http_port, "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
  EXPECT_TRUE(Contains(http.received, "HTTP/1.1 400")) << http.received;
  EXPECT_TRUE(Contains(http.received, "https://")) << http.received;
  EXPECT_GE(http.closed_after_s, 0.0);
  // Garbage (neither TLS nor the protocol) on both ports: closed.
  for (const std::string& port : {server.http_port, server.tcp_port})
    EXPECT_GE(Raw(port, std::string(64, 'x')).closed_after_s, 0.0) << port;

  ws_viewer->Pump(std::chrono::milliseconds(1));
  EXPECT_TRUE(KeepsReceiving(*ws_viewer));
  EXPECT_TRUE(KeepsReceiving(*tcp_viewer));
  auto again = Viewer(server.ws(), &why);
  EXPECT_TRUE(again) << why;
}

TEST(Tls, TlsClientsOnPlainPortsAreRefusedCleanly) {
  Server server("--config " + Config("plain", "", ""));
  ASSERT_TRUE(server.up()) << server.output;
  for (const std::string& url :
       {"wss://127.0.0.1:" + server.http_port, "tls://127.0.0.1:" + server.tcp_port}) {
    auto v = Shell(View(url, "--ca " + Ca() + " --stream finger --frames 1"));
    EXPECT_NE(v.exit_code, 0) << url;
    EXPECT_TRUE(Contains(v.output, "does this port speak TLS?")) << url << ": " << v.output;
  }
  // A TLS record on the plain ports: closed, and plain viewers unharmed.
  for (const std::string& port : {server.http_port, server.tcp_port})
    EXPECT_GE(Raw(port, std::string("\x16\x03\x01\x00\x05hello", 10)).closed_after_s, 0.0) << port;
  for (const std::string& url : {server.ws(), server.tcp()}) {
    auto v = Shell(View(url, "--stream finger --frames 10"));
    EXPECT_EQ(v.exit_code, 0) << url << ": " << v.output;
  }
}

TEST(Tls, UntrustedWrongHostAndExpiredCertificatesAreRefused) {
  {
    Server server("--config " + TlsConfig("server"));
    ASSERT_TRUE(server.up()) << server.output;
    // The system's store does not know the test CA.
    auto v = Shell(View(server.ws(), "--stream finger --frames 1"));
    EXPECT_NE(v.exit_code, 0);
    EXPECT_TRUE(Contains(v.output, "is not trusted: unable to get local issuer certificate") &&
                Contains(v.output, "the system's certificate store"))
        << v.output;
    auto missing = Shell(View(server.tcp(), "--ca /nonexistent.pem --stream finger --frames 1"));
    EXPECT_NE(missing.exit_code, 0);
    EXPECT_TRUE(Contains(missing.output, "--ca: cannot read '/nonexistent.pem'")) << missing.output;
  }
  {
    Server server("--config " + TlsConfig("selfsigned"));
    ASSERT_TRUE(server.up()) << server.output;
    auto v = Shell(View(server.tcp(), "--ca " + Ca() + " --stream finger --frames 1"));
    EXPECT_NE(v.exit_code, 0);
    EXPECT_TRUE(Contains(v.output, "is not trusted: self-signed certificate")) << v.output;
  }
  {
    Server server("--config " + TlsConfig("elsewhere"));
    ASSERT_TRUE(server.up()) << server.output;
    auto ip = Shell(View(server.ws(), "--ca " + Ca() + " --stream finger --frames 1"));
    EXPECT_NE(ip.exit_code, 0);
    EXPECT_TRUE(Contains(ip.output, "is not trusted: IP address mismatch")) << ip.output;
    auto name = Shell(
        View("tls://localhost:" + server.tcp_port, "--ca " + Ca() + " --stream finger --frames 1"));
    EXPECT_NE(name.exit_code, 0);
    EXPECT_TRUE(Contains(name.output, "is not trusted: hostname mismatch")) << name.output;
  }
  // handcast-server will not start with an expired certificate...
  auto start = Shell(std::string(HANDCAST_SERVER_BIN) + " --port 0 --tcp-port 0 --config " +
                     TlsConfig("expired"));
  EXPECT_EQ(start.exit_code, 2);
  EXPECT_TRUE(Contains(start.output, "expired.crt' has expired")) << start.output;
  // ... so a server that does (openssl s_server) shows the clients refusing it.
  boost::asio::io_context io;
  boost::asio::ip::tcp::acceptor probe(io, {boost::asio::ip::make_address("127.0.0.1"), 0});
  const std::string port = std::to_string(probe.local_endpoint().port());
  probe.close();
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string cmd = "exec openssl s_server -quiet -accept 127.0.0.1:" + port + " -cert " +
                            Pem("expired.crt") + " -key " + Pem("expired.key") + " >/dev/null 2>&1";
    execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  std::string expired;
  for (int i = 0; i < 50; ++i) {
    expired =
        Shell(View("tls://127.0.0.1:" + port, "--ca " + Ca() + " --stream x --frames 1")).output;
    if (!Contains(expired, "cannot connect")) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  kill(pid, SIGKILL);
  waitpid(pid, nullptr, 0);
  EXPECT_TRUE(Contains(expired, "is not trusted: certificate has expired")) << expired;
}

TEST(Tls, AHandshakeThatNeverEndsIsClosed) {
  Server server("--config " + TlsConfig("server"));  // handshake_timeout_s 1
  ASSERT_TRUE(server.up()) << server.output;
  std::string why;
  auto viewer = Viewer(server.tcp(), &why);
  ASSERT_TRUE(viewer) << why;
  // Silent, and the first five bytes of a ClientHello record then silent, on both ports.
  for (const std::string& port : {server.http_port, server.tcp_port})
    for (const std::string& bytes : {std::string(), std::string("\x16\x03\x01\x02\x00", 5)}) {
      const auto r = Raw(port, bytes);
      EXPECT_GE(r.closed_after_s, 0.8) << port;
      EXPECT_LT(r.closed_after_s, 2.5) << port << " (-1: never closed)";
      viewer->Pump(std::chrono::milliseconds(200));
    }
  EXPECT_TRUE(KeepsReceiving(*viewer));
}

TEST(Tls, ListeningBeyondLoopbackWithoutTlsIsRefused) {
  const std::string plain = Config("plain-any", "", "");
  auto refused = Shell(std::string(HANDCAST_SERVER_BIN) +
                       " --bind 0.0.0.0 --port 0 --tcp-port 0 --config " + plain);
  EXPECT_EQ(refused.exit_code, 2);
  EXPECT_TRUE(Contains(refused.output, "refusing to listen on 0.0.0.0 without TLS") &&
              Contains(refused.output, "--allow-insecure"))
      << refused.output;
  Server insecure("--bind 0.0.0.0 --allow-insecure --config " + plain);
  EXPECT_TRUE(insecure.up()) << insecure.output;
  Server secure("--bind 0.0.0.0 --tls-cert " + Pem("server.crt") + " --tls-key " +
                Pem("server.key") + " --config " + plain);
  ASSERT_TRUE(secure.up()) << secure.output;
  EXPECT_TRUE(secure.tls);
  // Half a TLS configuration is an error, not plain text.
  auto half = Shell(std::string(HANDCAST_SERVER_BIN) + " --port 0 --tcp-port 0 --tls-cert " +
                    Pem("server.crt") + " --config " + plain);
  EXPECT_EQ(half.exit_code, 2);
  EXPECT_TRUE(Contains(half.output, "--tls-cert and --tls-key go together")) << half.output;
}

TEST(Tls, BadTlsSettingsFailAtStartNamingTheFile) {
  const std::string server = std::string(HANDCAST_SERVER_BIN) + " --port 0 --tcp-port 0 --config ";
  for (const auto& [cert, key, says] :
       std::vector<std::tuple<std::string, std::string, std::string>>{
           {Pem("server.crt"), Pem("elsewhere.key"),
            "elsewhere.key' is not the key of the certificate"},
           {"/nonexistent.crt", Pem("server.key"), "tls.cert: cannot read '/nonexistent.crt'"},
           {Pem("server.key"), Pem("server.key"), "tls.cert '" + Pem("server.key") + "'"},
           {Pem("server.crt"), "", "both \"cert\" and \"key\""}}) {
    const auto r = Shell(server + Config("bad-tls", cert, key));
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_TRUE(Contains(r.output, says)) << says << "\n" << r.output;
  }
}

TEST(Tls, SighupLoadsARenewedCertificateWithoutDroppingConnections) {
  const std::string cert = Temp("reload.crt"), key = Temp("reload.key");
  std::filesystem::copy_file(Pem("server.crt"), cert,
                             std::filesystem::copy_options::overwrite_existing);
  std::filesystem::copy_file(Pem("server.key"), key,
                             std::filesystem::copy_options::overwrite_existing);
  Server server("--config " + Config("reload", cert, key));
  ASSERT_TRUE(server.up()) << server.output;
  std::string why;
  auto ws_viewer = Viewer(server.ws(), &why);
  ASSERT_TRUE(ws_viewer) << why;
  auto tcp_viewer = Viewer(server.tcp(), &why);
  ASSERT_TRUE(tcp_viewer) << why;
  ASSERT_EQ(ServedSerial(server.tcp_port), FileSerial(Pem("server.crt")));

  std::filesystem::copy_file(Pem("renewed.crt"), cert,
                             std::filesystem::copy_options::overwrite_existing);
  std::filesystem::copy_file(Pem("renewed.key"), key,
                             std::filesystem::copy_options::overwrite_existing);
  ASSERT_EQ(kill(server.pid(), SIGHUP), 0);
  ws_viewer->WaitFor([&] { return Contains(server.Output(), "tls: reloaded"); },
                     std::chrono::seconds(5));
  ASSERT_TRUE(Contains(server.Output(), "tls: reloaded")) << server.Output();
  EXPECT_EQ(ServedSerial(server.tcp_port), FileSerial(Pem("renewed.crt")));
  EXPECT_EQ(ServedSerial(server.http_port), FileSerial(Pem("renewed.crt")));
  EXPECT_TRUE(KeepsReceiving(*ws_viewer));
  EXPECT_TRUE(KeepsReceiving(*tcp_viewer));

  // A broken renewal: the server says so and keeps the certificate it has.
  std::ofstream(cert) << "not a certificate\n";
  ASSERT_EQ(kill(server.pid(), SIGHUP), 0);
  ws_viewer->WaitFor([&] { return Contains(server.Output(), "TLS reload failed"); },
                     std::chrono::seconds(5));
  EXPECT_TRUE(Contains(server.Output(), "TLS reload failed, the old certificate stays"))
      << server.Output();
  EXPECT_EQ(ServedSerial(server.tcp_port), FileSerial(Pem("renewed.crt")));
  EXPECT_TRUE(KeepsReceiving(*ws_viewer));
  auto fresh = Viewer(server.ws(), &why);
  EXPECT_TRUE(fresh) << why;
}

}  // namespace

namespace {

// Frames of many TLS records (the WebXR hand subdivided twice: keyframes and updates over
// 16 KB) on both ports, to viewers that stop reading for a while: the server's TLS stream
// (server/net/tls_stream.h) writes them across records and waits when the socket is full, and
// every frame still decodes when the viewers read again.
TEST(Tls, FramesOfManyRecordsToViewersThatStopReading) {
  const std::string recording =
      kSource + "/node_modules/leapjs-plugins/main/transform/finger-tap-54fps.json.lz";
  HANDCAST_REQUIRE_ASSET(std::filesystem::exists(recording),
                         "the Leap recording (npm install: leapjs-plugins)");
  const std::string path = Temp("tls-hand.json");
  const nlohmann::json doc = {{"format", "handcast-server"},
                              {"version", 1},
                              {"tls", {{"cert", Pem("server.crt")}, {"key", Pem("server.key")}}},
                              {"streams",
                               {{{"name", "hand"},
                                 {"rig", kSource + "/configs/rigs/webxr-right.json"},
                                 {"source", {{"type", "leap"}, {"path", recording}}},
                                 {"loop", true},
                                 {"lods", {2}}}}}};
  std::ofstream(path) << doc.dump(2);
  Server server("--config " + path);
  ASSERT_TRUE(server.up()) << server.output;
  std::vector<std::unique_ptr<TestClient>> viewers;
  for (const std::string& url :
       {"wss://127.0.0.1:" + server.http_port, "tls://127.0.0.1:" + server.tcp_port}) {
    std::string why;
    auto c = TestClient::Connect(url, protocol::kRoleViewer, &why, "",
                                 TestClient::kViewerCapabilities, Ca());
    ASSERT_TRUE(c) << url << ": " << why;
    c->Subscribe(c->StreamId("hand"), 0);  // the one level: subdivision level 2
    viewers.push_back(std::move(c));
  }
  for (auto& c : viewers) {
    ASSERT_TRUE(c->WaitFor([&] { return c->frames.size() >= 10; }, std::chrono::seconds(20)))
        << c->closed() << server.Output();
    EXPECT_TRUE(c->frames.front().header.keyframe);
  }
  std::this_thread::sleep_for(std::chrono::seconds(2));  // neither reads: the sockets fill
  for (auto& c : viewers) {
    const std::size_t before = c->frames.size();
    EXPECT_TRUE(
        c->WaitFor([&] { return c->frames.size() >= before + 30; }, std::chrono::seconds(20)))
        << c->closed() << server.Output();
    EXPECT_EQ(c->closed(), "");
    std::size_t decoded = 0;
    for (const auto& f : c->frames) decoded += f.decoded ? 1 : 0;
    EXPECT_EQ(decoded, c->frames.size()) << "every frame decodes";
    EXPECT_FALSE(c->frames.back().positions_m.empty());
  }
}

}  // namespace
