// The real handcast-server binary on ephemeral ports, driven by the real clients, as a user runs
// them: view over WebSocket and TCP, a keyframe dumped and decoded by Google's draco_decoder,
// live publishing with handcast-send, bad input answered with errors while others keep
// receiving, and SIGTERM ending the server cleanly.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <boost/asio.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>
#include <regex>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "pose/joint_poses.h"
#include "rig/rig_config.h"
#include "support/assets.h"
#include "support/iwer_hand_poses.h"
#include "support/server_process.h"
#include "test_client.h"

namespace {

using handcast::test::TestClient;
namespace protocol = handcast::protocol;

const std::string kSource = HANDCAST_SOURCE_DIR;

using Result = handcast::testing::ShellResult;
using Server = handcast::testing::ServerProcess;
using handcast::testing::Shell;
std::string Temp(const std::string& name) { return handcast::testing::TempPath(name); }

std::string View(const std::string& args) { return std::string(HANDCAST_VIEW_BIN) + " " + args; }

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in, nullptr, false);
}

bool HandInstalled() {
  return std::filesystem::exists(
      kSource + "/node_modules/leapjs-plugins/main/transform/finger-tap-54fps.json.lz");
}

TEST(Server, DefaultDemoStreamsTheHandOverWebSocketAndTcp) {
  HANDCAST_REQUIRE_ASSET(HandInstalled(), "run scripts/setup.sh");
  Server server("");
  ASSERT_TRUE(server.up()) << server.output;
  const std::string ws_json = Temp("ws.json"), tcp_json = Temp("tcp.json");
  auto ws =
      Shell(View("--url " + server.ws() + " --stream hand --lod 1 --frames 90 --json " + ws_json));
  ASSERT_EQ(ws.exit_code, 0) << ws.output;
  auto tcp = Shell(
      View("--url " + server.tcp() + " --stream finger --lod 2 --frames 90 --json " + tcp_json));
  ASSERT_EQ(tcp.exit_code, 0) << tcp.output;
  const auto a = ReadJson(ws_json), b = ReadJson(tcp_json);
  EXPECT_EQ(a["frames"], 90);
  EXPECT_EQ(a["vertices"], 4630);  // the WebXR hand, welded, one Loop level
  EXPECT_GE(a["keyframes"], 1);
  EXPECT_EQ(b["frames"], 90);
  EXPECT_EQ(b["vertices"], 22274);  // the builtin finger at level 2
  // Functional checks, not speed targets (those are in the benchmarks): a 60 Hz stream is
  // received at better than half its rate, and frames arrive while they are fresh.
  EXPECT_GT(a["fps"].get<double>(), 30.0);
  EXPECT_LT(a["latency_ms"]["p50"].get<double>(), 200.0);
  EXPECT_EQ(server.Terminate(), 0) << server.Output();
}

TEST(Server, DumpedKeyframeDecodesWithDracoDecoder) {
  HANDCAST_REQUIRE_ASSET(HandInstalled(), "run scripts/setup.sh");
  HANDCAST_REQUIRE_ASSET(Shell("command -v draco_decoder").exit_code == 0,
                         "draco_decoder not installed");
  Server server("");
  ASSERT_TRUE(server.up()) << server.output;
  const std::string dir = Temp("dump");
  std::filesystem::remove_all(dir);
  auto v = Shell(View("--url " + server.ws() + " --stream hand --lod 2 --frames 30 --dump " + dir));
  ASSERT_EQ(v.exit_code, 0) << v.output;
  std::string drc;
  int plys = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() == ".drc") drc = e.path().string();
    if (e.path().extension() == ".ply") ++plys;
  }
  ASSERT_FALSE(drc.empty());
  EXPECT_EQ(plys, 2);  // first and last frame
  auto d = Shell("draco_decoder -i " + drc + " -o " + dir + "/decoded.ply");
  ASSERT_EQ(d.exit_code, 0) << d.output;
  std::ifstream in(dir + "/decoded.ply", std::ios::binary);
  std::string header;
  std::getline(in, header, '\0');
  EXPECT_NE(header.find("element vertex 18514"), std::string::npos) << header.substr(0, 200);
}

// Issue 13: a Leap replay's clamps are told (logged at load, with the count) and, with
// clamp_to_limits off, the recording is refused as an angle sample outside the limits is.
TEST(Server, LeapReplayClampsAreToldOrRefused) {
  HANDCAST_REQUIRE_ASSET(HandInstalled(), "run scripts/setup.sh");
  for (bool clamp : {true, false}) {
    const std::string config = Temp(clamp ? "leap-clamp.json" : "leap-strict.json");
    std::ofstream(config)
        << R"({"format": "handcast-server", "version": 1, "clamp_to_limits": )"
        << (clamp ? "true" : "false") << R"(, "streams": [{"name": "hand", "rig": ")" << kSource
        << R"(/configs/rigs/webxr-right.json", "source": {"type": "leap", "path": ")" << kSource
        << R"(/node_modules/leapjs-plugins/main/transform/finger-tap-54fps.json.lz"}, "lods": [0]}]})";
    Server server("--config " + config);
    if (clamp) {
      ASSERT_TRUE(server.up()) << server.output;
    } else {
      ASSERT_FALSE(server.up());
      EXPECT_NE(server.output.find("stream 'hand'"), std::string::npos) << server.output;
      EXPECT_NE(server.output.find("outside rig 'webxr-right''s limits (clamp_to_limits is false)"),
                std::string::npos)
          << server.output;
    }
  }
}

TEST(Server, LivePublishReachesViewers) {
  const std::string config = Temp("live.json");
  std::ofstream(config)
      << R"({"format": "handcast-server", "version": 1,
    "streams": [{"name": "live", "rig": ")"
      << kSource << R"(/configs/rigs/finger.json", "source": {"type": "live"}, "lods": [0]}]})";
  Server server("--config " + config);
  ASSERT_TRUE(server.up()) << server.output;
  // A log of the finger curling, 2 s at 60 Hz.
  const std::string log = Temp("curl.jsonl");
  {
    std::ofstream out(log);
    out << R"({"format": "handcast-log", "version": 1, "rig": "finger", "rate_hz": 60})"
        << "\n";
    for (int i = 0; i < 120; ++i)
      out << R"({"t": )" << i / 60.0 << R"(, "angles": {"index-finger-phalanx-intermediate": [)"
          << (i % 60) * 1.5 << ", 0, 0]}}\n";
  }
  std::thread sender([&] {
    auto r =
        Shell(std::string(HANDCAST_SEND_BIN) + " --url " + server.tcp() + " --stream live --log " +
              log + " --rig " + kSource + "/configs/rigs/finger.json");
    EXPECT_EQ(r.exit_code, 0) << r.output;
  });
  const std::string json = Temp("live-view.json");
  auto v = Shell(View("--url " + server.ws() + " --stream live --seconds 1.5 --json " + json));
  sender.join();
  EXPECT_EQ(v.exit_code, 0) << v.output;
  const auto s = ReadJson(json);
  EXPECT_GT(s["frames"].get<int>(), 30) << v.output;
  EXPECT_EQ(s["vertices"], 1394);
  // Publishing to a stream the server does not have ends with a clear message.
  auto bad =
      Shell(std::string(HANDCAST_SEND_BIN) + " --url " + server.ws() + " --stream nope --log " +
            log + " --rig " + kSource + "/configs/rigs/finger.json");
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.output.find("no stream 'nope'"), std::string::npos) << bad.output;
}

std::string RawTcp(const std::string& port, const std::vector<std::uint8_t>& bytes) {
  boost::asio::io_context io;
  boost::asio::ip::tcp::socket s(io);
  s.connect(
      {boost::asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(std::stoi(port))});
  boost::asio::write(s, boost::asio::buffer(bytes));
  std::string got;
  std::array<char, 4096> buf;
  boost::system::error_code ec;
  for (;;) {
    const std::size_t n = s.read_some(boost::asio::buffer(buf), ec);
    if (ec) break;
    got.append(buf.data(), n);
  }
  return got;
}

TEST(Server, BadInputGetsAnErrorAndOthersKeepReceiving) {
  HANDCAST_REQUIRE_ASSET(HandInstalled(), "run scripts/setup.sh");
  Server server("");
  ASSERT_TRUE(server.up()) << server.output;
  const std::string json = Temp("steady.json");
  std::thread viewer([&] {
    auto r = Shell(View("--url " + server.ws() + " --stream finger --seconds 3 --json " + json));
    EXPECT_EQ(r.exit_code, 0) << r.output;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  // Not the protocol at all, a message before HELLO, an oversized header, an HTTP request.
  const std::string junk = RawTcp(server.tcp_port, {'h', 'e', 'l', 'l', 'o', '\n'});
  EXPECT_NE(junk.find("magic"), std::string::npos);
  const std::vector<std::uint8_t> ping = {0xC8, 1, 0x04, 0, 8, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8};
  EXPECT_NE(RawTcp(server.tcp_port, ping).find("HELLO"), std::string::npos);
  const std::vector<std::uint8_t> huge = {0xC8, 1, 0x40, 0, 0xff, 0xff, 0xff, 0x7f};
  EXPECT_FALSE(RawTcp(server.tcp_port, huge).empty());
  auto wrong = Shell(View("--url " + server.ws() + " --stream nope --frames 1"));
  EXPECT_NE(wrong.exit_code, 0);
  EXPECT_NE(wrong.output.find("no stream 'nope'"), std::string::npos) << wrong.output;
  auto unreachable = Shell(View("--url tcp://127.0.0.1:1 --stream hand --frames 1"));
  EXPECT_NE(unreachable.exit_code, 0);
  EXPECT_NE(unreachable.output.find("cannot connect"), std::string::npos) << unreachable.output;
  viewer.join();
  const auto s = ReadJson(json);
  EXPECT_GT(s["fps"].get<double>(), 30.0);  // the healthy viewer kept (better than half) its 60 Hz
  EXPECT_EQ(server.Terminate(), 0);
}

TEST(Server, RecordingSurvivesSigtermAndReplaysTheSameSamples) {
  const std::string recording = Temp("recorded.jsonl");
  std::filesystem::remove(recording);
  const std::string config = Temp("record.json");
  std::ofstream(config) << R"({"format": "handcast-server", "version": 1,
    "streams": [{"name": "live", "rig": ")"
                        << kSource << R"(/configs/rigs/finger.json", "source": {"type": "live"},
                 "lods": [0], "record": ")"
                        << recording << R"("}]})";
  Server server("--config " + config);
  ASSERT_TRUE(server.up()) << server.output;
  const std::string log = Temp("to-record.jsonl");
  {
    std::ofstream out(log);
    out << R"({"format": "handcast-log", "version": 1, "rig": "finger", "rate_hz": 30})"
        << "\n";
    for (int i = 0; i < 30; ++i)
      out << R"({"t": )" << i / 30.0 << R"(, "angles": {"index-finger-phalanx-proximal": [)"
          << i * 2 << ", 0, 0]}}\n";
  }
  auto sent =
      Shell(std::string(HANDCAST_SEND_BIN) + " --url " + server.ws() + " --stream live --log " +
            log + " --rig " + kSource + "/configs/rigs/finger.json");
  ASSERT_EQ(sent.exit_code, 0) << sent.output;
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_EQ(server.Terminate(), 0) << server.Output();
  // Every sample the stream rendered is in the log, whole; the last one is the last sent.
  std::ifstream in(recording);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  ASSERT_GE(lines.size(), 20u) << server.Output();  // a header and the samples (a few may coalesce)
  EXPECT_NE(lines[0].find("handcast-log"), std::string::npos);
  const auto last = nlohmann::json::parse(lines.back(), nullptr, false);
  ASSERT_FALSE(last.is_discarded()) << lines.back();
  EXPECT_NEAR(last["angles"]["index-finger-phalanx-proximal"][0].get<double>(), 58.0, 1e-3);
  // The recording replays as a stream of its own.
  const std::string replay = Temp("replay.json");
  std::ofstream(replay) << R"({"format": "handcast-server", "version": 1,
    "streams": [{"name": "again", "rig": ")"
                        << kSource
                        << R"(/configs/rigs/finger.json", "source": {"type": "log", "path": ")"
                        << recording << R"("}, "lods": [0]}]})";
  Server again("--config " + replay);
  ASSERT_TRUE(again.up()) << again.output;
  auto v = Shell(View("--url " + again.tcp() + " --stream again --frames 10"));
  EXPECT_EQ(v.exit_code, 0) << v.output;
}

std::string Send(const std::string& args) { return std::string(HANDCAST_SEND_BIN) + " " + args; }

// A config with live streams of the WebXR right hand (`extra` goes into each stream object).
std::string LiveHandConfig(const std::string& file, const std::vector<std::string>& names,
                           const std::string& extra = "", const std::string& top = "") {
  const std::string path = Temp(file);
  std::ofstream out(path);
  out << R"({"format": "handcast-server", "version": 1, )" << top << R"("streams": [)";
  for (std::size_t i = 0; i < names.size(); ++i)
    out << (i ? ", " : "") << R"({"name": ")" << names[i] << R"(", "rig": ")" << kSource
        << R"(/configs/rigs/webxr-right.json", "source": {"type": "live"}, "lods": [0], "wrinkles": false)"
        << extra << "}";
  out << "]}";
  return path;
}

std::string FingerTap() {
  return kSource + "/node_modules/leapjs-plugins/main/transform/finger-tap-54fps.json.lz";
}

// The last decoded mesh of each distinct capture time of a stream's frames, in order.
std::vector<std::pair<std::uint64_t, std::vector<glm::vec3>>> MeshesByCapture(const TestClient& c,
                                                                              std::uint32_t id) {
  std::vector<std::pair<std::uint64_t, std::vector<glm::vec3>>> out;
  for (const auto& f : c.frames) {
    if (f.header.stream_id != id || !f.decoded) continue;
    if (out.empty() || out.back().first != f.header.capture_us)
      out.emplace_back(f.header.capture_us, f.positions_m);
    else
      out.back().second = f.positions_m;
  }
  return out;
}

double MaxDistance(const std::vector<glm::vec3>& a, const std::vector<glm::vec3>& b) {
  if (a.size() != b.size() || a.empty()) return 1e9;
  double d = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i)
    d = std::max(d, static_cast<double>(glm::distance(a[i], b[i])));
  return d;
}

// Leap v6 frames published as they are (format leap: the server converts them) and as the
// angles the client converted (format json) give the same meshes.
TEST(Server, LeapFramesAndTheirAnglesGiveTheSameMeshes) {
  HANDCAST_REQUIRE_ASSET(HandInstalled(), "run scripts/setup.sh");
  Server server("--config " + LiveHandConfig("leap.json", {"frames", "angles"}));
  ASSERT_TRUE(server.up()) << server.output;
  std::string why;
  auto viewer = TestClient::Connect(server.ws(), protocol::kRoleViewer, &why);
  ASSERT_TRUE(viewer) << why;
  const std::uint32_t a = viewer->StreamId("frames"), b = viewer->StreamId("angles");
  viewer->Subscribe(a);
  viewer->Subscribe(b);
  std::atomic<int> done{0};
  std::thread sender([&] {
    auto r = Shell(Send("--url " + server.tcp() + " --stream frames --leap " + FingerTap() +
                        " --format leap --rate 0.5"));
    EXPECT_EQ(r.exit_code, 0) << r.output;
    EXPECT_EQ(r.output.find("server:"), std::string::npos) << r.output;  // no error came back
    ++done;
  });
  std::thread sender2([&] {
    auto r = Shell(Send("--url " + server.ws() + " --stream angles --leap " + FingerTap() +
                        " --format json --rate 0.5"));
    EXPECT_EQ(r.exit_code, 0) << r.output;
    ++done;
  });
  viewer->WaitFor([&] { return done == 2; }, std::chrono::seconds(30));  // reading all along
  sender.join();
  sender2.join();
  viewer->Pump(std::chrono::milliseconds(300));
  const auto fa = MeshesByCapture(*viewer, a), fb = MeshesByCapture(*viewer, b);
  ASSERT_GT(fa.size(), 20u);
  ASSERT_GT(fb.size(), 20u);
  EXPECT_EQ(fa.back().second.size(), 1360u) << "the WebXR hand at level 0";
  // Both streams end on the recording's last frame: the same pose, the same mesh.
  EXPECT_LT(MaxDistance(fa.back().second, fb.back().second), 1e-6);
  // And the hand moved: the first and last meshes differ.
  EXPECT_GT(MaxDistance(fa.front().second, fa.back().second), 1e-3);
}

// Joint poses (a headset's form) of the log's samples give the meshes of the samples' angles.
TEST(Server, JointPosesGiveTheMeshesOfTheirAngles) {
  HANDCAST_REQUIRE_ASSET(HandInstalled(), "run scripts/setup.sh");
  Server server("--config " + LiveHandConfig("poses.json", {"poses", "angles"}));
  ASSERT_TRUE(server.up()) << server.output;
  std::string why;
  auto viewer = TestClient::Connect(server.tcp(), protocol::kRoleViewer, &why);
  ASSERT_TRUE(viewer) << why;
  const std::uint32_t a = viewer->StreamId("poses"), b = viewer->StreamId("angles");
  viewer->Subscribe(a);
  viewer->Subscribe(b);
  viewer->Pump(std::chrono::milliseconds(100));
  // Each sender runs while the viewer reads (the server keeps no backlog for a viewer that does
  // not read: newest wins, and the kernel holds little unsent).
  for (const auto& [stream, format] : {std::pair{"poses", "joint_poses"}, {"angles", "angles"}}) {
    std::atomic<bool> sent{false};
    std::thread sender([&, stream = stream, format = format] {
      auto r = Shell(Send("--url " + server.ws() + " --stream " + stream + " --leap " +
                          FingerTap() + " --format " + format + " --rate 4"));
      EXPECT_EQ(r.exit_code, 0) << r.output;
      EXPECT_EQ(r.output.find("server:"), std::string::npos) << r.output;
      sent = true;
    });
    viewer->WaitFor([&] { return sent.load(); }, std::chrono::seconds(30));
    sender.join();
  }
  viewer->Pump(std::chrono::milliseconds(300));
  const auto fa = MeshesByCapture(*viewer, a), fb = MeshesByCapture(*viewer, b);
  ASSERT_GT(fa.size(), 5u);
  ASSERT_GT(fb.size(), 5u);
  // Float error of the pose round trip, well under a quantisation step (about 0.1 mm at 14 bits).
  EXPECT_LT(MaxDistance(fa.back().second, fb.back().second), 2e-4);
  // Bad joint poses: refused with bad_sample naming the field; the stream keeps going.
  auto pub = TestClient::Connect(server.ws(), protocol::kRolePublisher, &why);
  ASSERT_TRUE(pub) << why;
  protocol::PublishSample p;
  p.stream_name = "poses";
  protocol::SampleJointPoses body;
  body.joints.push_back({0, {0, 1, 0}, {0, 0, 0, 1}});
  body.joints.push_back({0, {0, 1, 0}, {0, 0, 0, 1}});
  p.body = body;
  pub->Send(p);  // "poses" has a publisher no more (handcast-send left): this one takes it
  EXPECT_NE(pub->WaitForError(protocol::ErrorCode::kBadSample)
                .find("joints[1].index: 0 (wrist) appears twice"),
            std::string::npos);
  body.joints.pop_back();
  body.joints.push_back({40, {0, 1, 0}, {0, 0, 0, 1}});
  p.body = body;
  pub->Send(p);
  EXPECT_NE(pub->WaitForError(protocol::ErrorCode::kBadSample, 1).find("joints[1].index: 40"),
            std::string::npos);
  body.joints.back() = {3, {0, 1, 0}, {0, 0, 0.5f, 0.5f}};
  p.body = body;
  pub->Send(p);
  EXPECT_NE(pub->WaitForError(protocol::ErrorCode::kBadSample, 2)
                .find("joints[1].orientation: not a unit quaternion"),
            std::string::npos);
  body.joints.back() = {3, {0, NAN, 0}, {0, 0, 0, 1}};
  p.body = body;
  pub->Send(p);
  EXPECT_NE(pub->WaitForError(protocol::ErrorCode::kBadSample, 3).find("joints[1].position_m[1]"),
            std::string::npos);
  for (const auto& e : pub->errors) std::printf("  bad_sample: %s\n", e.text.c_str());
  EXPECT_TRUE(pub->closed().empty());
}

// A joint-pose sample's body from WebXR joint poses.
template <typename Joints>
protocol::SampleJointPoses JointPosesBody(const Joints& joints) {
  protocol::SampleJointPoses body;
  for (const auto& j : joints)
    body.joints.push_back({static_cast<std::uint16_t>(j.index),
                           {j.position_m.x, j.position_m.y, j.position_m.z},
                           {j.orientation.x, j.orientation.y, j.orientation.z, j.orientation.w}});
  return body;
}

// The worst of the five fingertips of `tips` (joints 4, 9, 14, 19, 24): its distance to the
// nearest vertex of the frame.
template <typename Joints>
float WorstTipM(const handcast::test::ReceivedFrame& f, const Joints& tips) {
  float worst = 0.0f;
  for (const auto& j : tips) {
    if (j.index % 5 != 4) continue;
    float nearest = 1e9f;
    for (const glm::vec3& v : f.positions_m)
      nearest = std::min(nearest, glm::distance(v, j.position_m));
    worst = std::max(worst, nearest);
  }
  return worst;
}

// The newest decoded frame of stream `id` after frame `seen` once its fingertips are within
// `bound_m` of `tips` (waits up to 5 s; the newest one so far when none is, nullptr for none).
template <typename Joints>
const handcast::test::ReceivedFrame* FrameWithTips(TestClient& viewer, std::size_t seen,
                                                   std::uint32_t id, const Joints& tips,
                                                   float bound_m) {
  const handcast::test::ReceivedFrame* got = nullptr;
  viewer.WaitFor(
      [&] {
        for (std::size_t i = seen; i < viewer.frames.size(); ++i)
          if (viewer.frames[i].header.stream_id == id && viewer.frames[i].decoded)
            got = &viewer.frames[i];
        return got != nullptr && WorstTipM(*got, tips) <= bound_m;
      },
      std::chrono::seconds(5));
  return got;
}

// Hands anywhere (issue 15): joint poses of both hands at room-scale positions in a local-floor
// space arrive where the hand is (every fingertip within 15 mm of the tip joint sent), nothing
// clamped (/metrics says 0); a viewer without capability root_frames is refused by name.
TEST(Server, JointPosesAnywhereInTheRoomArriveWhereTheHandIs) {
  auto right = handcast::LoadRig(kSource + "/configs/rigs/webxr-right.json");
  auto left = handcast::LoadRig(kSource + "/configs/rigs/webxr-left.json");
  HANDCAST_REQUIRE_ASSET(right.ok() && left.ok(), "WebXR hand not installed (scripts/setup.sh)");
  const std::string path = Temp("anywhere.json");
  std::ofstream(path)
      << R"({"format": "handcast-server", "version": 1, "streams": [)"
      << R"({"name": "right", "rig": ")" << kSource
      << R"(/configs/rigs/webxr-right.json", "source": {"type": "live"}, "lods": [0]},)"
      << R"({"name": "left", "rig": ")" << kSource
      << R"(/configs/rigs/webxr-left.json", "source": {"type": "live"}, "lods": [0]}]})";
  Server server("--config " + path);
  ASSERT_TRUE(server.up()) << server.output;
  std::string why;
  auto viewer = TestClient::Connect(server.tcp(), protocol::kRoleViewer, &why);
  ASSERT_TRUE(viewer) << why;
  auto pub = TestClient::Connect(server.ws(), protocol::kRolePublisher, &why);
  ASSERT_TRUE(pub) << why;
  const glm::vec3 places[] = {
      {0.15f, 1.25f, -0.35f}, {0.3f, 1.1f, -0.5f}, {2.5f, 1.4f, -3.0f}, {-9.0f, 0.9f, 9.0f}};
  std::uint64_t capture = 1;
  for (const auto& [name, loaded] : {std::pair{"right", &*right}, {"left", &*left}}) {
    const handcast::Rig& rig = loaded->rig;
    const std::uint32_t id = viewer->StreamId(name);
    ASSERT_NE(id, 0u);
    ASSERT_TRUE(viewer->Stream(name)->root_frames);
    viewer->Subscribe(id);
    for (const glm::vec3& at : places) {
      SCOPED_TRACE(std::string(name) + " hand at (" + std::to_string(at.x) + ", " +
                   std::to_string(at.y) + ", " + std::to_string(at.z) + ")");
      handcast::JointSample pose = handcast::JointSample::Bind(rig.skeleton.joint_count());
      for (std::size_t j = 1; j < pose.angles_rad.size(); ++j)
        pose.angles_rad[j].x = glm::radians(10.0f + 3.0f * static_cast<float>(j % 7));
      pose.root_position_m = at;
      pose.root_rotation = glm::angleAxis(0.7f + at.x, glm::normalize(glm::vec3(0.3f, 1.0f, 0.2f)));
      auto joints = handcast::WebXrJointPosesOf(rig, pose);
      ASSERT_TRUE(joints.ok()) << joints.status().ToString();
      protocol::PublishSample p;
      p.stream_id = id;
      p.capture_us = ++capture;
      p.body = JointPosesBody(*joints);
      const std::size_t seen = viewer->frames.size();
      pub->Send(p);
      pub->Pump(std::chrono::milliseconds(50));  // the publisher's writes go out as its io runs
      const handcast::test::ReceivedFrame* got = FrameWithTips(*viewer, seen, id, *joints, 0.015f);
      ASSERT_NE(got, nullptr) << "no frame; " << viewer->frames.size() - seen << " frames since, "
                              << (pub->errors.empty() ? "" : pub->errors.back().text);
      EXPECT_TRUE(got->header.root);
      EXPECT_LE(WorstTipM(*got, *joints), 0.015f);
    }
  }
  pub->Pump(std::chrono::milliseconds(100));
  EXPECT_TRUE(pub->errors.empty()) << pub->errors.front().text;
  auto metrics = Shell("curl -sf --max-time 5 http://127.0.0.1:" + server.http_port + "/metrics");
  ASSERT_EQ(metrics.exit_code, 0) << metrics.output;
  EXPECT_NE(metrics.output.find("handcast_stream_clamped_vertices_total{stream=\"right\"} 0"),
            std::string::npos)
      << metrics.output;
  EXPECT_NE(metrics.output.find("handcast_stream_clamped_vertices_total{stream=\"left\"} 0"),
            std::string::npos);
  // A viewer that cannot place root frames is told so, not shown a hand at the wrong place.
  auto old = TestClient::Connect(server.tcp(), protocol::kRoleViewer, &why, "",
                                 protocol::kCapDeltaFrames | protocol::kCapNormals);
  ASSERT_TRUE(old) << why;
  old->Subscribe(old->StreamId("right"));
  EXPECT_NE(old->WaitForError(protocol::ErrorCode::kInvalidArgument).find("root_frames"),
            std::string::npos);
}

// Real headset poses end to end (issue 15): npm iwer's Meta-recorded pinch, both hands, far
// from the origin of a local-floor space and turned, published as joint_poses. The mesh arrives
// as the converter the server runs poses the rig (every fingertip of the rig's pose within
// 15 mm of a vertex), nothing is refused, no angle and no vertex clamped (/metrics).
// tests/unit/pose/joint_pose_fidelity_test.cpp measures the same poses against the input.
TEST(Server, RealHeadsetPinchArrivesAsTheRigPosesIt) {
  auto right = handcast::LoadRig(kSource + "/configs/rigs/webxr-right.json");
  auto left = handcast::LoadRig(kSource + "/configs/rigs/webxr-left.json");
  HANDCAST_REQUIRE_ASSET(right.ok() && left.ok(), "WebXR hand not installed (scripts/setup.sh)");
  HANDCAST_REQUIRE_ASSET(handcast::test::IwerHandPosePath("pinch"),
                         "npm iwer not installed (scripts/setup.sh)");
  const std::string path = Temp("iwer.json");
  std::ofstream(path)
      << R"({"format": "handcast-server", "version": 1, "streams": [)"
      << R"({"name": "right", "rig": ")" << kSource
      << R"(/configs/rigs/webxr-right.json", "source": {"type": "live"}, "lods": [0]},)"
      << R"({"name": "left", "rig": ")" << kSource
      << R"(/configs/rigs/webxr-left.json", "source": {"type": "live"}, "lods": [0]}]})";
  Server server("--config " + path);
  ASSERT_TRUE(server.up()) << server.output;
  std::string why;
  auto viewer = TestClient::Connect(server.tcp(), protocol::kRoleViewer, &why);
  ASSERT_TRUE(viewer) << why;
  auto pub = TestClient::Connect(server.ws(), protocol::kRolePublisher, &why);
  ASSERT_TRUE(pub) << why;
  std::uint64_t capture = 1;
  for (const auto& [name, loaded] : {std::pair{"right", &*right}, {"left", &*left}}) {
    SCOPED_TRACE(name);
    const handcast::Rig& rig = loaded->rig;
    const std::uint32_t id = viewer->StreamId(name);
    ASSERT_NE(id, 0u);
    viewer->Subscribe(id);
    auto pose = handcast::test::IwerHandPose("pinch", std::string(name) == "right");
    ASSERT_TRUE(pose.has_value());
    const auto in = handcast::test::Placed(*pose, {2.0f, 1.5f, 3.0f},
                                           glm::angleAxis(2.6f, glm::vec3(0.0f, 1.0f, 0.0f)));
    // Where the rig's fingertips should be: the server's conversion, run here.
    auto conv = handcast::JointPoseConverter::Create(rig);
    ASSERT_TRUE(conv.ok());
    handcast::JointSample sample;
    ASSERT_TRUE(conv->Convert(in, &sample).ok());
    auto tips = handcast::WebXrJointPosesOf(rig, sample);
    ASSERT_TRUE(tips.ok());
    protocol::PublishSample p;
    p.stream_id = id;
    p.capture_us = ++capture;
    p.body = JointPosesBody(in);
    const std::size_t seen = viewer->frames.size();
    pub->Send(p);
    pub->Pump(std::chrono::milliseconds(50));
    const handcast::test::ReceivedFrame* got = FrameWithTips(*viewer, seen, id, *tips, 0.015f);
    ASSERT_NE(got, nullptr) << "no frame; " << (pub->errors.empty() ? "" : pub->errors.back().text);
    EXPECT_LE(WorstTipM(*got, *tips), 0.015f);
    std::printf("iwer pinch, %s hand at (2.0, 1.5, 3.0): worst fingertip %.1f mm from the mesh\n",
                name, 1e3 * WorstTipM(*got, *tips));
  }
  pub->Pump(std::chrono::milliseconds(100));
  EXPECT_TRUE(pub->errors.empty()) << pub->errors.front().text;
  auto metrics = Shell("curl -sf --max-time 5 http://127.0.0.1:" + server.http_port + "/metrics");
  ASSERT_EQ(metrics.exit_code, 0) << metrics.output;
  EXPECT_NE(metrics.output.find("handcast_samples_clamped_total 0"), std::string::npos)
      << metrics.output;
  EXPECT_NE(metrics.output.find("handcast_samples_refused_total 0"), std::string::npos);
  EXPECT_NE(metrics.output.find("handcast_stream_clamped_vertices_total{stream=\"right\"} 0"),
            std::string::npos);
  EXPECT_NE(metrics.output.find("handcast_stream_clamped_vertices_total{stream=\"left\"} 0"),
            std::string::npos);
}

// A headset's joint poses as JSON lines on handcast-send's stdin; a refused sample makes it
// print the server's error and exit 1. A publisher with capability status is told of clamped
// angles and refused samples, at most once a second.
TEST(Server, HandcastSendPublishesJointPoseLinesAndFailsOnARefusal) {
  auto right = handcast::LoadRig(kSource + "/configs/rigs/webxr-right.json");
  auto left = handcast::LoadRig(kSource + "/configs/rigs/webxr-left.json");
  HANDCAST_REQUIRE_ASSET(right.ok() && left.ok(), "WebXR hand not installed (scripts/setup.sh)");
  Server server("--config " + LiveHandConfig("send-poses.json", {"hand"}));
  ASSERT_TRUE(server.up()) << server.output;
  auto line_of = [](const handcast::Rig& rig, float flex_deg, float dip_abd_deg) {
    handcast::JointSample pose = handcast::JointSample::Bind(rig.skeleton.joint_count());
    for (std::size_t j = 1; j < pose.angles_rad.size(); ++j)
      pose.angles_rad[j].x = glm::radians(flex_deg);
    pose.root_position_m = {0.15f, 1.25f, -0.35f};
    // The ring finger's distal joint bent sideways: clamped to the rig's +-10 degrees.
    pose.angles_rad[static_cast<std::size_t>(rig.skeleton.Find("ring-finger-phalanx-distal"))].y =
        glm::radians(dip_abd_deg);
    auto joints = handcast::WebXrJointPosesOf(rig, pose);
    nlohmann::json j = {{"t", 0.0}, {"joints", nlohmann::json::array()}};
    for (const auto& jp : *joints) {
      j["joints"].push_back(
          {{"index", jp.index},
           {"position_m", {jp.position_m.x, jp.position_m.y, jp.position_m.z}},
           {"orientation",
            {jp.orientation.x, jp.orientation.y, jp.orientation.z, jp.orientation.w}}});
    }
    return j.dump();
  };
  const std::string good = Temp("poses-good.jsonl"), bad = Temp("poses-bad.jsonl");
  {
    std::ofstream g(good);
    for (int i = 0; i < 20; ++i) g << line_of(right->rig, 2.0f * i, 0.0f) << "\n";
    std::ofstream b(bad);
    b << line_of(right->rig, 10.0f, 0.0f) << "\n" << line_of(left->rig, 10.0f, 0.0f) << "\n";
  }
  auto ok =
      Shell(Send("--url " + server.ws() + " --stream hand --stdin --format joint_poses < " + good));
  EXPECT_EQ(ok.exit_code, 0) << ok.output;
  EXPECT_NE(ok.output.find("20 samples sent to 'hand', 0 refused"), std::string::npos) << ok.output;
  auto no =
      Shell(Send("--url " + server.tcp() + " --stream hand --stdin --format joint_poses < " + bad));
  EXPECT_EQ(no.exit_code, 1) << no.output;
  EXPECT_NE(no.output.find("a left hand (the thumb's side of the palm"), std::string::npos)
      << no.output;
  EXPECT_NE(no.output.find("refused 1 of 2 samples"), std::string::npos) << no.output;
  // Not JSON of joint poses: refused by handcast-send itself, naming the line.
  auto junk = Shell("echo '{\"joints\": [{\"index\": 0}]}' | " +
                    Send("--url " + server.ws() + " --stream hand --stdin --format joint_poses"));
  EXPECT_EQ(junk.exit_code, 2) << junk.output;
  EXPECT_NE(junk.output.find("stdin line 1: joints[0].position_m"), std::string::npos)
      << junk.output;
  // STATUS: clamped angles and a refused sample, told to a publisher that asked for STATUS.
  std::string why;
  auto pub =
      TestClient::Connect(server.ws(), protocol::kRolePublisher, &why, "", protocol::kCapStatus);
  ASSERT_TRUE(pub) << why;
  auto sample_of = [&](const std::string& line) {
    const auto j = nlohmann::json::parse(line);
    protocol::SampleJointPoses body;
    for (const auto& e : j["joints"])
      body.joints.push_back(
          {e["index"].get<std::uint16_t>(),
           {e["position_m"][0], e["position_m"][1], e["position_m"][2]},
           {e["orientation"][0], e["orientation"][1], e["orientation"][2], e["orientation"][3]}});
    protocol::PublishSample p;
    p.stream_name = "hand";
    p.body = body;
    return p;
  };
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < 30; ++i) {  // 1.5 s of samples, a clamped DIP in each, one refused
    pub->Send(
        sample_of(i == 3 ? line_of(left->rig, 5.0f, 0.0f) : line_of(right->rig, 5.0f, 30.0f)));
    pub->Pump(std::chrono::milliseconds(50));
  }
  pub->WaitFor([&] { return pub->statuses.size() >= 2; }, std::chrono::seconds(3));
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_GE(pub->statuses.size(), 1u);
  EXPECT_LE(pub->statuses.size(), static_cast<std::size_t>(seconds) + 1) << "at most 1/s";
  std::string all;
  for (const auto& st : pub->statuses) all += st + "\n";
  EXPECT_NE(all.find(R"("type":"publisher")"), std::string::npos) << all;
  EXPECT_NE(all.find("joint angles of"), std::string::npos) << all;
  EXPECT_NE(all.find("samples refused (bad_sample)"), std::string::npos) << all;
  std::printf("%s", all.c_str());
}

std::string FingerConfig(const std::string& file, const std::string& stream_json,
                         const std::string& top = "") {
  const std::string path = Temp(file);
  std::ofstream(path) << R"({"format": "handcast-server", "version": 1, )" << top
                      << R"("streams": [)" << stream_json << "]}";
  return path;
}
std::string LiveFinger(const std::string& name) {
  return R"({"name": ")" + name + R"(", "rig": ")" + kSource +
         R"(/configs/rigs/finger.json", "source": {"type": "live"}, "lods": [0]})";
}
protocol::PublishSample FingerSample(const std::string& stream, double pip_deg,
                                     std::uint64_t capture_us = 0) {
  protocol::PublishSample p;
  p.stream_name = stream;
  p.capture_us = capture_us;
  p.body = protocol::SampleJson{R"({"angles": {"index-finger-phalanx-intermediate": [)" +
                                std::to_string(pip_deg) + ", 0, 0]}}"};
  return p;
}
const protocol::StreamAdvertise* LastAdvert(const TestClient& c, const std::string& name) {
  for (auto it = c.adverts.rbegin(); it != c.adverts.rend(); ++it)
    if (it->stream.name == name) return &*it;
  return nullptr;
}

// RECORD_CONTROL: names checked, the token needed, the file in the recordings folder, the
// recording flag advertised.
TEST(Server, RecordControlStartsAndStopsARecordingInTheFolder) {
  const std::string dir = Temp("recs");
  std::filesystem::remove_all(dir);
  Server server(
      "--token s3cret --config " +
      FingerConfig("rec.json", LiveFinger("live"), R"("recordings_dir": ")" + dir + R"(", )"));
  ASSERT_TRUE(server.up()) << server.output;
  std::string why;
  EXPECT_FALSE(TestClient::Connect(server.ws(), protocol::kRoleController, &why));  // no token
  EXPECT_NE(why.find("token"), std::string::npos) << why;
  auto ctl = TestClient::Connect(server.ws(), protocol::kRoleController | protocol::kRoleViewer,
                                 &why, "s3cret");
  ASSERT_TRUE(ctl) << why;
  auto viewer = TestClient::Connect(server.tcp(), protocol::kRoleViewer, &why);
  ASSERT_TRUE(viewer) << why;
  const std::uint32_t id = ctl->StreamId("live");
  ASSERT_NE(id, 0u);
  EXPECT_FALSE(ctl->Stream("live")->recording);
  // Refused: not a controller; names with a path, a leading dot, a control character.
  viewer->Send(protocol::RecordControl{id, protocol::RecordAction::kStart, "x"});
  EXPECT_NE(viewer->WaitForError(protocol::ErrorCode::kForbidden).find("controller"),
            std::string::npos);
  std::size_t n = 0;
  for (const auto& [name, why_refused] :
       std::vector<std::pair<std::string, std::string>>{{"../escape", "path separator"},
                                                        {"sub\\dir", "path separator"},
                                                        {".hidden", "starts with a dot"},
                                                        {"a\x01b", "control character"}}) {
    ctl->Send(protocol::RecordControl{id, protocol::RecordAction::kStart, name});
    EXPECT_NE(ctl->WaitForError(protocol::ErrorCode::kInvalidArgument, n++).find(why_refused),
              std::string::npos)
        << name;
  }
  ctl->Send(protocol::RecordControl{id, protocol::RecordAction::kStop, ""});
  EXPECT_NE(ctl->WaitForError(protocol::ErrorCode::kInvalidArgument, n++).find("not recording"),
            std::string::npos);
  // Start: advertised with the recording flag.
  ctl->Send(protocol::RecordControl{id, protocol::RecordAction::kStart, "take1"});
  ASSERT_TRUE(ctl->WaitFor(
      [&] {
        auto* a = LastAdvert(*ctl, "live");
        return a && a->stream.recording;
      },
      std::chrono::seconds(5)));
  ASSERT_TRUE(viewer->WaitFor(
      [&] {
        auto* a = LastAdvert(*viewer, "live");
        return a && a->stream.recording;
      },
      std::chrono::seconds(5)));
  ctl->Send(protocol::RecordControl{id, protocol::RecordAction::kStart, "take2"});
  EXPECT_NE(ctl->WaitForError(protocol::ErrorCode::kInvalidArgument, n++).find("already recording"),
            std::string::npos);
  auto pub = TestClient::Connect(server.ws(), protocol::kRolePublisher, &why, "s3cret");
  ASSERT_TRUE(pub) << why;
  // The recording is of what is rendered: the stop must come after the last sample's frame (on
  // a busy machine a tick can come later than the next RECORD_CONTROL). The samples carry
  // their capture times (this host's clock) and the viewer waits for the last one's frame.
  viewer->Subscribe(id);
  const auto now_us = [] {
    return static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::microseconds>(
                                          std::chrono::system_clock::now().time_since_epoch())
                                          .count());
  };
  std::uint64_t last_capture_us = 0;
  for (int i = 0; i < 10; ++i) {
    last_capture_us = now_us();
    pub->Send(FingerSample("live", i * 5.0, last_capture_us));
    pub->Pump(std::chrono::milliseconds(40));
  }
  ASSERT_TRUE(viewer->WaitFor(
      [&] {
        return !viewer->frames.empty() &&
               viewer->frames.back().header.capture_us + 20'000 >= last_capture_us;
      },
      std::chrono::seconds(5)))
      << "no frame of the last sample";
  ctl->Send(protocol::RecordControl{id, protocol::RecordAction::kStop, ""});
  ASSERT_TRUE(ctl->WaitFor(
      [&] {
        auto* a = LastAdvert(*ctl, "live");
        return a && !a->stream.recording;
      },
      std::chrono::seconds(5)));
  // The file: in the folder, a header and the samples, the last one the last sent.
  std::ifstream in(dir + "/take1.jsonl");
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  ASSERT_GE(lines.size(), 6u);
  EXPECT_NE(lines[0].find("handcast-log"), std::string::npos);
  const auto last = nlohmann::json::parse(lines.back(), nullptr, false);
  ASSERT_FALSE(last.is_discarded());
  EXPECT_NEAR(last["angles"]["index-finger-phalanx-intermediate"][0].get<double>(), 45.0, 1e-3);
  std::size_t files = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    files += e.is_regular_file();
  EXPECT_EQ(files, 1u);
  // An empty name: the server picks one (the stream's name and the time).
  ctl->Send(protocol::RecordControl{id, protocol::RecordAction::kStart, ""});
  ASSERT_TRUE(ctl->WaitFor(
      [&] {
        auto* a = LastAdvert(*ctl, "live");
        return a && a->stream.recording;
      },
      std::chrono::seconds(5)));
  EXPECT_EQ(server.Terminate(), 0);
  files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().filename().string().rfind("live-", 0) == 0) ++files;
  EXPECT_EQ(files, 1u);
}

// A publisher that leaves: its stream holds the pose (publisher_gone); one that comes back in
// time takes it on; after the timeout the stream is removed and offered again under a new id.
TEST(Server, PublisherGoneHoldsThenTimesOut) {
  Server server("--publisher-timeout 1.5 --config " +
                FingerConfig("gone.json", LiveFinger("live")));
  ASSERT_TRUE(server.up()) << server.output;
  std::string why;
  auto viewer = TestClient::Connect(server.ws(), protocol::kRoleViewer, &why);
  ASSERT_TRUE(viewer) << why;
  const std::uint32_t id = viewer->StreamId("live");
  EXPECT_EQ(viewer->Stream("live")->state, protocol::StreamState::kWaiting);
  viewer->Subscribe(id);
  auto state_is = [&](protocol::StreamState st, std::uint32_t want_id) {
    return viewer->WaitFor(
        [&] {
          auto* a = LastAdvert(*viewer, "live");
          return a && a->stream.state == st && a->stream.stream_id == want_id;
        },
        std::chrono::seconds(5));
  };
  {
    auto pub = TestClient::Connect(server.tcp(), protocol::kRolePublisher, &why);
    ASSERT_TRUE(pub) << why;
    pub->Send(FingerSample("live", 60.0));
    ASSERT_TRUE(state_is(protocol::StreamState::kPlaying, id));
    pub->Close();
  }
  ASSERT_TRUE(state_is(protocol::StreamState::kPublisherGone, id));
  EXPECT_FALSE(LastAdvert(*viewer, "live")->stream.publisher_present);
  ASSERT_TRUE(viewer->WaitFor([&] { return !viewer->frames.empty(); },
                              std::chrono::seconds(5)));  // the held pose
  {
    auto pub = TestClient::Connect(server.ws(), protocol::kRolePublisher, &why);
    ASSERT_TRUE(pub) << why;
    pub->Send(FingerSample("live", 30.0));
    ASSERT_TRUE(state_is(protocol::StreamState::kPlaying, id));  // the same stream, the same id
    pub->Close();
  }
  ASSERT_TRUE(state_is(protocol::StreamState::kPublisherGone, id));
  ASSERT_TRUE(viewer->WaitFor([&] { return !viewer->removed.empty(); }, std::chrono::seconds(10)));
  EXPECT_EQ(viewer->removed.front(), id);
  ASSERT_TRUE(
      viewer->WaitFor([&] { return viewer->StreamId("live") != 0; }, std::chrono::seconds(2)));
  const std::uint32_t again = viewer->StreamId("live");
  EXPECT_NE(again, id);
  EXPECT_EQ(viewer->Stream("live")->state, protocol::StreamState::kWaiting);
  // The old id is gone for good; the new one takes a publisher.
  viewer->Subscribe(id);
  EXPECT_FALSE(viewer->WaitForError(protocol::ErrorCode::kUnknownStream).empty());
  auto pub = TestClient::Connect(server.ws(), protocol::kRolePublisher, &why);
  ASSERT_TRUE(pub) << why;
  pub->Send(FingerSample("live", 10.0));
  ASSERT_TRUE(state_is(protocol::StreamState::kPlaying, again));
}

// A configured recording survives a publisher gap past the timeout (issue 15): the stream is
// offered again under a new id, and the next publisher's samples follow in the same log.
TEST(Server, RecordingGoesOnAcrossAPublisherGap) {
  const std::string log = Temp("gap-recording.jsonl");
  std::filesystem::remove(log);
  Server server("--publisher-timeout 1 --config " +
                FingerConfig("gap.json", R"({"name": "live", "rig": ")" + kSource +
                                             R"(/configs/rigs/finger.json", "source": {"type": )"
                                             R"("live"}, "lods": [0], "record": ")" +
                                             log + R"("})"));
  ASSERT_TRUE(server.up()) << server.output;
  std::string why;
  auto viewer = TestClient::Connect(server.ws(), protocol::kRoleViewer, &why);
  ASSERT_TRUE(viewer) << why;
  const std::uint32_t id = viewer->StreamId("live");
  {
    auto pub = TestClient::Connect(server.tcp(), protocol::kRolePublisher, &why);
    ASSERT_TRUE(pub) << why;
    for (int i = 0; i < 3; ++i) {
      pub->Send(FingerSample("live", 20.0 + i));
      pub->Pump(std::chrono::milliseconds(50));
    }
    pub->Close();
  }
  ASSERT_TRUE(viewer->WaitFor([&] { return !viewer->removed.empty(); }, std::chrono::seconds(10)));
  ASSERT_TRUE(
      viewer->WaitFor([&] { return viewer->StreamId("live") != 0; }, std::chrono::seconds(2)));
  EXPECT_NE(viewer->StreamId("live"), id);
  EXPECT_TRUE(viewer->Stream("live")->recording) << "the recording goes on under the new id";
  {
    auto pub = TestClient::Connect(server.ws(), protocol::kRolePublisher, &why);
    ASSERT_TRUE(pub) << why;
    for (int i = 0; i < 3; ++i) {
      pub->Send(FingerSample("live", 60.0 + i));
      pub->Pump(std::chrono::milliseconds(50));
    }
    pub->Pump(std::chrono::milliseconds(300));
  }
  std::ifstream in(log);
  std::vector<double> times;
  std::vector<double> pip;
  for (std::string line; std::getline(in, line);) {
    const auto j = nlohmann::json::parse(line, nullptr, false);
    if (!j.is_object() || !j.contains("t")) continue;
    times.push_back(j["t"].get<double>());
  }
  ASSERT_EQ(times.size(), 6u) << "3 samples before the gap, 3 after, in one log";
  for (std::size_t i = 1; i < times.size(); ++i) EXPECT_GT(times[i], times[i - 1]);
  EXPECT_GE(times[3] - times[2], 1.0) << "the gap is in the times";
}

// A second publisher is refused while the first is connected; a flood is rate-limited; the
// stream keeps going for its viewers.
TEST(Server, SecondPublisherAndFloodsAreRefused) {
  Server server("--config " + FingerConfig("flood.json", LiveFinger("live")));
  ASSERT_TRUE(server.up()) << server.output;
  std::string why;
  auto first = TestClient::Connect(server.ws(), protocol::kRolePublisher, &why);
  ASSERT_TRUE(first) << why;
  auto second = TestClient::Connect(server.tcp(), protocol::kRolePublisher, &why);
  ASSERT_TRUE(second) << why;
  auto viewer = TestClient::Connect(server.ws(), protocol::kRoleViewer, &why);
  ASSERT_TRUE(viewer) << why;
  viewer->Subscribe(viewer->StreamId("live"));
  first->Send(FingerSample("live", 20.0));
  first->Pump(std::chrono::milliseconds(100));
  second->Send(FingerSample("live", 40.0));
  EXPECT_NE(
      second->WaitForError(protocol::ErrorCode::kPublisherExists).find("already has a publisher"),
      std::string::npos);
  // 3000 samples at once: more than the 1000 a second allowed.
  for (int i = 0; i < 3000; ++i) first->Send(FingerSample("live", i % 90));
  EXPECT_NE(first->WaitForError(protocol::ErrorCode::kRateLimited, 0, std::chrono::seconds(10))
                .find("samples per second"),
            std::string::npos);
  // Still publishing after the flood (a second later the bucket has refilled).
  first->Pump(std::chrono::milliseconds(1100));
  const std::size_t before = viewer->frames.size();
  viewer->Pump(std::chrono::milliseconds(100));
  first->Send(FingerSample("live", 77.0));
  EXPECT_TRUE(
      viewer->WaitFor([&] { return viewer->frames.size() > before; }, std::chrono::seconds(5)));
  EXPECT_TRUE(first->closed().empty());
}

std::string ReplayFinger(const std::string& name, double seconds, bool loop) {
  return R"({"name": ")" + name + R"(", "rig": ")" + kSource +
         R"(/configs/rigs/finger.json", "source": {"type": "flex-cycle", "seconds": )" +
         std::to_string(seconds) + R"(}, "lods": [0], "loop": )" + (loop ? "true" : "false") + "}";
}

// PLAYBACK_CONTROL from a controller: pause stops the frames, seek moves the position (and shows
// it), speed scales the media clock; bad values and the wrong role or stream are refused.
TEST(Server, ReplayPauseSeekSpeed) {
  Server server("--config " + FingerConfig("playback.json", ReplayFinger("replay", 20.0, false) +
                                                                ", " + LiveFinger("live")));
  ASSERT_TRUE(server.up()) << server.output;
  std::string why;
  auto ctl =
      TestClient::Connect(server.ws(), protocol::kRoleController | protocol::kRoleViewer, &why);
  ASSERT_TRUE(ctl) << why;
  ctl->keep_positions = false;
  const std::uint32_t id = ctl->StreamId("replay");
  ctl->Subscribe(id);
  ASSERT_TRUE(ctl->WaitFor([&] { return !ctl->playback.empty() && ctl->frames.size() > 5; },
                           std::chrono::seconds(5)));
  EXPECT_TRUE(ctl->playback.front().playing);
  EXPECT_NEAR(ctl->playback.front().duration_s, 20.0, 1e-9);
  auto state_after = [&](std::size_t n) {
    EXPECT_TRUE(ctl->WaitFor([&] { return ctl->playback.size() > n; }, std::chrono::seconds(5)));
    return ctl->playback.size() > n ? ctl->playback.back() : protocol::PlaybackState{};
  };
  // Pause: the state says so, and no frames come while paused.
  std::size_t n = ctl->playback.size();
  ctl->Control(id, protocol::PlaybackAction::kPause);
  EXPECT_FALSE(state_after(n).playing);
  ctl->Pump(std::chrono::milliseconds(200));
  const std::size_t paused_frames = ctl->frames.size();
  ctl->Pump(std::chrono::milliseconds(500));
  EXPECT_EQ(ctl->frames.size(), paused_frames);
  // Seek while paused: the position, and one frame showing it.
  n = ctl->playback.size();
  ctl->Control(id, protocol::PlaybackAction::kSeek, 5.0);
  const auto at5 = state_after(n);
  EXPECT_NEAR(at5.position_s, 5.0, 1e-9);
  EXPECT_FALSE(at5.playing);
  EXPECT_TRUE(
      ctl->WaitFor([&] { return ctl->frames.size() > paused_frames; }, std::chrono::seconds(5)));
  // Speed 4, play for a while, pause: the media clock ran four times as fast as the wall clock.
  n = ctl->playback.size();
  ctl->Control(id, protocol::PlaybackAction::kSpeed, 4.0);
  EXPECT_DOUBLE_EQ(state_after(n).speed, 4.0);
  n = ctl->playback.size();
  ctl->Control(id, protocol::PlaybackAction::kPlay);
  EXPECT_TRUE(state_after(n).playing);
  const auto played_at = ctl->playback_at.back();
  ctl->Pump(std::chrono::milliseconds(700));
  n = ctl->playback.size();
  ctl->Control(id, protocol::PlaybackAction::kPause);
  const auto stopped = state_after(n);
  const double wall = std::chrono::duration<double>(ctl->playback_at.back() - played_at).count();
  const double media = stopped.position_s - 5.0;
  std::printf("  speed 4: %.3f s of media in %.3f s of wall clock\n", media, wall);
  EXPECT_GT(media, 2.5 * wall);
  EXPECT_LT(media, 5.0 * wall + 0.2);
  // Refused: seek outside [0, duration], speed 0 and above 16, control of a live stream, a viewer.
  std::size_t e = 0;
  ctl->Control(id, protocol::PlaybackAction::kSeek, 25.0);
  EXPECT_NE(ctl->WaitForError(protocol::ErrorCode::kInvalidArgument, e++)
                .find("PLAYBACK_CONTROL.value: seek to 25"),
            std::string::npos);
  ctl->Control(id, protocol::PlaybackAction::kSpeed, 0.0);
  EXPECT_NE(ctl->WaitForError(protocol::ErrorCode::kInvalidArgument, e++).find("speed"),
            std::string::npos);
  ctl->Control(id, protocol::PlaybackAction::kSpeed, 20.0);
  EXPECT_NE(ctl->WaitForError(protocol::ErrorCode::kInvalidArgument, e++).find("speed"),
            std::string::npos);
  ctl->Control(ctl->StreamId("live"), protocol::PlaybackAction::kPause);
  EXPECT_NE(
      ctl->WaitForError(protocol::ErrorCode::kInvalidArgument, e++).find("live, not a replay"),
      std::string::npos);
  auto viewer = TestClient::Connect(server.tcp(), protocol::kRoleViewer, &why);
  ASSERT_TRUE(viewer) << why;
  viewer->Control(id, protocol::PlaybackAction::kPlay);
  EXPECT_NE(viewer->WaitForError(protocol::ErrorCode::kForbidden).find("controller"),
            std::string::npos);
  for (const auto& err : ctl->errors) std::printf("  refused: %s\n", err.text.c_str());
}

// A viewer that joins a running stream gets a keyframe first, then frames that decode on it:
// the same vertex count, sequences increasing by 1 + dropped_since_last.
TEST(Server, LateJoinerGetsAKeyframeThenConsistentFrames) {
  Server server("--config " + FingerConfig("late.json", ReplayFinger("replay", 4.0, true)));
  ASSERT_TRUE(server.up()) << server.output;
  std::thread early([&] {
    auto r = Shell(View("--url " + server.ws() + " --stream replay --seconds 3"));
    EXPECT_EQ(r.exit_code, 0) << r.output;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  std::string why;
  auto late = TestClient::Connect(server.tcp(), protocol::kRoleViewer, &why);
  ASSERT_TRUE(late) << why;
  late->Subscribe(late->StreamId("replay"));
  ASSERT_TRUE(late->WaitFor([&] { return late->frames.size() >= 60; }, std::chrono::seconds(10)));
  early.join();
  ASSERT_TRUE(late->frames.front().header.keyframe);
  EXPECT_GT(late->frames.front().header.sequence, 1u);  // the stream was well under way
  // With from_keyframe updates (the default) the joiner's keyframe is the stream's latest
  // interval keyframe, as encoded for everyone, so it may be older than the update that follows
  // it (PROTOCOL.md section 7); from there on the sequence is consecutive up to the drops.
  ASSERT_GE(late->frames.size(), 2u);
  EXPECT_LT(late->frames[0].header.sequence, late->frames[1].header.sequence);
  int updates = 0;
  for (std::size_t i = 0; i < late->frames.size(); ++i) {
    const auto& f = late->frames[i];
    EXPECT_TRUE(f.decoded) << i;
    EXPECT_EQ(f.positions_m.size(), 1394u) << i;  // the builtin finger at level 0
    updates += f.header.keyframe ? 0 : 1;
    if (i > 1) {
      const auto& prev = late->frames[i - 1].header;
      EXPECT_EQ(f.header.sequence, prev.sequence + 1 + f.header.dropped_since_last) << i;
    }
  }
  EXPECT_GT(updates, 30);  // per-frame updates, not keyframes only
}

// Record a live stream, replay the recording: for every recorded sample the replay, seeked to
// it, shows the same mesh the live viewer saw.
TEST(Server, RecordThenReplayGivesTheSameMeshes) {
  const std::string recording = Temp("record-replay.jsonl");
  std::filesystem::remove(recording);
  const std::string live_cfg = FingerConfig(
      "rr-live.json",
      R"({"name": "live", "rig": ")" + kSource +
          R"(/configs/rigs/finger.json", "source": {"type": "live"}, "lods": [0], "record": ")" +
          recording + R"("})");
  const std::string log = Temp("rr-in.jsonl");
  {
    std::ofstream out(log);
    out << R"({"format": "handcast-log", "version": 1, "rig": "finger", "rate_hz": 4})"
        << "\n";
    for (int i = 0; i < 8; ++i)
      out << R"({"t": )" << i * 0.2 << R"(, "angles": {"index-finger-phalanx-proximal": [)"
          << i * 9.5 << R"(, 0, 0], "index-finger-phalanx-intermediate": [)" << 80 - i * 7.25
          << ", 0, 0]}}\n";
  }
  std::vector<std::pair<std::uint64_t, std::vector<glm::vec3>>> live_meshes;
  {
    Server server("--config " + live_cfg);
    ASSERT_TRUE(server.up()) << server.output;
    std::string why;
    auto viewer = TestClient::Connect(server.ws(), protocol::kRoleViewer, &why);
    ASSERT_TRUE(viewer) << why;
    const std::uint32_t id = viewer->StreamId("live");
    viewer->Subscribe(id);
    viewer->Pump(std::chrono::milliseconds(100));
    std::atomic<bool> sent{false};
    std::thread sender([&] {
      auto r = Shell(Send("--url " + server.tcp() + " --stream live --log " + log + " --rig " +
                          kSource + "/configs/rigs/finger.json"));
      EXPECT_EQ(r.exit_code, 0) << r.output;
      sent = true;
    });
    viewer->WaitFor([&] { return sent.load(); }, std::chrono::seconds(30));  // reading all along
    sender.join();
    viewer->Pump(std::chrono::milliseconds(200));
    EXPECT_EQ(server.Terminate(), 0);
    live_meshes = MeshesByCapture(*viewer, id);
    std::erase_if(live_meshes,
                  [](const auto& m) { return m.first == 0; });  // the bind pose before any sample
  }
  ASSERT_EQ(live_meshes.size(), 8u);
  std::vector<double> times;
  {
    std::ifstream in(recording);
    std::string line;
    std::getline(in, line);  // header
    while (std::getline(in, line)) times.push_back(nlohmann::json::parse(line)["t"].get<double>());
  }
  ASSERT_EQ(times.size(), 8u);
  Server replay(
      "--config " +
      FingerConfig("rr-replay.json",
                   R"({"name": "again", "rig": ")" + kSource +
                       R"(/configs/rigs/finger.json", "source": {"type": "log", "path": ")" +
                       recording + R"("}, "lods": [0], "loop": false})"));
  ASSERT_TRUE(replay.up()) << replay.output;
  std::string why;
  auto ctl =
      TestClient::Connect(replay.ws(), protocol::kRoleController | protocol::kRoleViewer, &why);
  ASSERT_TRUE(ctl) << why;
  const std::uint32_t id = ctl->StreamId("again");
  ctl->Subscribe(id);
  ctl->Control(id, protocol::PlaybackAction::kPause);
  ASSERT_TRUE(ctl->WaitFor([&] { return !ctl->playback.empty() && !ctl->playback.back().playing; },
                           std::chrono::seconds(5)));
  ctl->Pump(std::chrono::milliseconds(200));  // the frame that showed the pause
  double worst = 0.0;
  for (std::size_t k = 0; k < times.size(); ++k) {
    const std::size_t states = ctl->playback.size(), frames = ctl->frames.size();
    ctl->Control(id, protocol::PlaybackAction::kSeek, times[k] - times[0]);
    ASSERT_TRUE(
        ctl->WaitFor([&] { return ctl->playback.size() > states; }, std::chrono::seconds(5)));
    // The frame that shows the seek (it may come before or after the state), then nothing.
    ASSERT_TRUE(ctl->WaitFor([&] { return ctl->frames.size() > frames; }, std::chrono::seconds(5)));
    ctl->Pump(std::chrono::milliseconds(150));
    EXPECT_EQ(ctl->frames.size(), frames + 1) << "paused: one frame per seek";
    ASSERT_TRUE(ctl->frames.back().decoded);
    const double d = MaxDistance(ctl->frames.back().positions_m, live_meshes[k].second);
    worst = std::max(worst, d);
    EXPECT_LT(d, 1e-6) << "sample " << k;
  }
  std::printf("  record -> replay: worst vertex distance %.3g m over %zu samples\n", worst,
              times.size());
}

// Bad samples in every format get bad_sample naming the field; the publisher keeps its
// connection and its next good sample is shown.
TEST(Server, BadSamplesNameTheFieldAndTheStreamGoesOn) {
  Server server("--config " + FingerConfig("bad-samples.json", LiveFinger("live")));
  ASSERT_TRUE(server.up()) << server.output;
  std::string why;
  auto viewer = TestClient::Connect(server.ws(), protocol::kRoleViewer, &why);
  ASSERT_TRUE(viewer) << why;
  viewer->Subscribe(viewer->StreamId("live"));
  auto pub = TestClient::Connect(server.tcp(), protocol::kRolePublisher, &why);
  ASSERT_TRUE(pub) << why;
  auto with_body = [](protocol::SampleBody body) {
    protocol::PublishSample p;
    p.stream_name = "live";
    p.body = std::move(body);
    return p;
  };
  const std::vector<std::pair<protocol::PublishSample, std::string>> cases = {
      {with_body(protocol::SampleJson{R"({"angles": {"pinky-finger-tip": [1, 2, 3]}})"}),
       "pinky-finger-tip"},
      {with_body(
           protocol::SampleJson{R"({"angles": {"index-finger-phalanx-proximal": [1, "x", 3]}})"}),
       "index-finger-phalanx-proximal[1]"},
      {with_body(protocol::SampleJson{R"({"angles": )"}), "line 1"},
      {with_body(protocol::SampleAngles{{{9, {0, 0, 0}}}, {}}), "joints[0].index: 9"},
      {with_body(protocol::SampleAngles{{{1, {0, NAN, 0}}}, {}}), "joints[0].angles_rad[1]"},
      {with_body(protocol::SampleLeap{R"({"timestamp": 1, "hands": []})"}),
       "cannot take Leap frames"},
      {with_body(protocol::SampleJson{""}), "PUBLISH_SAMPLE"},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    pub->Send(cases[i].first);
    const std::string text = pub->WaitForError(protocol::ErrorCode::kBadSample, i);
    EXPECT_NE(text.find(cases[i].second), std::string::npos) << i << ": " << text;
    std::printf("  bad_sample: %s\n", text.c_str());
  }
  const std::size_t before = viewer->frames.size();
  pub->Send(FingerSample("live", 50.0));
  EXPECT_TRUE(
      viewer->WaitFor([&] { return viewer->frames.size() > before; }, std::chrono::seconds(5)));
  EXPECT_TRUE(pub->closed().empty());
}

TEST(Server, InvalidConfigFailsAtStartNamingFileAndField) {
  const std::string config = Temp("bad.json");
  std::ofstream(config)
      << R"({"format": "handcast-server", "version": 1, "streams": [{"name": "x", "rig": "builtin:finger", "source": {"type": "webcam"}}]})";
  auto r = Shell(std::string(HANDCAST_SERVER_BIN) + " --config " + config);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("bad.json: streams[0].source.type: expected"), std::string::npos)
      << r.output;
  auto h = Shell(std::string(HANDCAST_SERVER_BIN) + " --help");
  EXPECT_EQ(h.exit_code, 0);
  EXPECT_NE(h.output.find("--tcp-port"), std::string::npos);
}

// A bounded region (issue 15): "codec": {"root_frames": false, "box": ...} quantises absolute
// frames on the configured box. A hand inside it arrives unclamped, with no root; one outside
// is clamped and counted; a bad box or bound fails at start naming the field.
TEST(Server, ConfiguredBoxIsTheBoundedRegionOfAbsoluteFrames) {
  auto right = handcast::LoadRig(kSource + "/configs/rigs/webxr-right.json");
  HANDCAST_REQUIRE_ASSET(right.ok(), "WebXR hand not installed (scripts/setup.sh)");
  const std::string path = Temp("box.json");
  std::ofstream(path)
      << R"({"format": "handcast-server", "version": 1, "streams": [)"
      << R"({"name": "desk", "rig": ")" << kSource
      << R"(/configs/rigs/webxr-right.json", "source": {"type": "live"}, "lods": [0],)"
      << R"( "codec": {"root_frames": false,)"
      << R"( "box": {"origin_m": [-0.5, 0.8, -1.0], "range_m": 1.0}}}]})";
  Server server("--config " + path);
  ASSERT_TRUE(server.up()) << server.output;
  std::string why;
  // The publisher first: a stream with no sample yet shows the bind pose at the origin, outside
  // this box, and a viewer subscribed before the first sample could get that frame.
  auto pub = TestClient::Connect(server.ws(), protocol::kRolePublisher, &why);
  ASSERT_TRUE(pub) << why;
  std::unique_ptr<TestClient> viewer;
  auto send_at = [&](const glm::vec3& at) {
    handcast::JointSample pose = handcast::JointSample::Bind(right->rig.skeleton.joint_count());
    pose.root_position_m = at;
    auto joints = handcast::WebXrJointPosesOf(right->rig, pose);
    protocol::PublishSample p;
    p.stream_name = "desk";
    protocol::SampleJointPoses body;
    for (const auto& j : *joints)
      body.joints.push_back({static_cast<std::uint16_t>(j.index),
                             {j.position_m.x, j.position_m.y, j.position_m.z},
                             {j.orientation.x, j.orientation.y, j.orientation.z, j.orientation.w}});
    p.body = body;
    pub->Send(p);
    pub->Pump(std::chrono::milliseconds(50));
    if (viewer) viewer->Pump(std::chrono::milliseconds(300));
  };
  send_at({0.0f, 1.2f, -0.5f});  // inside the box, before anyone watches
  viewer = TestClient::Connect(server.tcp(), protocol::kRoleViewer, &why);
  ASSERT_TRUE(viewer) << why;
  const protocol::StreamInfo* info = viewer->Stream("desk");
  ASSERT_NE(info, nullptr);
  EXPECT_FALSE(info->root_frames);
  EXPECT_FLOAT_EQ(info->grid_range_m, 1.0f);
  EXPECT_FLOAT_EQ(info->grid_origin_m[1], 0.8f);
  viewer->Subscribe(info->stream_id);
  auto clamped = [&] {
    auto m = Shell("curl -sf --max-time 5 http://127.0.0.1:" + server.http_port + "/metrics");
    std::smatch match;
    const std::regex re(R"(handcast_stream_clamped_vertices_total\{stream="desk"\} (\d+))");
    return std::regex_search(m.output, match, re) ? std::stoll(match[1]) : -1;
  };
  send_at({0.0f, 1.2f, -0.5f});  // inside the box
  ASSERT_FALSE(viewer->frames.empty());
  EXPECT_FALSE(viewer->frames.back().header.root);
  EXPECT_EQ(clamped(), 0);
  send_at({2.0f, 1.2f, -0.5f});  // outside: clamped and counted
  EXPECT_GT(clamped(), 1000);
  for (const auto& [stream, fault] :
       {std::pair{R"("codec": {"box": {"origin_m": [0, 0], "range_m": 1}})", "codec.box.origin_m"},
        {R"("codec": {"box": {"origin_m": [0, 0, 0], "range_m": 0}})", "codec.box.range_m"},
        {R"("codec": {"root_frame": true})", "root_frame"},
        {R"("bound_m": 0.1)", "bound_m"}}) {
    const std::string bad = Temp("bad-box.json");
    std::ofstream(bad) << R"({"format": "handcast-server", "version": 1, "streams": [)"
                       << R"({"name": "x", "rig": "builtin:finger", "source": {"type": "live"}, )"
                       << stream << "}]}";
    auto r = Shell(std::string(HANDCAST_SERVER_BIN) + " --config " + bad);
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_NE(r.output.find(fault), std::string::npos) << r.output;
  }
}

// Stream names go into logs and /metrics labels: a control character is refused at start,
// naming the stream's field and the byte. Quotes and backslashes stay allowed (the metrics
// writer escapes them): such a stream starts and is viewed by its name.
TEST(Server, StreamNameWithAControlCharacterFailsAtStart) {
  const std::string quoted = R"(quote\"and\\backslash)";  // JSON for quote"and\backslash
  const std::string good = ReplayFinger("a", 4.0, true) + ", " + ReplayFinger(quoted, 4.0, true);
  const std::pair<const char*, const char*> cases[] = {{"\\n", "0x0a"},
                                                       {"\\t", "0x09"},
                                                       {"\\u0001", "0x01"},
                                                       {"\\u001b[31m", "0x1b"},
                                                       {"\\u007f", "0x7f"}};
  for (const auto& [json_escape, byte] : cases) {
    const std::string config = FingerConfig(
        "control.json",
        good + ", " + ReplayFinger(std::string("bad") + json_escape + "name", 4.0, true));
    auto r = Shell(std::string(HANDCAST_SERVER_BIN) + " --config " + config);
    EXPECT_EQ(r.exit_code, 2) << json_escape << ": " << r.output;
    EXPECT_NE(
        r.output.find(std::string("control.json: streams[2].name: has a control character (") +
                      byte + ")"),
        std::string::npos)
        << r.output;
  }
  Server server("--config " + FingerConfig("quoted.json", good));
  ASSERT_TRUE(server.up()) << server.output;
  auto v = Shell(View("--url " + server.ws() +
                      R"( --stream 'quote"and\backslash' --lod 0 --frames 5 --json )" +
                      Temp("quoted-view.json")));
  EXPECT_EQ(v.exit_code, 0) << v.output;
  EXPECT_EQ(ReadJson(Temp("quoted-view.json"))["frames"], 5);
  EXPECT_EQ(server.Terminate(), 0) << server.Output();
}

// /metrics of a real server whose stream names are hostile to the text format (quotes,
// backslashes, braces, '=', ',', '#', non-ASCII), after frames were sent: the Prometheus
// client's own parser reads it (tests/support/parse_metrics.py), the latency histograms are
// there with observations, and the names come back escaped, not broken.
TEST(Server, MetricsParseWithHostileStreamNames) {
  const std::string names[] = {R"(a\"b)", R"(back\\slash)", R"({x=\"y\",z})", "# HELP \u00fc"};
  std::string streams;
  for (const auto& n : names) streams += (streams.empty() ? "" : ", ") + ReplayFinger(n, 4.0, true);
  Server server("--config " + FingerConfig("hostile.json", streams));
  ASSERT_TRUE(server.up()) << server.output;
  auto v = Shell(View("--url " + server.ws() + R"( --stream 'a"b' --lod 0 --frames 20)"));
  EXPECT_EQ(v.exit_code, 0) << v.output;
  const std::string file = Temp("hostile-metrics.prom");
  auto curl = Shell("curl -sf --max-time 5 -o " + file + " http://127.0.0.1:" + server.http_port +
                    "/metrics");
  ASSERT_EQ(curl.exit_code, 0) << curl.output;
  auto parsed = Shell(
      std::string(HANDCAST_PYTHON3) + " " + kSource + "/tests/support/parse_metrics.py " + file +
      " --require handcast_stream_viewers --require handcast_encode_seconds"
      " --require handcast_capture_to_send_seconds --require handcast_errors_total");
  EXPECT_EQ(parsed.exit_code, 0) << parsed.output;
  std::ifstream in(file);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find(R"(handcast_stream_viewers{stream="a\"b"})"), std::string::npos) << text;
  EXPECT_NE(text.find(R"(handcast_stream_viewers{stream="back\\slash"})"), std::string::npos);
  EXPECT_NE(text.find(R"(handcast_stream_viewers{stream="{x=\"y\",z}"})"), std::string::npos);
  // The viewed stream's level 0 saw frames encoded and sent.
  std::smatch m;
  ASSERT_TRUE(std::regex_search(
      text, m,
      std::regex(R"(handcast_capture_to_send_seconds_count\{stream="a\\"b",lod="0"\} (\d+))")))
      << text;
  EXPECT_GE(std::stoi(m[1]), 10);
  ASSERT_TRUE(std::regex_search(
      text, m, std::regex(R"(handcast_encode_seconds_count\{stream="a\\"b",lod="0"\} (\d+))")));
  EXPECT_GE(std::stoi(m[1]), 10);
  EXPECT_EQ(server.Terminate(), 0) << server.Output();
}

// Per-subscription variants (issue 11): two viewers of one stream, one with the option
// no_wrinkles, get different meshes of the same pose, and the one without wrinkles gets exactly
// what a stream configured without wrinkles sends; an option the stream does not offer or the
// server does not know is refused with invalid_argument naming it, and nothing else changes.
TEST(Server, WrinklesOffIsAVariantOfTheSameStream) {
  const std::string config = Temp("variants.json");
  const std::string rig = kSource + "/configs/rigs/finger.json";
  std::ofstream(config)
      << R"({"format": "handcast-server", "version": 1, "streams": [)"
      << R"({"name": "finger", "rig": ")" << rig
      << R"(", "source": {"type": "live"}, "lods": [0, 1]},)"
      << R"({"name": "finger-plain", "rig": ")" << rig
      << R"(", "source": {"type": "live"}, "lods": [0, 1], "wrinkles": false},)"
      << R"({"name": "bare", "rig": "builtin:finger", "source": {"type": "live"},)"
      << R"( "lods": [0]}]})";
  Server server("--config " + config);
  ASSERT_TRUE(server.up()) << server.output;
  std::string why;
  auto pub = TestClient::Connect(server.ws(), protocol::kRolePublisher, &why);
  ASSERT_TRUE(pub) << why;
  ASSERT_NE(pub->Stream("finger"), nullptr);
  EXPECT_EQ(pub->Stream("finger")->options, protocol::kOptionNoWrinkles) << "offered";
  EXPECT_EQ(pub->Stream("finger-plain")->options, 0u) << "configured without wrinkles";
  EXPECT_EQ(pub->Stream("bare")->options, 0u) << "a rig without curves";
  // One pose, held: the PIP flexed far enough to fold the skin.
  for (const char* name : {"finger", "finger-plain"}) {
    protocol::PublishSample p;
    p.stream_name = name;
    p.body = protocol::SampleJson{
        R"({"t": 0, "angles": {"index-finger-phalanx-intermediate": [80, 0, 0]}})"};
    pub->Send(p);
  }
  pub->Pump(std::chrono::milliseconds(300));
  ASSERT_TRUE(pub->errors.empty()) << pub->errors.front().text;
  auto on = TestClient::Connect(server.tcp(), protocol::kRoleViewer, &why);
  auto off = TestClient::Connect(server.ws(), protocol::kRoleViewer, &why);
  auto plain = TestClient::Connect(server.tcp(), protocol::kRoleViewer, &why);
  ASSERT_TRUE(on && off && plain) << why;
  protocol::Subscribe sub;
  sub.stream_id = off->StreamId("finger");
  sub.lod = 1;
  sub.want_stretch = true;
  sub.options = protocol::kOptionNoWrinkles;
  off->Send(sub);
  protocol::Subscribe ref = sub;
  ref.stream_id = plain->StreamId("finger-plain");
  ref.options = 0;
  plain->Send(ref);
  on->Send(protocol::Subscribe{on->StreamId("finger"), "", 1, true, false, false, 0});
  auto decoded = [](const TestClient& c) { return !c.frames.empty() && c.frames.back().decoded; };
  for (TestClient* c : {on.get(), off.get(), plain.get()})
    ASSERT_TRUE(c->WaitFor([&] { return decoded(*c); }, std::chrono::seconds(5))) << c->closed();
  on->Pump(std::chrono::milliseconds(100));
  off->Pump(std::chrono::milliseconds(100));
  plain->Pump(std::chrono::milliseconds(100));
  const auto& p_on = on->frames.back().positions_m;
  const auto& p_off = off->frames.back().positions_m;
  const auto& p_plain = plain->frames.back().positions_m;
  ASSERT_EQ(p_on.size(), p_off.size());
  EXPECT_EQ(p_off, p_plain) << "the variant without wrinkles is the stream without wrinkles";
  EXPECT_NE(p_on, p_off) << "wrinkles on and off differ";
  EXPECT_TRUE(on->errors.empty() && off->errors.empty() && plain->errors.empty());
  // Bad options: refused, the viewer's subscription and the others unaffected.
  const std::size_t frames_before = off->frames.size();
  protocol::Subscribe bad = sub;
  bad.stream_id = off->StreamId("bare");
  bad.lod = 0;
  off->Send(bad);
  std::string text = off->WaitForError(protocol::ErrorCode::kInvalidArgument);
  EXPECT_NE(text.find("SUBSCRIBE.options: no_wrinkles: stream 'bare' does not offer it"),
            std::string::npos)
      << text;
  bad = sub;
  bad.options = 0x4u;
  off->Send(bad);
  text = off->WaitForError(protocol::ErrorCode::kInvalidArgument, 1);
  EXPECT_NE(text.find("SUBSCRIBE.options: 0x4 is not an option this server knows"),
            std::string::npos)
      << text;
  // The refused SUBSCRIBE left the variant as it was: a new sample still reaches it, unwrinkled.
  protocol::PublishSample again;
  again.stream_name = "finger-plain";
  again.body = protocol::SampleJson{
      R"({"t": 0.1, "angles": {"index-finger-phalanx-intermediate": [70, 0, 0]}})"};
  pub->Send(again);
  again.stream_name = "finger";
  pub->Send(again);
  pub->Pump(std::chrono::milliseconds(100));
  ASSERT_TRUE(off->WaitFor([&] { return off->frames.size() > frames_before && decoded(*off); },
                           std::chrono::seconds(5)));
  ASSERT_TRUE(plain->WaitFor([&] { return plain->frames.size() > 1 && decoded(*plain); },
                             std::chrono::seconds(5)))
      << plain->frames.size() << " frames, " << pub->errors.size() << " publisher errors"
      << (pub->errors.empty() ? "" : ": " + pub->errors.back().text);
  off->Pump(std::chrono::milliseconds(200));
  plain->Pump(std::chrono::milliseconds(200));
  EXPECT_EQ(off->frames.back().positions_m, plain->frames.back().positions_m);
  EXPECT_EQ(on->errors.size(), 0u);
  // handcast-view --no-wrinkles: the same; on a stream that does not offer it, one clear line.
  auto view = Shell(View("--url " + server.tcp() + " --stream finger --no-wrinkles --frames 1"));
  EXPECT_EQ(view.exit_code, 0) << view.output;
  auto refused = Shell(View("--url " + server.tcp() + " --stream bare --no-wrinkles --frames 1"));
  EXPECT_NE(refused.exit_code, 0);
  EXPECT_NE(refused.output.find("no_wrinkles"), std::string::npos) << refused.output;
  EXPECT_EQ(server.Terminate(), 0) << server.Output();
}

}  // namespace
