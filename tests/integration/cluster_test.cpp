// The cluster roles end to end: real nats-server processes (Debian nats-server, on free loopback
// ports), real handcast-server processes as compute and edge nodes, the protocol test client as
// the viewer. The faults of issue 6: an edge killed, a NATS node killed, a compute node killed
// (with and without a standby), a stalled edge. Times are printed as figures; the bounds
// asserted are "recovers at all, well before a user gives up" (the measured figures are in
// scripts/cluster-bench.sh's summary and docs/cluster.md), since these machines are shared and
// noisy.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>

#include "integration/test_client.h"
#include "support/assets.h"
#include "support/server_process.h"
#include "support/shell.h"

namespace handcast {
namespace {

using testing::ReadText;
using testing::ServerProcess;
using testing::Shell;
using testing::TempPath;
using Clock = std::chrono::steady_clock;

#ifndef HANDCAST_NATS_SERVER_BIN
#define HANDCAST_NATS_SERVER_BIN "nats-server"
#endif

int FreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  close(fd);
  return ntohs(a.sin_port);
}

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

// One nats-server on loopback; `routes` makes it part of a cluster.
class NatsProcess {
 public:
  NatsProcess(int port, int cluster_port = 0, const std::vector<int>& routes = {},
              const std::string& extra = "")
      : port_(port) {
    log_ = TempPath("nats-" + std::to_string(port) + ".log");
    std::string cmd = std::string(HANDCAST_NATS_SERVER_BIN) + " -a 127.0.0.1 -p " +
                      std::to_string(port) + " -n nats-" + std::to_string(port);
    if (cluster_port) {
      cmd += " --cluster_name handcast-test --cluster nats://127.0.0.1:" +
             std::to_string(cluster_port);
      std::string r;
      for (int p : routes) {
        if (!r.empty()) r += ',';
        r += "nats://127.0.0.1:";
        r += std::to_string(p);
      }
      if (!r.empty()) cmd += " --routes " + r;
    }
    cmd += " " + extra;
    pid_ = fork();
    if (pid_ == 0) {
      execl("/bin/sh", "sh", "-c", ("exec " + cmd + " > " + log_ + " 2>&1").c_str(),
            static_cast<char*>(nullptr));
      _exit(127);
    }
    const auto deadline = Clock::now() + std::chrono::seconds(20);
    while (Clock::now() < deadline && ReadText(log_).find("Server is ready") == std::string::npos)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ~NatsProcess() { Kill(); }
  bool up() const { return ReadText(log_).find("Server is ready") != std::string::npos; }
  void Kill() {
    if (pid_ <= 0) return;
    kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }
  pid_t pid() const { return pid_; }
  std::string url() const { return "nats://127.0.0.1:" + std::to_string(port_); }
  std::string Log() const { return ReadText(log_); }

 private:
  int port_;
  pid_t pid_ = -1;
  std::string log_;
};

std::string Http(const std::string& port, const std::string& path) {
  return Shell("curl -s --max-time 5 http://127.0.0.1:" + port + path).output;
}

// The URL of the NATS server a node is connected to (its /metrics), "" while none.
std::string ConnectedNats(const ServerProcess& node) {
  const std::string text = Http(node.http_port, "/metrics");
  std::smatch m;
  return std::regex_search(text, m, std::regex("handcast_nats_server\\{url=\"([^\"]+)\"\\} 1"))
             ? std::string(m[1])
             : "";
}

std::unique_ptr<test::TestClient> Viewer(const ServerProcess& edge,
                                         std::uint8_t roles = protocol::kRoleViewer) {
  std::string why;
  auto c = test::TestClient::Connect(edge.ws(), roles, &why);
  EXPECT_TRUE(c) << why;
  return c;
}

// Waits until `c` lists `name` (compute announcements reach an edge within half a second).
bool WaitForStream(test::TestClient& c, const std::string& name,
                   std::chrono::seconds within = std::chrono::seconds(15)) {
  return c.WaitFor([&] { return c.StreamId(name) != 0; }, within);
}

std::size_t DecodedSince(const test::TestClient& c, std::size_t from) {
  std::size_t n = 0;
  for (std::size_t i = from; i < c.frames.size(); ++i) n += c.frames[i].decoded ? 1 : 0;
  return n;
}

// The longest time between consecutive frames in [from, end).
double MaxGapMs(const test::TestClient& c, std::size_t from) {
  double gap = 0;
  for (std::size_t i = from + 1; i < c.frames.size(); ++i)
    gap = std::max(gap, Ms(c.frames[i].at - c.frames[i - 1].at));
  return gap;
}

class Cluster : public ::testing::Test {
 protected:
  void SetUp() override {
    HANDCAST_REQUIRE_ASSET(
        Shell(std::string("command -v ") + HANDCAST_NATS_SERVER_BIN).exit_code == 0,
        "nats-server is not installed (scripts/setup.sh installs it)");
  }
  static std::string Node(const std::string& role, const std::string& name, const std::string& nats,
                          const std::string& more = "") {
    return "--role " + role + " --node-name " + name + " --nats " + nats + " " + more;
  }
};

TEST_F(Cluster, EdgesServeTheComputeNodesStreamsAsTheSingleServerWould) {
  NatsProcess nats(FreePort());
  ASSERT_TRUE(nats.up()) << nats.Log();
  ServerProcess compute(Node("compute", "c1", nats.url()));
  ASSERT_TRUE(compute.up()) << compute.output;
  ServerProcess e1(Node("edge", "e1", nats.url())), e2(Node("edge", "e2", nats.url()));
  ASSERT_TRUE(e1.up() && e2.up()) << e1.output << e2.output;

  auto a = Viewer(e1), b = Viewer(e2, protocol::kRoleViewer | protocol::kRoleController);
  ASSERT_TRUE(a && b);
  ASSERT_TRUE(WaitForStream(*a, "hand") && WaitForStream(*a, "finger"));
  ASSERT_TRUE(WaitForStream(*b, "hand") && WaitForStream(*b, "finger"));
  // The same streams, with the compute node's description (levels, vertex counts, the grid).
  std::string why;
  auto direct = test::TestClient::Connect(compute.ws(), protocol::kRoleViewer, &why);
  ASSERT_TRUE(direct) << why;
  ASSERT_TRUE(direct->Stream("hand"));
  EXPECT_EQ(a->Stream("hand")->vertex_counts, direct->Stream("hand")->vertex_counts);
  EXPECT_EQ(b->Stream("hand")->grid_range_m, direct->Stream("hand")->grid_range_m);
  EXPECT_EQ(a->Stream("hand")->delta_format, direct->Stream("hand")->delta_format);

  // Viewers on both edges decode the same frames (same sequence numbers and positions).
  a->Subscribe(a->StreamId("hand"), 1);
  b->Subscribe(b->StreamId("hand"), 1);
  const auto t0 = Clock::now();
  ASSERT_TRUE(a->WaitFor([&] { return DecodedSince(*a, 0) > 0; }, std::chrono::seconds(10)));
  std::printf(
      "[ figure ] first frame through an edge %.1f ms after SUBSCRIBE (late joiner: the keyframe "
      "at once)\n",
      Ms(Clock::now() - t0));
  // Both viewers read all along (the server keeps no backlog for one that does not read) until
  // a has a run of frames; how fast they come is a benchmark's question (a sanitizer build of
  // the compute node may not make 60 a second), not this test's.
  const auto pumping_until = Clock::now() + std::chrono::seconds(20);
  while (DecodedSince(*a, 0) <= 40 && Clock::now() < pumping_until) {
    a->Pump(std::chrono::milliseconds(50));
    b->Pump(std::chrono::milliseconds(50));
  }
  b->Pump(std::chrono::milliseconds(300));
  EXPECT_TRUE(a->frames.front().header.keyframe) << "a late joiner starts with a keyframe";
  EXPECT_GT(DecodedSince(*a, 0), 40u);
  std::size_t same = 0, compared = 0;
  for (const auto& fa : a->frames) {
    if (fa.header.keyframe || !fa.decoded) continue;
    for (const auto& fb : b->frames)
      if (fb.decoded && !fb.header.keyframe && fb.header.sequence == fa.header.sequence) {
        ++compared;
        same += fa.positions_m == fb.positions_m ? 1 : 0;
      }
  }
  EXPECT_GT(compared, 5u);
  EXPECT_EQ(same, compared) << "both edges forward the one encoded frame";
  for (const auto& f : a->frames) {
    EXPECT_EQ(f.header.stream_id, a->StreamId("hand"));
    EXPECT_EQ(f.header.lod, 1);
  }
  EXPECT_EQ(a->frames.back().positions_m.size(), a->Stream("hand")->vertex_counts[1]);

  // Playback control through an edge: refused without the controller role, applied with it.
  a->Control(a->StreamId("hand"), protocol::PlaybackAction::kPause);
  EXPECT_NE(a->WaitForError(protocol::ErrorCode::kForbidden), "");
  b->Control(b->StreamId("hand"), protocol::PlaybackAction::kPause);
  ASSERT_TRUE(b->WaitFor([&] { return !b->playback.empty() && !b->playback.back().playing; },
                         std::chrono::seconds(5)));
  EXPECT_EQ(b->playback.back().stream_id, b->StreamId("hand"));
  ASSERT_TRUE(direct->WaitFor(
      [&] { return direct->Stream("hand")->state == protocol::StreamState::kPaused; },
      std::chrono::seconds(5)));
  b->Control(b->StreamId("hand"), protocol::PlaybackAction::kSeek, 1e6);
  EXPECT_NE(b->WaitForError(protocol::ErrorCode::kInvalidArgument), "")
      << "the compute node's refusal reaches the viewer";
  b->Control(b->StreamId("hand"), protocol::PlaybackAction::kPlay);
  ASSERT_TRUE(b->WaitFor([&] { return b->playback.back().playing; }, std::chrono::seconds(5)));

  // What an edge does not serve says so; unknown streams and levels as on the single server.
  protocol::PublishSample p;
  p.stream_name = "hand";
  p.body = protocol::SampleJson{"{}"};
  b->Send(p);
  EXPECT_NE(b->WaitForError(protocol::ErrorCode::kUnexpectedMessage).find("edge"),
            std::string::npos);
  protocol::Subscribe bad;
  bad.stream_name = "nope";
  a->Send(bad);
  EXPECT_NE(a->WaitForError(protocol::ErrorCode::kUnknownStream), "");
  a->Subscribe(a->StreamId("finger"), 7);
  EXPECT_NE(a->WaitForError(protocol::ErrorCode::kInvalidArgument).find("levels of detail"),
            std::string::npos);

  // The edge's HTTP side: /api/streams, /metrics with the NATS figures, /healthz.
  EXPECT_NE(Http(e1.http_port, "/api/streams").find("\"compute_node\": \"c1\""), std::string::npos);
  const std::string metrics = Http(e1.http_port, "/metrics");
  EXPECT_NE(metrics.find("handcast_nats_messages_in_total"), std::string::npos);
  EXPECT_NE(metrics.find("handcast_edge_frames_in_total"), std::string::npos);
  EXPECT_NE(Http(compute.http_port, "/metrics")
                .find("handcast_cluster_levels_active{stream=\"hand\",lod=\"1\"} 1"),
            std::string::npos);
  EXPECT_EQ(Http(e1.http_port, "/healthz"), "ok\n");
}

TEST_F(Cluster, AKilledEdgesViewersResumeThroughAnotherEdgeOrTheSameAddress) {
  NatsProcess nats(FreePort());
  ServerProcess compute(Node("compute", "c1", nats.url()));
  const int port = FreePort(), tcp = FreePort();
  const std::string e1_args =
      Node("edge", "e1", nats.url(),
           "--port " + std::to_string(port) + " --tcp-port " + std::to_string(tcp));
  auto e1 = std::make_unique<ServerProcess>(e1_args, false);
  ServerProcess e2(Node("edge", "e2", nats.url()));
  ASSERT_TRUE(compute.up() && e1->up() && e2.up());
  const std::vector<std::string> addresses = {e1->ws(), e2.ws()};

  // A viewer given both edges' addresses (as a load balancer or the viewer's config would).
  auto run = [&](std::size_t first, const char* what, const std::function<void()>& after_kill) {
    std::string why;
    auto v = test::TestClient::Connect(addresses[first], protocol::kRoleViewer, &why);
    ASSERT_TRUE(v) << why;
    ASSERT_TRUE(WaitForStream(*v, "hand"));
    v->Subscribe(v->StreamId("hand"), 0);
    ASSERT_TRUE(v->WaitFor([&] { return DecodedSince(*v, 0) > 10; }, std::chrono::seconds(10)));
    const auto killed = Clock::now();
    e1->Kill();
    after_kill();
    v->WaitFor([&] { return !v->closed().empty(); }, std::chrono::seconds(5));
    ASSERT_NE(v->closed(), "") << "the viewer sees its edge go";
    // Reconnect: the addresses in turn, from the one after the lost edge, every 100 ms.
    std::unique_ptr<test::TestClient> again;
    for (std::size_t i = first + 1; !again && Clock::now() - killed < std::chrono::seconds(20);
         ++i) {
      again =
          test::TestClient::Connect(addresses[i % addresses.size()], protocol::kRoleViewer, &why);
      if (!again) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    ASSERT_TRUE(again) << why;
    ASSERT_TRUE(WaitForStream(*again, "hand"));
    again->Subscribe(again->StreamId("hand"), 0);
    ASSERT_TRUE(
        again->WaitFor([&] { return DecodedSince(*again, 0) > 0; }, std::chrono::seconds(10)));
    const double ms = Ms(Clock::now() - killed);
    std::printf("[ figure ] edge killed -> viewer decoding again %s: %.0f ms\n", what, ms);
    EXPECT_LT(ms, 10000.0);
  };
  run(0, "through the other edge", [] {});
  // Same address: the edge comes back on its port (a supervisor restarting it).
  e1 = std::make_unique<ServerProcess>(e1_args, false);
  ASSERT_TRUE(e1->up()) << e1->output;
  run(0, "through the same address after a restart",
      [&] { e1 = std::make_unique<ServerProcess>(e1_args, false); });
}

TEST_F(Cluster, LosingOneOfThreeNatsNodesIsAShortGap) {
  const int p1 = FreePort(), p2 = FreePort(), p3 = FreePort(), r1 = FreePort(), r2 = FreePort(),
            r3 = FreePort();
  std::vector<std::unique_ptr<NatsProcess>> nats;
  nats.push_back(std::make_unique<NatsProcess>(p1, r1, std::vector<int>{r2, r3}));
  nats.push_back(std::make_unique<NatsProcess>(p2, r2, std::vector<int>{r1, r3}));
  nats.push_back(std::make_unique<NatsProcess>(p3, r3, std::vector<int>{r1, r2}));
  for (auto& n : nats) ASSERT_TRUE(n->up()) << n->Log();
  const std::string all = nats[0]->url() + "," + nats[1]->url() + "," + nats[2]->url();
  ServerProcess compute(Node("compute", "c1", all));
  ServerProcess edge(Node("edge", "e1", all));
  ASSERT_TRUE(compute.up() && edge.up());
  auto v = Viewer(edge);
  ASSERT_TRUE(v && WaitForStream(*v, "hand", std::chrono::seconds(20)))
      << "the cluster forms and routes announcements";
  v->Subscribe(v->StreamId("hand"), 0);
  ASSERT_TRUE(v->WaitFor([&] { return DecodedSince(*v, 0) > 30; }, std::chrono::seconds(10)));
  // Kill the NATS node the edge is on (the worse case: its subscriptions move with it).
  std::string on;
  ASSERT_TRUE(
      v->WaitFor([&] { return !(on = ConnectedNats(edge)).empty(); }, std::chrono::seconds(5)));
  const std::size_t before = v->frames.size();
  for (auto& n : nats)
    if (n->url() == on) n->Kill();
  v->Pump(std::chrono::seconds(4));
  const std::size_t after = v->frames.size() - before;
  const double gap = MaxGapMs(*v, before > 0 ? before - 1 : 0);
  std::printf(
      "[ figure ] NATS node %s killed: longest gap between frames %.0f ms; %zu frames in the next "
      "4 s (60 Hz: 240)\n",
      on.c_str(), gap, after);
  EXPECT_TRUE(v->closed().empty()) << "the viewer's connection to its edge is not affected";
  EXPECT_TRUE(v->removed.empty()) << "no stream is taken for gone";
  EXPECT_GT(after, 120u) << "frames continue through another NATS node";
  EXPECT_LT(gap, 3000.0);
  const std::string now_on = ConnectedNats(edge);
  EXPECT_FALSE(now_on.empty());
  EXPECT_NE(now_on, on);
}

TEST_F(Cluster, AKilledComputeNodesStreamsAreAnnouncedGoneOrTakenOver) {
  NatsProcess nats(FreePort());
  auto c1 = std::make_unique<ServerProcess>(Node("compute", "c1", nats.url()));
  ServerProcess edge(Node("edge", "e1", nats.url()));
  ASSERT_TRUE(c1->up() && edge.up());
  {
    auto v = Viewer(edge);
    ASSERT_TRUE(v && WaitForStream(*v, "hand"));
    const std::uint32_t id = v->StreamId("hand");
    v->Subscribe(id, 0);
    ASSERT_TRUE(v->WaitFor([&] { return DecodedSince(*v, 0) > 10; }, std::chrono::seconds(10)));
    const auto killed = Clock::now();
    c1->Kill();
    ASSERT_TRUE(v->WaitFor(
        [&] { return std::find(v->removed.begin(), v->removed.end(), id) != v->removed.end(); },
        std::chrono::seconds(10)))
        << "the viewer is told its stream is gone";
    std::printf(
        "[ figure ] compute node killed -> STREAM_REMOVED at the viewer: %.0f ms (node timeout 2 "
        "s)\n",
        Ms(Clock::now() - killed));
    EXPECT_TRUE(v->streams.empty());
    EXPECT_TRUE(v->closed().empty()) << "the viewer stays connected to its edge";
    // The node comes back: its streams are offered again, under new ids.
    c1 = std::make_unique<ServerProcess>(Node("compute", "c1", nats.url()));
    ASSERT_TRUE(c1->up());
    ASSERT_TRUE(WaitForStream(*v, "hand"));
    EXPECT_NE(v->StreamId("hand"), id);
  }
  // A standby running the same streams takes them over: the viewer keeps its stream.
  ServerProcess c2(Node("compute", "c2", nats.url()));
  ASSERT_TRUE(c2.up());
  auto v = Viewer(edge);
  ASSERT_TRUE(v && WaitForStream(*v, "hand"));
  const std::uint32_t id = v->StreamId("hand");
  v->Subscribe(id, 0);
  ASSERT_TRUE(v->WaitFor([&] { return DecodedSince(*v, 0) > 10; }, std::chrono::seconds(10)));
  std::this_thread::sleep_for(std::chrono::milliseconds(700));  // c2's announcements reach the edge
  const bool c1_owns =
      Http(edge.http_port, "/api/streams").find("\"compute_node\": \"c1\"") != std::string::npos;
  ASSERT_TRUE(c1_owns) << Http(edge.http_port, "/api/streams");
  const std::size_t before = v->frames.size();
  const auto killed = Clock::now();
  c1->Kill();
  v->Pump(std::chrono::seconds(5));
  ASSERT_GT(v->frames.size(), before + 60) << "frames continue from the standby";
  const double gap = MaxGapMs(*v, before > 0 ? before - 1 : 0);
  std::printf(
      "[ figure ] compute node killed, standby took over: longest gap %.0f ms (node timeout 2 s)\n",
      gap);
  (void)killed;
  EXPECT_TRUE(v->removed.empty()) << "a stream taken over is not removed";
  EXPECT_EQ(v->StreamId("hand"), id) << "and keeps its id";
  EXPECT_TRUE(v->frames[before].header.keyframe || v->frames.back().decoded);
  std::size_t decoded_after = DecodedSince(*v, before);
  EXPECT_GT(decoded_after, 60u) << "the standby's frames decode (a keyframe first)";
  EXPECT_NE(Http(edge.http_port, "/api/streams").find("\"compute_node\": \"c2\""),
            std::string::npos);
  EXPECT_NE(Http(edge.http_port, "/metrics").find("handcast_edge_takeovers_total"),
            std::string::npos);
}

TEST_F(Cluster, AStalledEdgeDoesNotStallTheOthers) {
  // write_deadline: the NATS server cuts off a client that does not read for 2 s (slow consumer).
  const std::string conf = TempPath("nats-slow.conf");
  { std::ofstream(conf) << "write_deadline: \"2s\"\n"; }
  const int monitor = FreePort();
  NatsProcess nats(FreePort(), 0, {}, "-c " + conf + " -m " + std::to_string(monitor));
  ASSERT_TRUE(nats.up()) << nats.Log();
  ServerProcess compute(Node("compute", "c1", nats.url()));
  ServerProcess healthy(Node("edge", "e1", nats.url())), stalled(Node("edge", "e2", nats.url()));
  ASSERT_TRUE(compute.up() && healthy.up() && stalled.up());
  auto a = Viewer(healthy), b = Viewer(stalled);
  ASSERT_TRUE(a && b && WaitForStream(*a, "hand") && WaitForStream(*b, "hand"));
  a->Subscribe(a->StreamId("hand"), 2);  // the biggest frames (~40 KB at 60 Hz)
  b->Subscribe(b->StreamId("hand"), 2);
  ASSERT_TRUE(a->WaitFor([&] { return DecodedSince(*a, 0) > 20; }, std::chrono::seconds(10)));
  ASSERT_TRUE(b->WaitFor([&] { return DecodedSince(*b, 0) > 20; }, std::chrono::seconds(10)));
  const std::size_t before = a->frames.size();
  kill(stalled.pid(), SIGSTOP);
  a->Pump(std::chrono::seconds(5));
  kill(stalled.pid(), SIGCONT);
  const std::size_t during = a->frames.size() - before;
  const double gap = MaxGapMs(*a, before);
  std::printf(
      "[ figure ] one edge stalled 5 s: the other edge's viewer got %zu frames (60 Hz: 300), "
      "longest gap %.0f ms\n",
      during, gap);
  EXPECT_GT(during, 200u) << "the healthy edge keeps its frame rate";
  EXPECT_LT(gap, 1000.0);
  // The stalled edge comes back: the NATS server cut it off (slow consumer) or it catches up;
  // either way its viewer gets frames again and the edge reports it.
  const std::size_t b_before = b->frames.size();
  ASSERT_TRUE(
      b->WaitFor([&] { return b->frames.size() > b_before + 30; }, std::chrono::seconds(15)))
      << stalled.Output();
  const std::string varz =
      Shell("curl -s --max-time 5 http://127.0.0.1:" + std::to_string(monitor) + "/varz").output;
  std::smatch m;
  const bool found = std::regex_search(varz, m, std::regex("\"slow_consumers\": (\\d+)"));
  const std::string metrics = Http(stalled.http_port, "/metrics");
  std::smatch r;
  std::regex_search(metrics, r, std::regex("handcast_nats_reconnects_total (\\d+)"));
  std::printf("[ figure ] NATS server slow consumers: %s; the stalled edge reconnected %s times\n",
              found ? std::string(m[1]).c_str() : "?",
              r.size() > 1 ? std::string(r[1]).c_str() : "?");
  EXPECT_TRUE(found) << varz;
}

}  // namespace
}  // namespace handcast

namespace handcast {
namespace {

TEST_F(Cluster, BadClusterFlagsAreRefusedWithTheReason) {
  for (const auto& [args, says] : std::vector<std::pair<std::string, std::string>>{
           {"--role edge", "--role edge needs --nats"},
           {"--role compute --nats http://x:1", "is not a nats:// or tls:// URL"},
           {"--role compute --nats nats://@x:1", "has empty credentials"},
           {"--role edge --nats nats://edge:hunter2@h:99999",
            "'nats://***@h:99999' has a bad port"},
           {"--role edge --nats nats://h:99999", "bad port"},
           {"--nats nats://127.0.0.1:4222", "--nats needs --role compute or edge"},
           {"--role edge --nats nats://127.0.0.1:4222 --node-name a.b", "--node-name"},
           {"--role middle", "role"}}) {
    const auto r = Shell(std::string(HANDCAST_SERVER_BIN) + " --port 0 --tcp-port 0 " + args);
    EXPECT_NE(r.exit_code, 0) << args;
    EXPECT_NE(r.output.find(says), std::string::npos) << args << "\n" << r.output;
  }
}

// What NATS answers a client that connects (as `user`, or as nobody) and publishes `payload` on
// `subject` (with a Handcast-Node header when `node_header` is given): its first line after INFO
// ("PONG" when it took it, else the -ERR).
std::string NatsSays(int port, const std::string& user, const std::string& password,
                     const std::string& subject, const std::string& node_header = "",
                     const std::string& payload = "forge") {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  timeval tv{3, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(fd);
    return "(cannot connect)";
  }
  auto read_some = [fd] {
    char buf[4096];
    const ssize_t n = recv(fd, buf, sizeof buf, 0);
    return n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string();
  };
  std::string got = read_some();  // INFO
  const std::string auth =
      user.empty() ? "" : ",\"user\":\"" + user + "\",\"pass\":\"" + password + "\"";
  std::string out = "CONNECT {\"verbose\":false,\"headers\":true" + auth + "}\r\n";
  if (node_header.empty()) {
    out += "PUB " + subject + " " + std::to_string(payload.size()) + "\r\n";
  } else {
    const std::string headers = "NATS/1.0\r\nHandcast-Node: " + node_header + "\r\n\r\n";
    out += "HPUB " + subject + " " + std::to_string(headers.size()) + " " +
           std::to_string(headers.size() + payload.size()) + "\r\n" + headers;
  }
  out += payload + "\r\nPING\r\n";
  (void)send(fd, out.data(), out.size(), MSG_NOSIGNAL);
  got.clear();
  while (got.find("PONG") == std::string::npos && got.find("-ERR") == std::string::npos) {
    const std::string more = read_some();
    if (more.empty()) break;
    got += more;
  }
  close(fd);
  const auto err = got.find("-ERR");
  return err != std::string::npos ? got.substr(err, got.find('\r', err) - err)
                                  : (got.empty() ? "(closed)" : got);
}

// A STREAM_LIST of one stream `name`, as a compute node announces it.
std::string AnnouncementOf(const std::string& name) {
  protocol::StreamInfo info;
  info.stream_id = 1;
  info.name = name;
  info.vertex_counts = {64};
  std::vector<std::uint8_t> bytes;
  protocol::EncodeMessage(protocol::StreamList{{info}}, bytes);
  return std::string(bytes.begin(), bytes.end());
}

// NATS with the example cluster's accounts (configs/cluster/accounts.conf): each node connects
// with its user (in the URL), a wrong password is refused and said so, an edge cannot pose as a
// compute node (its announcements and frames are refused by NATS), and a compute node's
// credential speaks for its own node only: c1's cannot publish c2's frames, states or
// announcements (NATS refuses), and what it announces on its own subject naming c2 the edge
// refuses. Viewers go on throughout.
TEST_F(Cluster, AuthenticatedNatsLetsEachRoleSayOnlyItsPart) {
  const std::string dir = TempPath("nats-auth");
  std::filesystem::create_directories(dir);
  std::filesystem::copy_file(std::string(HANDCAST_SOURCE_DIR) + "/configs/cluster/accounts.conf",
                             dir + "/accounts.conf",
                             std::filesystem::copy_options::overwrite_existing);
  std::ofstream(dir + "/nats.conf") << "include ./accounts.conf\n";
  setenv("HANDCAST_NATS_C1_PASSWORD", "cOnesecret", 1);
  setenv("HANDCAST_NATS_C2_PASSWORD", "cTwosecret", 1);
  setenv("HANDCAST_NATS_EDGE_PASSWORD", "edgesecret", 1);
  const int port = FreePort();
  NatsProcess nats(port, 0, {}, "-c " + dir + "/nats.conf");
  ASSERT_TRUE(nats.up()) << nats.Log();
  const std::string hostport = "127.0.0.1:" + std::to_string(port);
  ServerProcess compute(Node("compute", "c1", "nats://compute-c1:cOnesecret@" + hostport));
  ASSERT_TRUE(compute.up()) << compute.output;
  ServerProcess edge(Node("edge", "e1", "nats://edge:edgesecret@" + hostport));
  ASSERT_TRUE(edge.up()) << edge.output;
  auto v = Viewer(edge);
  ASSERT_TRUE(v && WaitForStream(*v, "hand")) << edge.Output();
  v->Subscribe(v->StreamId("hand"), 0);
  ASSERT_TRUE(v->WaitFor([&] { return DecodedSince(*v, 0) > 5; }, std::chrono::seconds(10)));
  // The password never shows: not in the log, not in /metrics.
  EXPECT_EQ(edge.Output().find("edgesecret"), std::string::npos) << edge.Output();
  EXPECT_EQ(Http(edge.http_port, "/metrics").find("edgesecret"), std::string::npos);

  // A wrong password: the node ends at start saying why (only "no server answers" is retried).
  const auto wrong = Shell(std::string(HANDCAST_SERVER_BIN) + " --port 0 --tcp-port 0 " +
                           Node("edge", "e2", "nats://edge:guess@" + hostport));
  EXPECT_EQ(wrong.exit_code, 2);
  EXPECT_NE(wrong.output.find("NATS connect: Authentication Violation: Authorization Violation"),
            std::string::npos)
      << wrong.output;
  EXPECT_EQ(wrong.output.find("guess"), std::string::npos) << wrong.output;
  // Another node's credential is not this node's: c2's user cannot announce as c1.
  EXPECT_NE(NatsSays(port, "compute-c2", "cTwosecret", "handcast.c1.announce", "c1",
                     AnnouncementOf("hand"))
                .find("Permissions Violation"),
            std::string::npos);

  // No user, or the edge's user posing as c1: refused by NATS.
  EXPECT_NE(NatsSays(port, "", "", "handcast.c1.announce").find("Authorization Violation"),
            std::string::npos);
  for (const std::string& subject :
       {std::string("handcast.c1.announce"), std::string("handcast.c1.hand.0.frame"),
        std::string("handcast.c1.hand.state")})
    EXPECT_NE(NatsSays(port, "edge", "edgesecret", subject).find("Permissions Violation"),
              std::string::npos)
        << subject;
  // c1's credential posing as c2 (announcing, frames, states, a node never heard of): refused
  // by NATS.
  for (const std::string& subject :
       {std::string("handcast.c2.announce"), std::string("handcast.c2.hand.0.frame"),
        std::string("handcast.c2.hand.state"), std::string("handcast.ghost.hand.0.frame"),
        std::string("handcast.c2.interest")})
    EXPECT_NE(NatsSays(port, "compute-c1", "cOnesecret", subject, "c2", AnnouncementOf("ghost"))
                  .find("Permissions Violation"),
              std::string::npos)
        << subject;
  // What c1 may publish, its own subjects, cannot speak for c2 either: an announcement on
  // handcast.c1.announce naming c2 is refused by the edge (counted), and frames of a stream c1
  // never announced reach no viewer.
  EXPECT_NE(NatsSays(port, "compute-c1", "cOnesecret", "handcast.c1.announce", "c2",
                     AnnouncementOf("ghost"))
                .find("PONG"),
            std::string::npos);
  EXPECT_NE(NatsSays(port, "compute-c1", "cOnesecret", "handcast.c1.ghost.0.frame").find("PONG"),
            std::string::npos);
  const std::size_t before = v->frames.size();
  EXPECT_TRUE(v->WaitFor([&] { return DecodedSince(*v, before) > 20; }, std::chrono::seconds(5)));
  EXPECT_EQ(DecodedSince(*v, before), v->frames.size() - before);  // every frame decodes
  EXPECT_TRUE(v->errors.empty());
  EXPECT_EQ(Http(edge.http_port, "/api/streams").find("ghost"), std::string::npos);
  EXPECT_EQ(v->StreamId("ghost"), 0u);
  EXPECT_NE(Http(edge.http_port, "/metrics").find("handcast_edge_refused_announcements_total 1"),
            std::string::npos)
      << Http(edge.http_port, "/metrics");
  EXPECT_NE(edge.Output().find("an announcement on handcast.c1.announce naming node 'c2' was "
                               "refused"),
            std::string::npos)
      << edge.Output();
  EXPECT_NE(Http(edge.http_port, "/api/streams").find("\"hand\""), std::string::npos);

  // What c1's user may take and answer: a PLAYBACK_CONTROL through the edge (a request on
  // handcast.c1.hand.control), its reply and the PLAYBACK_STATE on handcast.c1.hand.state.
  auto ctl = Viewer(edge, protocol::kRoleViewer | protocol::kRoleController);
  ASSERT_TRUE(ctl && WaitForStream(*ctl, "hand"));
  ctl->Control(ctl->StreamId("hand"), protocol::PlaybackAction::kPause);
  ASSERT_TRUE(ctl->WaitFor([&] { return !ctl->playback.empty() && !ctl->playback.back().playing; },
                           std::chrono::seconds(5)));
  ctl->Control(ctl->StreamId("hand"), protocol::PlaybackAction::kPlay);
  EXPECT_TRUE(ctl->WaitFor([&] { return ctl->playback.back().playing; }, std::chrono::seconds(5)));
  EXPECT_TRUE(ctl->errors.empty());
  EXPECT_EQ(nats.Log().find("Subscription Violation"), std::string::npos) << nats.Log();
}

// NATS in TLS (certificates made by openssl, tests/integration/make_test_certificates.sh): nodes
// given --nats-ca connect and serve; a node without the CA, or with another, ends at start
// naming the certificate it could not verify.
TEST_F(Cluster, NatsOverTlsWithTheCaGiven) {
  const std::string dir = TempPath("nats-tls");
  std::filesystem::create_directories(dir);
  const auto made = Shell(std::string(HANDCAST_SOURCE_DIR) +
                          "/tests/integration/make_test_certificates.sh " + dir);
  ASSERT_EQ(made.exit_code, 0) << made.output;
  std::ofstream(dir + "/nats.conf")
      << "tls {\n  cert_file: \"" << dir << "/server.crt\"\n  key_file: \"" << dir
      << "/server.key\"\n}\n";
  const int port = FreePort();
  NatsProcess nats(port, 0, {}, "-c " + dir + "/nats.conf");
  ASSERT_TRUE(nats.up()) << nats.Log();
  const std::string url = "tls://127.0.0.1:" + std::to_string(port);
  const std::string ca = " --nats-ca " + dir + "/ca.crt";
  ServerProcess compute(Node("compute", "c1", url, ca));
  ASSERT_TRUE(compute.up()) << compute.output;
  ServerProcess edge(Node("edge", "e1", url, ca));
  ASSERT_TRUE(edge.up()) << edge.output;
  auto v = Viewer(edge);
  ASSERT_TRUE(v && WaitForStream(*v, "hand")) << edge.Output();
  v->Subscribe(v->StreamId("hand"), 0);
  EXPECT_TRUE(v->WaitFor([&] { return DecodedSince(*v, 0) > 5; }, std::chrono::seconds(10)));
  EXPECT_NE(ConnectedNats(edge).find("tls://127.0.0.1:"), std::string::npos);
  for (const std::string& other : {std::string(), " --nats-ca " + dir + "/selfsigned.crt"}) {
    const auto r = Shell(std::string(HANDCAST_SERVER_BIN) + " --port 0 --tcp-port 0 " +
                         Node("edge", "e2", url, other));
    EXPECT_EQ(r.exit_code, 2) << other;
    EXPECT_NE(r.output.find("NATS connect: SSL Error"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("unable to get local issuer certificate"), std::string::npos)
        << r.output;
  }
}

// The number of routes a NATS node has (its monitoring port's /routez), -1 when it cannot say.
int NatsRoutes(int monitor) {
  const std::string routez = Http(std::to_string(monitor), "/routez");
  std::smatch m;
  return std::regex_search(routez, m, std::regex("\"num_routes\": (\\d+)")) ? std::stoi(m[1]) : -1;
}

// The routes between NATS nodes in TLS, as in the example cluster (configs/cluster/nats-N.conf):
// each node presents its certificate (made by openssl, make_test_certificates.sh) and verifies
// the other's against the CA; clients connect in TLS too (tls://, --nats-ca). A compute node on
// one NATS node and an edge on the other: the frames cross the TLS route. A nats-server routing
// in plain text, and one whose certificate no CA of the cluster signed, are refused (no route,
// "TLS route handshake error" in the node's log) while the viewer goes on.
TEST_F(Cluster, NatsRoutesAreTlsAndFramesCrossThem) {
  const std::string dir = TempPath("nats-routes");
  std::filesystem::create_directories(dir);
  const auto made = Shell(std::string(HANDCAST_SOURCE_DIR) +
                          "/tests/integration/make_test_certificates.sh " + dir + " nats-a nats-b");
  ASSERT_EQ(made.exit_code, 0) << made.output;
  // A node's config: TLS for clients and for routes, with certificate NAME and CA `ca`.
  const auto config = [&](const std::string& name, const std::string& ca) {
    const std::string path = dir + "/" + name + ".conf";
    const std::string files =
        "cert_file: \"" + dir + "/" + name + ".crt\", key_file: \"" + dir + "/" + name + ".key\"";
    std::ofstream(path) << "tls { " << files << ", timeout: 2 }\ncluster {\n  tls { " << files
                        << ", ca_file: \"" << dir << "/" << ca
                        << "\", verify: true, timeout: 2 }\n}\n";
    return path;
  };
  const int pa = FreePort(), pb = FreePort(), ra = FreePort(), rb = FreePort(), ma = FreePort(),
            mb = FreePort();
  NatsProcess a(pa, ra, {rb}, "-c " + config("nats-a", "ca.crt") + " -m " + std::to_string(ma));
  NatsProcess b(pb, rb, {ra}, "-c " + config("nats-b", "ca.crt") + " -m " + std::to_string(mb));
  ASSERT_TRUE(a.up() && b.up()) << a.Log() << b.Log();
  const auto deadline = Clock::now() + std::chrono::seconds(15);
  while ((NatsRoutes(ma) < 1 || NatsRoutes(mb) < 1) && Clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_EQ(NatsRoutes(ma), 1) << a.Log();
  ASSERT_EQ(NatsRoutes(mb), 1) << b.Log();
  EXPECT_EQ(a.Log().find("TLS route handshake error"), std::string::npos) << a.Log();

  const std::string ca = " --nats-ca " + dir + "/ca.crt";
  ServerProcess compute(Node("compute", "c1", "tls://127.0.0.1:" + std::to_string(pa), ca));
  ASSERT_TRUE(compute.up()) << compute.output;
  ServerProcess edge(Node("edge", "e1", "tls://127.0.0.1:" + std::to_string(pb), ca));
  ASSERT_TRUE(edge.up()) << edge.output;
  auto v = Viewer(edge);
  ASSERT_TRUE(v && WaitForStream(*v, "hand")) << edge.Output();
  v->Subscribe(v->StreamId("hand"), 0);
  ASSERT_TRUE(v->WaitFor([&] { return DecodedSince(*v, 0) > 5; }, std::chrono::seconds(10)))
      << edge.Output();
  EXPECT_NE(ConnectedNats(compute).find(std::to_string(pa)), std::string::npos);
  EXPECT_NE(ConnectedNats(edge).find(std::to_string(pb)), std::string::npos);

  // Routes into node a without TLS, and with the self-signed certificate (its own CA).
  const int pp = FreePort(), rp = FreePort(), mp = FreePort(), pr = FreePort(), rr = FreePort(),
            mr = FreePort();
  NatsProcess plain(pp, rp, {ra}, "-m " + std::to_string(mp));
  NatsProcess rogue(pr, rr, {ra},
                    "-c " + config("selfsigned", "selfsigned.crt") + " -m " + std::to_string(mr));
  ASSERT_TRUE(plain.up() && rogue.up()) << plain.Log() << rogue.Log();
  const std::size_t before = v->frames.size();
  v->Pump(std::chrono::seconds(3));  // both retry their routes every second
  EXPECT_EQ(NatsRoutes(mp), 0) << plain.Log();
  EXPECT_EQ(NatsRoutes(mr), 0) << rogue.Log();
  EXPECT_EQ(NatsRoutes(ma), 1) << a.Log();
  EXPECT_NE(a.Log().find("TLS route handshake error: tls: first record does not look like a TLS "
                         "handshake"),
            std::string::npos)
      << a.Log();
  EXPECT_NE(rogue.Log().find("TLS route handshake error"), std::string::npos) << rogue.Log();
  EXPECT_GT(DecodedSince(*v, before), 30u) << "the viewer goes on through the TLS route";
}

TEST_F(Cluster, NodesStartBeforeNatsAndConnectWhenItComes) {
  const int port = FreePort();
  const std::string url = "nats://127.0.0.1:" + std::to_string(port);
  ServerProcess edge(Node("edge", "e1", url));
  ASSERT_TRUE(edge.up()) << edge.output;
  EXPECT_NE(Http(edge.http_port, "/healthz").find("not connected to NATS"), std::string::npos)
      << "unhealthy while cut off";
  ServerProcess compute(Node("compute", "c1", url));
  ASSERT_TRUE(compute.up()) << compute.output;
  NatsProcess nats(port);
  ASSERT_TRUE(nats.up());
  auto v = Viewer(edge);
  ASSERT_TRUE(v && WaitForStream(*v, "hand", std::chrono::seconds(20))) << edge.Output();
  v->Subscribe(v->StreamId("hand"), 0);
  EXPECT_TRUE(v->WaitFor([&] { return DecodedSince(*v, 0) > 5; }, std::chrono::seconds(10)));
  EXPECT_EQ(Http(edge.http_port, "/healthz"), "ok\n");
}

}  // namespace
}  // namespace handcast
