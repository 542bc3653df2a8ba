#include "compute/compute_node.h"

#include <spdlog/spdlog.h>

#include "cluster/subjects.h"
#include "protocol/cpp/codec.h"

namespace handcast {

// A stream's subscriber that is NATS: every FRAME it is handed goes out once on the level's
// subject. The stream treats it as a viewer (keyframe first, then the updates); it never closes.
class ComputeNode::Relay final : public Connection {
 public:
  Relay(std::uint64_t id, NatsBus& bus, std::string subject, std::atomic<std::uint64_t>& frames,
        std::atomic<std::uint64_t>& bytes)
      : Connection(id, "nats:" + subject, Transport::kTcp),
        bus_(bus),
        subject_(std::move(subject)),
        frames_(frames),
        bytes_(bytes) {}

  void SendControl(SharedBytes) override {}
  void SendFrame(OutboundFrame frame) override {  // on the stream's tick thread
    if (!frame.bytes) return;
    if (frame.keyframe) {
      std::lock_guard lock(mu_);
      keyframe_ = frame.bytes;
    }
    if (bus_.Publish(subject_, *frame.bytes).ok()) {
      frames_.fetch_add(1, std::memory_order_relaxed);
      bytes_.fetch_add(frame.bytes->size(), std::memory_order_relaxed);
    }
  }
  void Close(std::string) override {}
  void Terminate() override {}
  SharedBytes keyframe() const {
    std::lock_guard lock(mu_);
    return keyframe_;
  }

 private:
  NatsBus& bus_;
  std::string subject_;
  std::atomic<std::uint64_t>& frames_;
  std::atomic<std::uint64_t>& bytes_;
  mutable std::mutex mu_;
  SharedBytes keyframe_;
};

StatusOr<std::unique_ptr<ComputeNode>> ComputeNode::Start(Hub& hub, const ClusterOptions& options) {
  auto bus = ConnectClusterNode(options, "compute");
  if (!bus.ok()) return bus.status();
  std::unique_ptr<ComputeNode> node(new ComputeNode(hub, options));
  node->bus_ = std::move(bus).value();
  ComputeNode* self = node.get();
  for (Stream* s : hub.streams())
    for (int l = 0; l < static_cast<int>(s->settings().lod_levels.size()); ++l) {
      auto level = std::make_unique<Level>();
      level->stream = s;
      level->lod = l;
      Level* raw = level.get();
      node->levels_.push_back(std::move(level));
      auto sub = node->bus_->Subscribe(
          cluster::KeyframeSubject(options.node, s->name(), l),
          [self, raw](const NatsMessage& m) { self->OnKeyframeRequest(*raw, m); });
      if (!sub.ok()) return sub.status();
      node->subscriptions_.push_back(std::move(sub).value());
    }
  for (Stream* s : hub.streams()) {
    auto sub = node->bus_->Subscribe(cluster::ControlSubject(options.node, s->name()),
                                     [self, s](const NatsMessage& m) { self->OnControl(s, m); });
    if (!sub.ok()) return sub.status();
    node->subscriptions_.push_back(std::move(sub).value());
  }
  auto interest = node->bus_->Subscribe(cluster::InterestSubject(options.node),
                                        [self](const NatsMessage& m) { self->OnInterest(m); });
  if (!interest.ok()) return interest.status();
  node->subscriptions_.push_back(std::move(interest).value());
  node->running_ = true;
  node->loop_ = std::thread([self] { self->Loop(); });
  spdlog::info("compute node {}: {} streams on NATS ({} server{} given)", options.node,
               hub.stream_count(), options.nats.size(), options.nats.size() == 1 ? "" : "s");
  return node;
}

ComputeNode::~ComputeNode() { Stop(); }

void ComputeNode::Stop() {
  if (!running_.exchange(false)) return;
  if (loop_.joinable()) loop_.join();
  Announce(true);
  (void)bus_->Flush(std::chrono::milliseconds(500));
  subscriptions_.clear();
  std::lock_guard lock(mu_);
  for (auto& l : levels_)
    if (l->relay) {
      l->stream->Unsubscribe(l->relay->id());
      l->relay.reset();
    }
}

ComputeNode::Level* ComputeNode::FindLevel(const std::string& stream, int lod) {
  for (auto& l : levels_)
    if (l->lod == lod && l->stream->name() == stream) return l.get();
  return nullptr;
}

void ComputeNode::Loop() {
  using Clock = std::chrono::steady_clock;
  auto next_announce = Clock::now();
  auto next_state = Clock::now();
  while (running_) {
    const auto now = Clock::now();
    if (now >= next_announce) {
      next_announce = now + options_.announce_period;
      Announce(false);
    }
    if (now >= next_state) {
      next_state = now + std::chrono::seconds(1);
      const double t = hub_.NowSeconds();
      for (Stream* s : hub_.streams())
        if (s->replay_source() && s->replay_source()->State(t).playing)
          if (auto p = s->Playback(t)) {
            std::vector<std::uint8_t> bytes;
            protocol::EncodeMessage(*p, bytes);
            (void)bus_->Publish(cluster::StateSubject(options_.node, s->name()), bytes);
          }
    }
    ExpireInterest();
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

void ComputeNode::Announce(bool closing) {
  std::vector<std::uint8_t> bytes;
  protocol::EncodeMessage(closing ? protocol::StreamList{} : hub_.List(), bytes);
  NatsHeaders headers = {{cluster::kNodeHeader, options_.node}};
  if (closing) headers.emplace_back(cluster::kClosingHeader, "1");
  (void)bus_->Publish(cluster::AnnounceSubject(options_.node), bytes, headers);
}

// {"edge": "e1", "levels": [["hand", 1], ...]}: the levels an edge feeds, every second.
void ComputeNode::OnInterest(const NatsMessage& m) {
  interest_messages_.fetch_add(1, std::memory_order_relaxed);
  const auto interest = cluster::ParseInterest(m.data());
  if (!interest) {
    if (bad_messages_.fetch_add(1) % 100 == 0)
      spdlog::warn("compute node {}: malformed interest message ignored", options_.node);
    return;
  }
  const auto now = std::chrono::steady_clock::now();
  std::lock_guard lock(mu_);
  for (const auto& [name, lod] : interest->levels)
    if (Level* level = FindLevel(name, lod)) Want(*level, interest->edge, now);
}

void ComputeNode::Want(Level& level, const std::string& edge,
                       std::chrono::steady_clock::time_point now) {
  level.wanted_by[edge] = now;
  if (level.relay) return;
  static std::atomic<std::uint64_t> next_relay_id{1};
  level.relay =
      std::make_shared<Relay>((std::uint64_t{1} << 62) | next_relay_id.fetch_add(1), *bus_,
                              cluster::FrameSubject(options_.node, level.stream->name(), level.lod),
                              frames_published_, bytes_published_);
  (void)level.stream->Subscribe(level.relay,
                                level.lod);  // the lod exists: levels_ come from the stream
  spdlog::info("compute node {}: stream {} level {} on NATS (edge {})", options_.node,
               level.stream->name(), level.lod, edge);
}

void ComputeNode::ExpireInterest() {
  const auto now = std::chrono::steady_clock::now();
  std::lock_guard lock(mu_);
  for (auto& l : levels_) {
    std::erase_if(l->wanted_by,
                  [&](const auto& e) { return now - e.second > options_.interest_timeout; });
    if (l->wanted_by.empty() && l->relay) {
      l->stream->Unsubscribe(l->relay->id());
      l->relay.reset();
      spdlog::info("compute node {}: stream {} level {} off NATS (no edge asked)", options_.node,
                   l->stream->name(), l->lod);
    }
  }
}

// Request data: the edge's name. Reply: the level's current keyframe (the FRAME every update
// refers to), or nothing when the level has none yet: the relay starts now and the stream sends
// it a keyframe on its next tick, on the frame subject the edge already listens to.
void ComputeNode::OnKeyframeRequest(Level& level, const NatsMessage& m) {
  keyframe_requests_.fetch_add(1, std::memory_order_relaxed);
  if (m.reply().empty()) return;
  SharedBytes keyframe;
  {
    std::string edge(m.data().begin(),
                     m.data().begin() +
                         static_cast<std::ptrdiff_t>(std::min<std::size_t>(m.data().size(), 128)));
    if (edge.empty()) edge.push_back('?');  // (not = "?": GCC 12 -Wrestrict false positive)
    std::lock_guard lock(mu_);
    Want(level, edge, std::chrono::steady_clock::now());
    keyframe = level.relay->keyframe();
    // Chained updates (from_previous): a held keyframe does not fit the next update; the stream
    // makes a new one for every viewer of the level on its next tick instead.
    if (level.stream->settings().codec.delta_format == DeltaFormat::kFromPrevious) {
      level.stream->RequestKeyframe(level.relay->id());
      keyframe.reset();
    }
  }
  const std::string reply(m.reply());
  static const std::vector<std::uint8_t> kEmpty;
  (void)bus_->Publish(reply, keyframe ? std::span<const std::uint8_t>(*keyframe)
                                      : std::span<const std::uint8_t>(kEmpty));
}

void ComputeNode::OnControl(Stream* stream, const NatsMessage& m) {
  control_requests_.fetch_add(1, std::memory_order_relaxed);
  protocol::ErrorCode code = protocol::ErrorCode::kNone;
  auto decoded = protocol::DecodeMessage(m.data(), &code);
  std::vector<std::uint8_t> reply;
  if (!decoded.ok() || !std::holds_alternative<protocol::PlaybackControl>(*decoded)) {
    protocol::Error e;
    e.code = decoded.ok()
                 ? protocol::ErrorCode::kUnexpectedMessage
                 : (code == protocol::ErrorCode::kNone ? protocol::ErrorCode::kMalformed : code);
    e.text = decoded.ok() ? "the control subject takes PLAYBACK_CONTROL only"
                          : decoded.status().message();
    protocol::EncodeMessage(e, reply);
  } else {
    protocol::PlaybackControl pc = std::get<protocol::PlaybackControl>(*decoded);
    pc.stream_id = stream->id();  // the subject names the stream; the edge's id is its own
    protocol::PlaybackState state;
    if (auto e = hub_.Control(pc, true, nullptr, &state)) {
      protocol::EncodeMessage(*e, reply);
    } else {
      protocol::EncodeMessage(state, reply);
      (void)bus_->Publish(cluster::StateSubject(options_.node, stream->name()), reply);
      Announce(false);  // the stream's state (playing, paused) changed
    }
  }
  if (!m.reply().empty()) (void)bus_->Publish(std::string(m.reply()), reply);
}

void ComputeNode::WriteMetrics(MetricsWriter& w) const {
  WriteNatsMetrics(bus_->Stats(), w);
  w.Single("handcast_cluster_frames_published_total", MetricType::kCounter,
           "Frames published on NATS.", frames_published_.load());
  w.Single("handcast_cluster_bytes_published_total", MetricType::kCounter,
           "Bytes of frames published on NATS.", bytes_published_.load());
  w.Single("handcast_cluster_keyframe_requests_total", MetricType::kCounter,
           "Keyframe requests answered.", keyframe_requests_.load());
  w.Single("handcast_cluster_control_requests_total", MetricType::kCounter,
           "PLAYBACK_CONTROL requests from edges.", control_requests_.load());
  w.Single("handcast_cluster_bad_messages_total", MetricType::kCounter,
           "NATS messages refused as malformed.", bad_messages_.load());
  w.Family("handcast_cluster_levels_active", MetricType::kGauge,
           "(stream, level) pairs published on NATS for some edge.");
  std::lock_guard lock(mu_);
  for (const auto& l : levels_)
    w.Sample(static_cast<std::uint64_t>(l->relay ? 1 : 0),
             {{"stream", l->stream->name()}, {"lod", std::to_string(l->lod)}});
}

}  // namespace handcast
