// handcast-load as a user runs it: against the real server (the builtin finger stream, so no
// npm assets are needed), over WebSocket and TCP, with its JSON and its report; and against bad
// targets, which must end with a message and a non-zero exit, not a hang.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "support/server_process.h"

namespace {

using handcast::testing::ServerProcess;
using handcast::testing::Shell;
using handcast::testing::TempPath;

const std::string kSource = HANDCAST_SOURCE_DIR;

std::string Load(const std::string& args) {
  return std::string(HANDCAST_LOAD_BIN) + " --quiet " + args;
}

nlohmann::json ReadJson(const std::string& path) {
  return nlohmann::json::parse(handcast::testing::ReadText(path), nullptr, false);
}

// A config with the builtin finger only (fast to start, no assets).
std::string FingerConfig() {
  const std::string path = TempPath("load-finger.json");
  const nlohmann::json config = {{"format", "handcast-server"},
                                 {"version", 1},
                                 {"security", {{"max_connections_per_address", 1024}}},
                                 {"streams",
                                  {{{"name", "finger"},
                                    {"rig", "builtin:finger"},
                                    {"source", {{"type", "flex-cycle"}, {"seconds", 2}}},
                                    {"lods", {0, 1}},
                                    {"rate_hz", 60}}}}};
  std::ofstream(path) << config.dump(1);
  return path;
}

void ExpectSummaryFields(const nlohmann::json& j, int viewers) {
  ASSERT_TRUE(j.is_object());
  for (const char* k : {"viewers", "seconds", "frames_received", "frames_dropped", "errors",
                        "latency_ms", "fps_per_viewer", "bytes_per_second"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["viewers"], viewers);
  EXPECT_EQ(j["errors"], 0);
  for (const char* k : {"p50", "p90", "p99", "p999", "max"})
    EXPECT_TRUE(j["latency_ms"].contains(k)) << k;
  EXPECT_GT(j["latency_ms"]["p50"].get<double>(), 0.0);
  EXPECT_LE(j["latency_ms"]["p50"].get<double>(), j["latency_ms"]["p99"].get<double>());
  EXPECT_LE(j["latency_ms"]["p99"].get<double>(), j["latency_ms"]["max"].get<double>());
  EXPECT_GT(j["bytes_per_second"].get<double>(), 0.0);
  // Every viewer gets frames at a real rate; half the stream's 60 Hz is the function check
  // (speed is measured in benchmarks, not asserted on a shared machine).
  EXPECT_GT(j["fps_per_viewer"]["min"].get<double>(), 30.0);
  EXPECT_GT(j["frames_decoded"].get<std::uint64_t>(), 0u);
  EXPECT_EQ(j["decode_failures"], 0);
  EXPECT_GT(j["vertices"].get<std::uint64_t>(), 0u);
}

TEST(Load, ManyViewersOverWebSocketAndTcpWithJsonAndReport) {
  ServerProcess server("--config " + FingerConfig());
  ASSERT_TRUE(server.up()) << server.output;
  for (const std::string& url : {server.ws(), server.tcp()}) {
    const std::string json = TempPath("load.json"), report = TempPath("load.html");
    std::filesystem::remove(json);
    std::filesystem::remove(report);
    const auto r =
        Shell(Load("--url " + url + " --stream finger --viewers 20 --seconds 2 --lod 1 --json " +
                   json + " --report " + report + " --server-pid " + std::to_string(server.pid())));
    ASSERT_EQ(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find("20 viewers"), std::string::npos) << r.output;
    const auto j = ReadJson(json);
    ExpectSummaryFields(j, 20);
    EXPECT_EQ(j["transport"], url.rfind("ws", 0) == 0 ? "websocket" : "tcp");
    EXPECT_GT(j["cpu_percent"]["server"].get<double>(), 0.0);
    const std::string html = handcast::testing::ReadText(report);
    EXPECT_NE(html.find("capture → received"), std::string::npos);
    if (Shell("command -v gnuplot").exit_code == 0) {
      EXPECT_NE(html.find("<svg"), std::string::npos)
          << "gnuplot is installed but the report has no plot";
    }
  }
}

TEST(Load, RampFindsWhereTheThresholdIsCrossed) {
  ServerProcess server("--config " + FingerConfig());
  ASSERT_TRUE(server.up()) << server.output;
  const std::string json = TempPath("ramp.json");
  // A threshold nobody can meet (1 µs): the first step does not hold and the ramp stops there.
  auto r = Shell(Load("--url " + server.ws() +
                      " --stream finger --viewers 30 --ramp 10 --step-seconds 1 --warmup 0.5"
                      " --threshold-ms 0.001 --json " +
                      json));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  auto j = ReadJson(json);
  ASSERT_TRUE(j.contains("ramp")) << j.dump();
  EXPECT_EQ(j["ramp"]["steps"].size(), 1u);
  EXPECT_EQ(j["ramp"]["capacity"], 0);
  EXPECT_FALSE(j["ramp"]["steps"][0]["held"].get<bool>());
  // A generous threshold, and no frame-rate condition (this shared machine may be busy): every
  // step holds, up to the most viewers asked for.
  r = Shell(Load("--url " + server.ws() +
                 " --stream finger --viewers 30 --ramp 10 --step-seconds 1 --warmup 0.5"
                 " --threshold-ms 100000 --fps-ratio 0 --json " +
                 json));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  j = ReadJson(json);
  ASSERT_EQ(j["ramp"]["steps"].size(), 3u) << j.dump();
  EXPECT_EQ(j["ramp"]["steps"][2]["viewers"], 30);
  EXPECT_EQ(j["ramp"]["capacity"], 30);
}

// A TCP viewer that only reads (no decoders, so handcast-load sends no PING of its own) answers
// the server's PINGs and is not taken for half-open when the 15 s idle timeout passes.
TEST(Load, TcpViewersThatOnlyReadOutliveTheIdleTimeout) {
  ServerProcess server("--config " + FingerConfig());
  ASSERT_TRUE(server.up()) << server.output;
  const std::string json = TempPath("idle.json");
  const auto r = Shell(
      Load("--url " + server.tcp() +
           " --stream finger --viewers 5 --decoders 0 --warmup 0 --seconds 18 --json " + json));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto j = ReadJson(json);
  EXPECT_EQ(j["viewers"], 5) << j.dump();
  EXPECT_EQ(j["errors"], 0) << j["errors_by_reason"].dump();
  EXPECT_GT(j["fps_per_viewer"]["min"].get<double>(), 30.0);
}

TEST(Load, BadTargetsEndWithAMessageNotAHang) {
  // No server: a port nothing listens on (the server's own, after it stopped).
  std::string dead_port;
  {
    ServerProcess server("--config " + FingerConfig());
    ASSERT_TRUE(server.up()) << server.output;
    dead_port = server.http_port;
    // Wrong stream.
    auto r = Shell(Load("--url " + server.ws() + " --stream nosuch --viewers 3 --seconds 1"));
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("no stream 'nosuch' on the server (it has: finger)"), std::string::npos)
        << r.output;
    // Level of detail it does not have.
    r = Shell(Load("--url " + server.tcp() + " --stream finger --lod 5 --viewers 1 --seconds 1"));
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("levels of detail 0..1"), std::string::npos) << r.output;
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto r =
      Shell(Load("--url ws://127.0.0.1:" + dead_port + " --stream finger --viewers 5 --seconds 1"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("cannot connect to 127.0.0.1:" + dead_port), std::string::npos)
      << r.output;
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(20));
  // Refused token: the server wants one for viewing.
  const std::string config = TempPath("load-token.json");
  nlohmann::json c = nlohmann::json::parse(handcast::testing::ReadText(FingerConfig()));
  c["security"]["token"] = "sesame";
  c["security"]["token_for_viewing"] = true;
  std::ofstream(config) << c.dump(1);
  ServerProcess guarded("--config " + config);
  ASSERT_TRUE(guarded.up()) << guarded.output;
  r = Shell(
      Load("--url " + guarded.ws() + " --stream finger --viewers 2 --seconds 1 --token wrong"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("not_authenticated"), std::string::npos) << r.output;
  r = Shell(
      Load("--url " + guarded.ws() + " --stream finger --viewers 2 --seconds 1 --token sesame"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  // Bad arguments: exit 2.
  r = Shell(Load("--url http://x --stream finger"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
}

}  // namespace
