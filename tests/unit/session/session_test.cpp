// The protocol session in-process, with fake connections and a fake backend: the handshake
// rules, PING/PONG and the clock, errors counted by code, control messages to subscribers, the
// backend's calls and refusals, the HTTP routes, and /metrics with hostile stream names.
#include "session/session.h"

#include <gtest/gtest.h>

#include <mutex>

#include "protocol/cpp/codec.h"

namespace handcast {
namespace {

using protocol::ErrorCode;

class FakeConnection final : public Connection {
 public:
  explicit FakeConnection(std::uint64_t id) : Connection(id, "fake", Transport::kTcp) {}
  void SendControl(SharedBytes bytes) override {
    std::lock_guard lock(mu_);
    auto m = protocol::DecodeMessage(*bytes);
    ASSERT_TRUE(m.ok()) << m.status().ToString();
    sent_.push_back(std::move(m).value());
  }
  void SendFrame(OutboundFrame frame) override {
    std::lock_guard lock(mu_);
    frames_.push_back(std::move(frame));
  }
  void Close(std::string reason) override {
    std::lock_guard lock(mu_);
    closed_ = reason.empty() ? "closed" : reason;
  }
  void Terminate() override { Close("terminated"); }
  void SetFrameWindow(std::size_t window, bool sparse) override {
    window_ = window;
    sparse_ = sparse;
  }
  void SetStreamWindow(std::uint32_t stream_id, std::size_t window, std::size_t lead,
                       bool ack_every_frame) override {
    std::lock_guard lock(mu_);
    stream_windows_.push_back({stream_id, window, lead, ack_every_frame});
  }
  void Acknowledge(std::uint32_t stream_id, std::uint64_t sequence) override {
    std::lock_guard lock(mu_);
    if (sequence > highest_sent) {
      refused_.emplace_back(stream_id, sequence);
      return;
    }
    acked_.emplace_back(stream_id, sequence);
  }
  // Tells the session of the refused acknowledgements, as the real connection does on its strand
  // (NetHooks::ack_refused).
  void RunRefused(const NetHooks& hooks, const ConnectionPtr& self) {
    std::vector<std::pair<std::uint32_t, std::uint64_t>> r;
    {
      std::lock_guard lock(mu_);
      r.swap(refused_);
    }
    for (const auto& [stream_id, sequence] : r) hooks.ack_refused(self, stream_id, sequence);
  }
  std::size_t window_ = 0;
  bool sparse_ = false;
  struct StreamWindow {
    std::uint32_t stream_id;
    std::size_t window, lead;
    bool ack_every_frame;
  };
  std::vector<StreamWindow> stream_windows_;
  std::uint64_t highest_sent = 100;
  std::vector<std::pair<std::uint32_t, std::uint64_t>> acked_;
  std::vector<std::pair<std::uint32_t, std::uint64_t>> refused_;

  std::vector<protocol::Message> Take() {
    std::lock_guard lock(mu_);
    return std::exchange(sent_, {});
  }
  std::string closed() {
    std::lock_guard lock(mu_);
    return closed_;
  }

 private:
  std::mutex mu_;
  std::vector<protocol::Message> sent_;
  std::vector<OutboundFrame> frames_;
  std::string closed_;
};

template <typename T>
std::vector<T> Of(const std::vector<protocol::Message>& all) {
  std::vector<T> out;
  for (const auto& m : all)
    if (auto* t = std::get_if<T>(&m)) out.push_back(*t);
  return out;
}

class FakeBackend final : public SessionBackend {
 public:
  std::uint32_t Capabilities() const override { return protocol::kCapPlaybackControl; }
  protocol::StreamList List() const override {
    protocol::StreamList l;
    for (const auto& [id, name] : streams) {
      protocol::StreamInfo info;
      info.stream_id = id;
      info.name = name;
      info.rig = "rig";
      info.vertex_counts = {3};
      l.streams.push_back(info);
    }
    return l;
  }
  Subscribed Subscribe(const ConnectionPtr&, const ClientView& client,
                       const protocol::Subscribe& s) override {
    last_client = client;
    last_subscribe = s;
    for (const auto& [id, name] : streams)
      if (id == s.stream_id || (s.stream_id == 0 && name == s.stream_name)) return {id, {}};
    return {0,
            Refuse(ErrorCode::kUnknownStream, "no such stream", protocol::MessageType::kSubscribe)};
  }
  void Unsubscribe(const ConnectionPtr&, std::uint32_t id) override { unsubscribed.push_back(id); }
  Refusal RequestKeyframe(const ConnectionPtr&, const protocol::KeyframeRequest&) override {
    return std::nullopt;
  }
  Refusal Control(const ConnectionPtr&, const ClientView& client,
                  const protocol::PlaybackControl& pc) override {
    last_client = client;
    if (!client.controller())
      return Refuse(ErrorCode::kForbidden, "needs the controller role",
                    protocol::MessageType::kPlaybackControl, pc.stream_id);
    return std::nullopt;
  }
  Refusal Record(const ConnectionPtr&, const ClientView&, const protocol::RecordControl&) override {
    return Refuse(ErrorCode::kInvalidArgument, "no recording",
                  protocol::MessageType::kRecordControl);
  }
  Refusal Publish(const ConnectionPtr&, const ClientView& client,
                  const protocol::PublishSample&) override {
    last_client = client;
    ++published;
    return std::nullopt;
  }
  void Closed(const ConnectionPtr& c, std::span<const std::uint32_t> subscriptions,
              std::string_view) override {
    closed[c->id()] = {subscriptions.begin(), subscriptions.end()};
  }
  std::optional<std::string> Unhealthy() const override { return unhealthy; }
  std::string StreamsJson() const override { return "{\"streams\": []}\n"; }
  void WriteMetrics(MetricsWriter& w) const override {
    w.Family("handcast_stream_viewers", MetricType::kGauge, "Viewers subscribed.");
    for (const auto& [id, name] : streams) w.Sample(std::uint64_t{id}, {{"stream", name}});
  }

  std::vector<std::pair<std::uint32_t, std::string>> streams = {{1, "hand"}, {2, "finger"}};
  std::optional<std::string> unhealthy;
  ClientView last_client;
  protocol::Subscribe last_subscribe;
  std::vector<std::uint32_t> unsubscribed;
  std::map<std::uint64_t, std::vector<std::uint32_t>> closed;
  int published = 0;
};

std::vector<std::uint8_t> Bytes(const protocol::Message& m) {
  std::vector<std::uint8_t> out;
  protocol::EncodeMessage(m, out);
  return out;
}

class SessionTest : public ::testing::Test {
 protected:
  std::shared_ptr<FakeConnection> Open(std::uint64_t id) {
    auto c = std::make_shared<FakeConnection>(id);
    hooks_.on_open(c);
    return c;
  }
  void Receive(const std::shared_ptr<FakeConnection>& c, const protocol::Message& m) {
    const auto bytes = Bytes(m);
    hooks_.on_message(c, bytes);
  }
  std::shared_ptr<FakeConnection> Welcomed(std::uint64_t id, std::uint8_t roles,
                                           std::uint32_t capabilities = 0) {
    auto c = Open(id);
    protocol::Hello hello;
    hello.roles = roles;
    hello.capabilities = capabilities;
    hello.token = "secret";
    Receive(c, hello);
    c->Take();
    return c;
  }

  FakeBackend backend_;
  Session session_{backend_, SessionOptions{"secret", false, std::chrono::seconds(0)}};
  NetHooks hooks_ = session_.Hooks();
};

TEST_F(SessionTest, HelloGetsWelcomeThenTheStreamList) {
  auto c = Open(7);
  protocol::Hello hello;
  hello.roles = protocol::kRoleViewer;
  hello.capabilities = protocol::kCapStretch;
  Receive(c, hello);
  const auto sent = c->Take();
  ASSERT_EQ(sent.size(), 2u);
  const auto& w = std::get<protocol::Welcome>(sent[0]);
  EXPECT_EQ(w.roles, protocol::kRoleViewer);
  EXPECT_NE(w.session_id, 0u);
  EXPECT_TRUE(w.capabilities & protocol::kCapDeltaFrames);
  EXPECT_TRUE(w.capabilities & protocol::kCapPlaybackControl);  // the backend's
  EXPECT_EQ(std::get<protocol::StreamList>(sent[1]).streams.size(), 2u);
  EXPECT_EQ(c->closed(), "");
}

TEST_F(SessionTest, TheFirstMessageMustBeHello) {
  auto c = Open(1);
  Receive(c, protocol::Ping{5});
  const auto errors = Of<protocol::Error>(c->Take());
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].code, ErrorCode::kNotAuthenticated);
  EXPECT_NE(c->closed(), "");
  EXPECT_EQ(session_.errors_sent(ErrorCode::kNotAuthenticated), 1u);
}

TEST_F(SessionTest, PublisherNeedsTheToken) {
  auto c = Open(1);
  protocol::Hello hello;
  hello.roles = protocol::kRolePublisher;
  hello.token = "wrong";
  Receive(c, hello);
  const auto errors = Of<protocol::Error>(c->Take());
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].code, ErrorCode::kNotAuthenticated);
  EXPECT_EQ(errors[0].text, "wrong token");
  EXPECT_NE(c->closed(), "");
  // Not welcomed: what it sends next is refused too.
  auto again = Open(2);
  hello.token = "";
  Receive(again, hello);
  EXPECT_EQ(Of<protocol::Error>(again->Take()).at(0).text, "this server needs a token");
}

TEST_F(SessionTest, ViewerNeedsNoTokenAndASecondHelloIsRefused) {
  auto c = Open(3);
  Receive(c, protocol::Hello{});
  EXPECT_EQ(Of<protocol::Welcome>(c->Take()).size(), 1u);
  Receive(c, protocol::Hello{});
  const auto errors = Of<protocol::Error>(c->Take());
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].code, ErrorCode::kUnexpectedMessage);
  EXPECT_EQ(c->closed(), "");  // not a closing error
}

TEST_F(SessionTest, OldProtocolVersionIsRefused) {
  auto c = Open(3);
  protocol::Hello hello;
  hello.protocol_version = 0;
  Receive(c, hello);
  const auto errors = Of<protocol::Error>(c->Take());
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].code, ErrorCode::kUnsupportedVersion);
  EXPECT_NE(c->closed(), "");
}

TEST_F(SessionTest, MalformedBytesAreAnsweredAndCounted) {
  auto c = Welcomed(4, protocol::kRoleViewer);
  const std::vector<std::uint8_t> junk = {0x48, 0x43, 0x10, 0xff};
  hooks_.on_message(c, junk);
  const auto errors = Of<protocol::Error>(c->Take());
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(session_.errors_sent(errors[0].code), 1u);
}

TEST_F(SessionTest, PingIsAnsweredAndPongsGiveTheClockOffset) {
  auto c = Welcomed(5, protocol::kRolePublisher);
  Receive(c, protocol::Ping{123});
  const auto pongs = Of<protocol::Pong>(c->Take());
  ASSERT_EQ(pongs.size(), 1u);
  EXPECT_EQ(pongs[0].ping_send_us, 123u);
  // Our PING (ping_interval 0: every Housekeeping), answered by a client 10 s ahead.
  session_.Housekeeping();
  const auto pings = Of<protocol::Ping>(c->Take());
  ASSERT_EQ(pings.size(), 1u);
  const std::uint64_t ahead = 10'000'000;
  Receive(c, protocol::Pong{pings[0].send_us, pings[0].send_us + ahead, pings[0].send_us + ahead});
  protocol::PublishSample sample;
  sample.stream_id = 1;
  sample.body = protocol::SampleJson{"{}"};
  Receive(c, sample);
  EXPECT_EQ(backend_.published, 1);
  EXPECT_NEAR(static_cast<double>(backend_.last_client.clock_offset_us), 1e7, 2e6);
  EXPECT_TRUE(backend_.last_client.publisher());
  EXPECT_FALSE(backend_.last_client.controller());
}

TEST_F(SessionTest, ControlMessagesReachSubscribersOnly) {
  auto a = Welcomed(10, protocol::kRoleViewer);
  auto b = Welcomed(11, protocol::kRoleViewer);
  auto other = Welcomed(12, protocol::kRoleViewer);
  protocol::Subscribe sub;
  sub.stream_name = "hand";
  Receive(a, sub);
  sub.stream_name = "";
  sub.stream_id = 1;
  Receive(b, sub);
  EXPECT_TRUE(session_.IsSubscribed(10, 1));
  EXPECT_FALSE(session_.IsSubscribed(12, 1));
  protocol::PlaybackState state;
  state.stream_id = 1;
  session_.SendToSubscribers(1, state, other);  // `also`: the controller that asked
  EXPECT_EQ(Of<protocol::PlaybackState>(a->Take()).size(), 1u);
  EXPECT_EQ(Of<protocol::PlaybackState>(b->Take()).size(), 1u);
  EXPECT_EQ(Of<protocol::PlaybackState>(other->Take()).size(), 1u);
  session_.SendToSubscribers(1, state);
  EXPECT_EQ(Of<protocol::PlaybackState>(other->Take()).size(), 0u);
  a->Take();
  b->Take();
  // Unsubscribed, or the stream forgotten: no more.
  Receive(b, protocol::Unsubscribe{1});
  EXPECT_EQ(backend_.unsubscribed, std::vector<std::uint32_t>{1});
  session_.SendToSubscribers(1, state);
  EXPECT_EQ(Of<protocol::PlaybackState>(a->Take()).size(), 1u);
  EXPECT_EQ(Of<protocol::PlaybackState>(b->Take()).size(), 0u);
  session_.ForgetStream(1);
  session_.SendToSubscribers(1, state);
  EXPECT_EQ(Of<protocol::PlaybackState>(a->Take()).size(), 0u);
}

TEST_F(SessionTest, BroadcastReachesWelcomedClientsOnly) {
  auto welcomed = Welcomed(20, protocol::kRoleViewer);
  auto waiting = Open(21);
  session_.Broadcast(protocol::StreamRemoved{2});
  EXPECT_EQ(Of<protocol::StreamRemoved>(welcomed->Take()).size(), 1u);
  EXPECT_TRUE(waiting->Take().empty());
}

TEST_F(SessionTest, BackendRefusalsAreSentAndCounted) {
  auto c = Welcomed(30, protocol::kRoleViewer);
  protocol::Subscribe sub;
  sub.stream_name = "nope";
  Receive(c, sub);
  protocol::PlaybackControl pc;
  pc.stream_id = 1;
  Receive(c, pc);  // a viewer is not a controller
  const auto errors = Of<protocol::Error>(c->Take());
  ASSERT_EQ(errors.size(), 2u);
  EXPECT_EQ(errors[0].code, ErrorCode::kUnknownStream);
  EXPECT_EQ(errors[1].code, ErrorCode::kForbidden);
  EXPECT_EQ(errors[1].stream_id, 1u);
  EXPECT_FALSE(session_.IsSubscribed(30, 1));
  EXPECT_EQ(session_.errors_sent(ErrorCode::kUnknownStream), 1u);
  EXPECT_EQ(session_.errors_sent(ErrorCode::kForbidden), 1u);
}

TEST_F(SessionTest, EveryErrorCodeIsCounted) {
  // The counters are sized from the code list: the last code counts like any other.
  auto c = Welcomed(31, protocol::kRoleViewer);
  session_.SendError(c, protocol::kLastErrorCode, "too many", 0, 0, true);
  EXPECT_EQ(session_.errors_sent(protocol::kLastErrorCode), 1u);
  EXPECT_NE(session_.MetricsText().find("name=\"too_many_connections\""), std::string::npos);
}

TEST_F(SessionTest, CloseTellsTheBackendItsSubscriptions) {
  auto c = Welcomed(40, protocol::kRoleViewer);
  protocol::Subscribe sub;
  sub.stream_id = 2;
  Receive(c, sub);
  Receive(c, sub);  // twice: one subscription
  hooks_.on_close(c, "gone");
  ASSERT_EQ(backend_.closed.count(40), 1u);
  EXPECT_EQ(backend_.closed[40], std::vector<std::uint32_t>{2});
  EXPECT_EQ(session_.client_count(), 0u);
  hooks_.on_close(c, "gone again");  // once only
  EXPECT_EQ(backend_.closed.size(), 1u);
}

TEST_F(SessionTest, HttpRoutes) {
  HttpRequestInfo r;
  r.target = "/healthz";
  EXPECT_EQ(hooks_.http(r).status, 200);
  backend_.unhealthy = "not connected to NATS";
  const HttpReply down = hooks_.http(r);
  EXPECT_EQ(down.status, 503);
  EXPECT_EQ(down.body, "not connected to NATS\n");
  r.target = "/api/streams?x=1";
  EXPECT_EQ(hooks_.http(r).body, "{\"streams\": []}\n");
  r.target = "/nothing";
  EXPECT_EQ(hooks_.http(r).status, 404);  // falls through to the static files
}

TEST_F(SessionTest, MetricsEscapeHostileStreamNames) {
  backend_.streams = {{1, "a\"b"}, {2, "back\\slash"}, {3, "new\nline"}};
  auto c = Welcomed(50, protocol::kRoleViewer);
  HttpRequestInfo r;
  r.target = "/metrics";
  const std::string text = hooks_.http(r).body;
  EXPECT_NE(text.find("handcast_stream_viewers{stream=\"a\\\"b\"} 1\n"), std::string::npos) << text;
  EXPECT_NE(text.find("handcast_stream_viewers{stream=\"back\\\\slash\"} 2\n"), std::string::npos);
  EXPECT_NE(text.find("handcast_stream_viewers{stream=\"new\\nline\"} 3\n"), std::string::npos);
  EXPECT_NE(text.find("handcast_connections 1\n"), std::string::npos);
  // Every line is a comment or a sample: no line broken by a name.
  std::size_t start = 0;
  while (start < text.size()) {
    const std::size_t end = text.find('\n', start);
    const std::string line = text.substr(start, end - start);
    EXPECT_TRUE(line.starts_with("# ") || line.starts_with("handcast_")) << line;
    start = end + 1;
  }
}

protocol::FrameAck Ack(std::uint32_t stream_id, std::uint64_t sequence) {
  protocol::FrameAck a;
  a.stream_id = stream_id;
  a.sequence = sequence;
  a.bytes = 1000;
  return a;
}

TEST_F(SessionTest, FrameAckCapabilityOpensTheWindow) {
  auto plain = Open(60);
  Receive(plain, protocol::Hello{});
  const auto w = Of<protocol::Welcome>(plain->Take()).at(0);
  EXPECT_TRUE(w.capabilities & protocol::kCapFrameAck);  // what the server offers
  EXPECT_TRUE(w.capabilities & protocol::kCapAutoLod);
  EXPECT_EQ(plain->window_, 0u);  // the client did not ask: no window
  auto acking = Welcomed(61, protocol::kRoleViewer, protocol::kCapFrameAck);
  EXPECT_EQ(acking->window_, 2u);
}

TEST_F(SessionTest, FrameAckReachesTheConnection) {
  auto c = Welcomed(62, protocol::kRoleViewer, protocol::kCapFrameAck);
  protocol::Subscribe sub;
  sub.stream_id = 1;
  Receive(c, sub);
  Receive(c, Ack(1, 7));
  Receive(c, Ack(1, 9));
  EXPECT_EQ(c->acked_, (std::vector<std::pair<std::uint32_t, std::uint64_t>>{{1, 7}, {1, 9}}));
  EXPECT_TRUE(Of<protocol::Error>(c->Take()).empty());
}

TEST_F(SessionTest, BadFrameAcksAreAnsweredAndTheConnectionStays) {
  auto c = Welcomed(63, protocol::kRoleViewer, protocol::kCapFrameAck);
  protocol::Subscribe sub;
  sub.stream_id = 1;
  Receive(c, sub);
  Receive(c, Ack(2, 5));    // not subscribed to stream 2
  Receive(c, Ack(1, 500));  // never sent (the fake has sent up to 100)
  c->RunRefused(hooks_, c);
  const auto errors = Of<protocol::Error>(c->Take());
  ASSERT_EQ(errors.size(), 2u);
  EXPECT_EQ(errors[0].code, ErrorCode::kUnknownStream);
  EXPECT_EQ(errors[1].code, ErrorCode::kInvalidArgument);
  EXPECT_NE(errors[1].text.find("FRAME_ACK.sequence: 500"), std::string::npos) << errors[1].text;
  EXPECT_EQ(c->closed(), "");
  EXPECT_TRUE(c->acked_.empty());
  // Without the capability, a FRAME_ACK is out of place.
  auto plain = Welcomed(64, protocol::kRoleViewer);
  Receive(plain, sub);
  Receive(plain, Ack(1, 5));
  EXPECT_EQ(Of<protocol::Error>(plain->Take()).at(0).code, ErrorCode::kUnexpectedMessage);
}

TEST_F(SessionTest, AFloodOfFrameAcksIsDroppedAndToldOnce) {
  auto c = Welcomed(65, protocol::kRoleViewer, protocol::kCapFrameAck);
  protocol::Subscribe sub;
  sub.stream_id = 1;
  Receive(c, sub);
  for (int i = 0; i < 3000; ++i) Receive(c, Ack(1, 1));
  EXPECT_LE(c->acked_.size(), 1100u);  // the bucket: 1000 a second (plus what refilled)
  EXPECT_GE(c->acked_.size(), 1000u);
  const auto errors = Of<protocol::Error>(c->Take());
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].code, ErrorCode::kRateLimited);
  EXPECT_EQ(c->closed(), "");
}

TEST_F(SessionTest, AutoLodStartsAtTheLowestLevelAndNeedsFrameAck) {
  auto plain = Welcomed(66, protocol::kRoleViewer);
  protocol::Subscribe sub;
  sub.stream_id = 1;
  sub.auto_lod = true;
  sub.lod = 255;
  Receive(plain, sub);
  const auto errors = Of<protocol::Error>(plain->Take());
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].code, ErrorCode::kInvalidArgument);
  EXPECT_FALSE(session_.IsSubscribed(66, 1));
  auto acking = Welcomed(67, protocol::kRoleViewer, protocol::kCapFrameAck);
  Receive(acking, sub);
  EXPECT_TRUE(session_.IsSubscribed(67, 1));
  EXPECT_FALSE(backend_.last_subscribe.auto_lod);  // the backend is asked for a fixed level
  EXPECT_EQ(backend_.last_subscribe.lod, 0);
}

}  // namespace
}  // namespace handcast
