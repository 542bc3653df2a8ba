#include "edge/edge_hub.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <nlohmann/json.hpp>
#include <set>

#include "cluster/subjects.h"
#include "core/text.h"
#include "protocol/cpp/codec.h"
#include "session/stream_json.h"

namespace handcast {

using protocol::ErrorCode;
using protocol::MessageType;

protocol::StreamInfo EdgeHub::RemoteStream::Info() const {
  protocol::StreamInfo info = nodes.at(owner).info;
  info.stream_id = id;
  // An edge serves the default variant only (PROTOCOL.md section 13): the subjects carry none.
  info.options = 0;
  return info;
}

StatusOr<std::unique_ptr<EdgeHub>> EdgeHub::Start(const EdgeOptions& options,
                                                  const ClusterOptions& cluster) {
  auto bus = ConnectClusterNode(cluster, "edge");
  if (!bus.ok()) return bus.status();
  std::unique_ptr<EdgeHub> edge(new EdgeHub(options, cluster));
  edge->bus_ = std::move(bus).value();
  edge->inbox_ = edge->bus_->NewInboxPrefix();
  EdgeHub* self = edge.get();
  for (auto [subject, handler] : std::vector<std::pair<std::string, NatsHandler>>{
           {cluster::kAnnounceWildcard, [self](const NatsMessage& m) { self->OnAnnounce(m); }},
           {cluster::kStateWildcard, [self](const NatsMessage& m) { self->OnState(m); }},
           {edge->inbox_ + ".>", [self](const NatsMessage& m) { self->OnReply(m); }}}) {
    auto sub = edge->bus_->Subscribe(subject, std::move(handler));
    if (!sub.ok()) return sub.status();
    edge->subscriptions_.push_back(std::move(sub).value());
  }
  edge->running_ = true;
  edge->loop_ = std::thread([self] { self->Loop(); });
  spdlog::info("edge node {}: serving viewers from NATS ({} server{} given)", cluster.node,
               cluster.nats.size(), cluster.nats.size() == 1 ? "" : "s");
  return edge;
}

EdgeHub::~EdgeHub() { Stop(); }

void EdgeHub::Stop() {
  if (!running_.exchange(false)) return;
  if (loop_.joinable()) loop_.join();
  subscriptions_.clear();
  Retired retired;
  {
    std::lock_guard lock(mu_);
    for (auto& [name, s] : streams_)
      for (auto& [lod, feed] : s.feeds) retired.push_back(std::move(feed.subscription));
    streams_.clear();
  }
}

// --- viewers ---------------------------------------------------------------------------------

std::uint32_t EdgeHub::Capabilities() const {
  // What an edge serves beyond frames: playback control (publishing goes to a compute node).
  return protocol::kCapPlaybackControl | protocol::kCapRootFrames;
}

std::optional<std::string> EdgeHub::Unhealthy() const {
  if (bus_->connected()) return std::nullopt;
  return "edge: not connected to NATS";
}

protocol::StreamList EdgeHub::ListLocked() const {
  protocol::StreamList list;
  for (const auto& [name, s] : streams_) list.streams.push_back(s.Info());
  return list;
}

protocol::StreamList EdgeHub::List() const {
  std::lock_guard lock(mu_);
  return ListLocked();
}

void EdgeHub::Closed(const ConnectionPtr& c, std::span<const std::uint32_t> subscriptions,
                     std::string_view) {
  Retired retired;
  std::lock_guard lock(mu_);
  for (std::uint32_t id : subscriptions)
    if (RemoteStream* s = FindLocked(id, "")) RemoveViewerLocked(*s, c->id(), retired);
  // `retired` is destroyed after the lock (declared first): a subscription's handler may be
  // waiting for mu_, and destroying it waits for the handler.
}

EdgeHub::RemoteStream* EdgeHub::FindLocked(std::uint32_t id, const std::string& name) {
  if (id == 0) {
    auto it = streams_.find(name);
    return it == streams_.end() ? nullptr : &it->second;
  }
  for (auto& [n, s] : streams_)
    if (s.id == id) return &s;
  return nullptr;
}

void EdgeHub::RemoveViewerLocked(RemoteStream& s, std::uint64_t connection_id, Retired& retired) {
  for (auto it = s.feeds.begin(); it != s.feeds.end();) {
    std::erase_if(it->second.viewers, [&](const Viewer& v) { return v.id == connection_id; });
    if (it->second.viewers.empty()) {
      retired.push_back(std::move(it->second.subscription));
      it = s.feeds.erase(it);
    } else {
      ++it;
    }
  }
}

void EdgeHub::Unsubscribe(const ConnectionPtr& c, std::uint32_t stream_id) {
  Retired retired;
  std::lock_guard lock(mu_);
  if (RemoteStream* s = FindLocked(stream_id, "")) RemoveViewerLocked(*s, c->id(), retired);
}

Refusal EdgeHub::RequestKeyframe(const ConnectionPtr& c, const protocol::KeyframeRequest& kr) {
  std::unique_lock lock(mu_);
  RemoteStream* s = FindLocked(kr.stream_id, "");
  if (!s)
    return Refuse(ErrorCode::kUnknownStream, "no stream " + std::to_string(kr.stream_id),
                  MessageType::kKeyframeRequest);
  std::optional<std::pair<std::string, int>> ask;
  for (auto& [lod, feed] : s->feeds)
    for (auto& v : feed.viewers)
      if (v.id == c->id()) {
        v.keyframe_sequence = 0;  // the held keyframe again before the next update
        if (s->Info().delta_format == protocol::DeltaFormat::kFromPrevious)
          ask.emplace(feed.node, lod);
      }
  const std::string name = s->name;
  lock.unlock();
  if (ask) AskKeyframe(ask->first, name, ask->second);
  return std::nullopt;
}

Refusal EdgeHub::Record(const ConnectionPtr&, const ClientView&, const protocol::RecordControl&) {
  return Refuse(ErrorCode::kUnexpectedMessage,
                "this is an edge node (viewers only): publish and record on a compute node of the "
                "cluster",
                MessageType::kRecordControl);
}

Refusal EdgeHub::Publish(const ConnectionPtr&, const ClientView&, const protocol::PublishSample&) {
  return Refuse(ErrorCode::kUnexpectedMessage,
                "this is an edge node (viewers only): publish and record on a compute node of the "
                "cluster",
                MessageType::kPublishSample);
}

EdgeHub::Subscribed EdgeHub::Subscribe(const ConnectionPtr& c, const ClientView& client,
                                       const protocol::Subscribe& sub) {
  const MessageType type = MessageType::kSubscribe;
  Retired retired;
  std::unique_lock lock(mu_);
  RemoteStream* s = FindLocked(sub.stream_id, sub.stream_name);
  if (!s)
    return {0, Refuse(ErrorCode::kUnknownStream,
                      "no stream " + (sub.stream_id ? std::to_string(sub.stream_id)
                                                    : "'" + sub.stream_name + "'"),
                      type)};
  const protocol::StreamInfo info = s->Info();
  if (info.root_frames && !(client.capabilities & protocol::kCapRootFrames))
    return {0, Refuse(ErrorCode::kInvalidArgument, RootFramesRefusal(info.name), type, s->id)};
  if (std::string refusal = OptionsRefusal(sub.options, info.options, info.name,
                                           "an edge node serves the default variant only; "
                                           "connect to a single server for it");
      !refusal.empty())
    return {0, Refuse(ErrorCode::kInvalidArgument, std::move(refusal), type, s->id)};
  if (sub.lod >= info.vertex_counts.size())
    return {0, Refuse(ErrorCode::kInvalidArgument,
                      "stream '" + info.name + "' has levels of detail 0.." +
                          std::to_string(info.vertex_counts.size() - 1),
                      type, s->id)};
  // A new level replaces the old one (as on the single server).
  RemoveViewerLocked(*s, c->id(), retired);
  Feed& feed = s->feeds[sub.lod];
  Viewer v{c, c->id(), 0};
  if (feed.keyframe && info.delta_format != protocol::DeltaFormat::kFromPrevious) {
    c->SendFrame({s->id, true, feed.keyframe, feed.keyframe_sequence});
    frames_out_.fetch_add(1, std::memory_order_relaxed);
    v.keyframe_sequence = feed.keyframe_sequence;
  }
  feed.viewers.push_back(std::move(v));
  const bool connect = !feed.subscription || feed.node != s->owner;
  const bool ask = !connect && info.delta_format == protocol::DeltaFormat::kFromPrevious;
  const std::string name = s->name, owner = s->owner;
  const std::uint32_t id = s->id;
  std::optional<protocol::PlaybackState> playback = s->playback;
  lock.unlock();
  if (playback) session_.Send(c, *playback);
  if (connect)
    ConnectFeeds(name);
  else if (ask)
    AskKeyframe(owner, name, sub.lod);
  return {id, std::nullopt};
}

Refusal EdgeHub::Control(const ConnectionPtr& c, const ClientView& client,
                         const protocol::PlaybackControl& pc) {
  const MessageType type = MessageType::kPlaybackControl;
  std::unique_lock lock(mu_);
  RemoteStream* s = FindLocked(pc.stream_id, "");
  if (!s)
    return Refuse(ErrorCode::kUnknownStream, "no stream " + std::to_string(pc.stream_id), type);
  if (!client.controller())
    return Refuse(ErrorCode::kForbidden, "playback control needs the controller role", type, s->id);
  const std::uint64_t n = next_request_++;
  pending_[n] = {c, s->id, Clock::now() + options_.request_timeout};
  protocol::PlaybackControl forwarded = pc;
  forwarded.stream_id = s->nodes.at(s->owner).info.stream_id;
  const std::string subject = cluster::ControlSubject(s->owner, s->name);
  const std::uint32_t id = s->id;
  lock.unlock();
  std::vector<std::uint8_t> bytes;
  protocol::EncodeMessage(forwarded, bytes);
  controls_forwarded_.fetch_add(1, std::memory_order_relaxed);
  const Status st = bus_->Publish(subject, bytes, {}, inbox_ + ".c." + std::to_string(n));
  if (st.ok()) return std::nullopt;
  {
    std::lock_guard again(mu_);
    pending_.erase(n);
  }
  return Refuse(ErrorCode::kInternal,
                "forwarding PLAYBACK_CONTROL to the stream's compute node: " + st.message(), type,
                id);
}

// --- NATS ------------------------------------------------------------------------------------

void EdgeHub::AdvertiseLocked(RemoteStream& s) {
  const SharedBytes bytes = EncodeShared(protocol::StreamAdvertise{s.Info()});
  if (*bytes == s.advertised) return;
  s.advertised = *bytes;
  session_.Broadcast(bytes);
}

void EdgeHub::DropNodeLocked(RemoteStream& s, const std::string& node, Retired& retired,
                             std::vector<std::string>& resubscribe) {
  s.nodes.erase(node);
  if (s.owner != node) return;
  for (auto& [lod, feed] : s.feeds) {
    retired.push_back(std::move(feed.subscription));
    feed.node.clear();
    feed.keyframe.reset();
    feed.keyframe_sequence = 0;
    for (auto& v : feed.viewers) v.keyframe_sequence = 0;
  }
  s.playback.reset();
  if (s.nodes.empty()) {
    s.owner.clear();  // removed by the caller (EraseRemoved)
    return;
  }
  // Taken over: the node that announced the stream most recently.
  auto next = std::max_element(s.nodes.begin(), s.nodes.end(), [](const auto& a, const auto& b) {
    return a.second.seen < b.second.seen;
  });
  spdlog::warn("edge {}: stream {}: compute node {} gone; taken over by {}", cluster_.node, s.name,
               node, next->first);
  s.owner = next->first;
  takeovers_.fetch_add(1, std::memory_order_relaxed);
  resubscribe.push_back(s.name);
  AdvertiseLocked(s);
}

// Streams whose last compute node went (DropNodeLocked left no owner): STREAM_REMOVED to everyone.
void EdgeHub::EraseRemovedLocked(Retired& retired) {
  for (auto it = streams_.begin(); it != streams_.end();) {
    if (!it->second.owner.empty()) {
      ++it;
      continue;
    }
    spdlog::warn("edge {}: stream {} (id {}) gone with its compute node", cluster_.node, it->first,
                 it->second.id);
    streams_removed_.fetch_add(1, std::memory_order_relaxed);
    session_.ForgetStream(it->second.id);
    session_.Broadcast(protocol::StreamRemoved{it->second.id});
    for (auto& [lod, feed] : it->second.feeds) retired.push_back(std::move(feed.subscription));
    it = streams_.erase(it);
  }
}

void EdgeHub::OnAnnounce(const NatsMessage& m) {
  const std::string node(m.header(cluster::kNodeHeader));
  // A node announces on its own subject only (NATS lets each compute credential publish under
  // handcast.<its node>. alone): an announcement naming another node than its subject's is one
  // node posing as another, refused.
  const auto subject_node = cluster::ParseAnnounceSubject(m.subject());
  if (!subject_node || *subject_node != node) {
    if (refused_announcements_.fetch_add(1) % 100 == 0)
      spdlog::warn(
          "edge {}: an announcement on {} naming node '{}' was refused: a node announces "
          "on handcast.<its name>.announce only",
          cluster_.node, m.subject(),
          cluster::ValidNodeName(node) ? node : std::string("(not a node name)"));
    return;
  }
  const bool closing = m.header(cluster::kClosingHeader) == "1";
  ErrorCode code = ErrorCode::kNone;
  auto decoded = protocol::DecodeMessage(m.data(), &code);
  if (!cluster::ValidNodeName(node) || !decoded.ok() ||
      !std::holds_alternative<protocol::StreamList>(*decoded)) {
    if (bad_messages_.fetch_add(1) % 100 == 0)
      spdlog::warn("edge {}: an announcement from '{}' that is not a STREAM_LIST was ignored{}",
                   cluster_.node, node, decoded.ok() ? "" : ": " + decoded.status().message());
    return;
  }
  const auto& list = std::get<protocol::StreamList>(*decoded);
  Retired retired;
  std::vector<std::string> resubscribe;
  std::lock_guard lock(mu_);
  const auto now = Clock::now();
  std::set<std::string> named;
  if (!closing)
    for (const auto& info : list.streams) {
      if (info.name.empty() || info.vertex_counts.empty() || !named.insert(info.name).second)
        continue;
      // Names reach logs and /metrics: one with a control character is refused here.
      if (const std::string fault = ControlCharacterFault(info.name); !fault.empty()) {
        if (bad_messages_.fetch_add(1) % 100 == 0)
          spdlog::warn("edge {}: a stream announced by '{}' refused: its name {}", cluster_.node,
                       node, fault);
        continue;
      }
      auto [it, created] = streams_.try_emplace(info.name);
      RemoteStream& s = it->second;
      if (created) {
        s.id = next_stream_id_++;
        s.name = info.name;
        s.owner = node;
        spdlog::info("edge {}: stream {} from compute node {} (id {} here)", cluster_.node, s.name,
                     node, s.id);
      }
      auto prev = s.nodes.find(node);
      const bool reassigned = !created && s.owner == node && prev != s.nodes.end() &&
                              prev->second.info.stream_id != info.stream_id;
      s.nodes[node] = {info, now};
      if (reassigned) {
        // The compute node removed the stream and offered it anew (its publisher timed out):
        // the same here, under a new id, subscribers dropped.
        session_.ForgetStream(s.id);
        session_.Broadcast(protocol::StreamRemoved{s.id});
        for (auto& [lod, feed] : s.feeds) retired.push_back(std::move(feed.subscription));
        s.feeds.clear();
        s.playback.reset();
        s.advertised.clear();
        s.id = next_stream_id_++;
      }
      AdvertiseLocked(s);
    }
  for (auto& [name, s] : streams_)
    if (s.nodes.count(node) && !named.count(name)) DropNodeLocked(s, node, retired, resubscribe);
  EraseRemovedLocked(retired);
  // Taken-over streams subscribe to their new node from Loop (ConnectFeeds takes mu_ and
  // subscribes; not from inside a NATS handler).
  resubscribe_.insert(resubscribe_.end(), resubscribe.begin(), resubscribe.end());
}

void EdgeHub::ConnectFeeds(const std::string& name) {
  std::vector<std::pair<int, std::string>>
      unconnected;  // (lod, node): feeds without a subscription to their node
  {
    std::lock_guard lock(mu_);
    auto it = streams_.find(name);
    if (it == streams_.end()) return;
    for (auto& [lod, feed] : it->second.feeds)
      if (!feed.subscription || feed.node != it->second.owner)
        unconnected.emplace_back(lod, it->second.owner);
  }
  for (const auto& [lod, node] : unconnected) {
    auto sub = bus_->Subscribe(cluster::FrameSubject(node, name, lod),
                               [this, name, node = node, lod = lod](const NatsMessage& m) {
                                 OnFrame(name, node, lod, m.data(), false);
                               });
    if (!sub.ok()) {
      spdlog::error("edge {}: {}", cluster_.node, sub.status().ToString());
      continue;
    }
    Retired retired;
    bool ask = false;
    {
      std::lock_guard lock(mu_);
      auto it = streams_.find(name);
      Feed* feed = nullptr;
      if (it != streams_.end() && it->second.owner == node)
        if (auto f = it->second.feeds.find(lod); f != it->second.feeds.end()) feed = &f->second;
      if (feed && (!feed->subscription || feed->node != node)) {
        retired.push_back(std::move(feed->subscription));
        feed->subscription = std::move(sub).value();
        feed->node = node;
        ask = true;
      } else {
        retired.push_back(std::move(sub).value());
      }
    }
    if (ask) AskKeyframe(node, name, lod);
  }
  PublishInterest();
}

void EdgeHub::AskKeyframe(const std::string& node, const std::string& name, int lod) {
  const std::string& me = cluster_.node;
  const std::string reply =
      inbox_ + ".k." + node + "." + cluster::SubjectToken(name) + "." + std::to_string(lod);
  (void)bus_->Publish(
      cluster::KeyframeSubject(node, name, lod),
      std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(me.data()), me.size()),
      {}, reply);
}

void EdgeHub::PublishInterest() {
  std::map<std::string, cluster::Interest> by_node;
  {
    std::lock_guard lock(mu_);
    for (const auto& [name, s] : streams_)
      for (const auto& [lod, feed] : s.feeds)
        if (!feed.viewers.empty() && !s.owner.empty())
          by_node[s.owner].levels.emplace_back(name, lod);
  }
  for (auto& [node, interest] : by_node) {
    interest.edge = cluster_.node;
    const std::string text = cluster::EncodeInterest(interest);
    (void)bus_->Publish(cluster::InterestSubject(node),
                        std::span<const std::uint8_t>(
                            reinterpret_cast<const std::uint8_t*>(text.data()), text.size()));
  }
}

void EdgeHub::OnFrame(const std::string& name, const std::string& node, int lod,
                      std::span<const std::uint8_t> bytes, bool reply) {
  auto view = protocol::DecodeFrameView(bytes);
  if (!view.ok() || (reply && !view->header.keyframe) || view->header.lod != lod) {
    if (bad_messages_.fetch_add(1) % 100 == 0)
      spdlog::warn("edge {}: a frame of {} level {} that is not one was ignored{}", cluster_.node,
                   name, lod, view.ok() ? "" : ": " + view.status().message());
    return;
  }
  // The edge's copy of the message (NATS frees its own after the handler), made before taking
  // the lock; only the header is written again under it, with the edge's stream id.
  protocol::FrameHeader header = view->header;
  header.dropped_since_last = 0;
  header.send_us = 0;
  auto out = std::make_shared<std::vector<std::uint8_t>>(bytes.begin(), bytes.end());
  // What to hand to which viewer, decided under the lock and sent after it (as Stream::Tick does).
  struct Send {
    ConnectionPtr connection;
    SharedBytes keyframe;  // first, when set
    bool frame = false;    // then this message
    std::uint64_t keyframe_sequence = 0;
  };
  thread_local std::vector<Send> sends;  // one per NATS delivery thread, capacity kept
  sends.clear();
  std::uint32_t stream_id = 0;
  SharedBytes frame;
  {
    std::lock_guard lock(mu_);
    auto it = streams_.find(name);
    if (it == streams_.end() || it->second.owner != node) return;
    RemoteStream& s = it->second;
    auto fit = s.feeds.find(lod);
    if (fit == s.feeds.end()) return;
    Feed& feed = fit->second;
    const bool chained =
        s.nodes.at(s.owner).info.delta_format == protocol::DeltaFormat::kFromPrevious;
    // A reply is the keyframe the node held when asked: older than one the subject brought since,
    // it is of no use (and for chained updates only a fresh keyframe is).
    if (reply && (chained || (feed.keyframe && header.sequence <= feed.keyframe_sequence))) return;
    if (!reply) frames_in_.fetch_add(1, std::memory_order_relaxed);
    stream_id = s.id;
    header.stream_id = stream_id;
    protocol::EncodeFrameHeader(header, view->payload.size(),
                                std::span<std::uint8_t, protocol::kFrameHeaderBytes>(
                                    out->data(), protocol::kFrameHeaderBytes));
    frame = std::move(out);
    std::erase_if(feed.viewers, [](const Viewer& v) { return v.connection.expired(); });
    if (header.keyframe) {
      feed.keyframe = frame;
      feed.keyframe_sequence = header.sequence;
    }
    for (auto& v : feed.viewers) {
      auto c = v.connection.lock();
      if (!c) continue;
      if (header.keyframe) {
        if (v.keyframe_sequence == header.sequence) continue;  // holds it (a keyframe sent again)
        v.keyframe_sequence = header.sequence;
        sends.push_back({std::move(c), nullptr, true, 0});
        continue;
      }
      Send send{std::move(c), nullptr, true, 0};
      if (v.keyframe_sequence != feed.keyframe_sequence || v.keyframe_sequence == 0) {
        if (!feed.keyframe || chained) continue;  // waits for the keyframe
        send.keyframe = feed.keyframe;
        send.keyframe_sequence = feed.keyframe_sequence;
        v.keyframe_sequence = feed.keyframe_sequence;
      }
      sends.push_back(std::move(send));
    }
  }
  for (auto& send : sends) {
    if (send.keyframe) {
      send.connection->SendFrame(
          {stream_id, true, std::move(send.keyframe), send.keyframe_sequence});
      frames_out_.fetch_add(1, std::memory_order_relaxed);
    }
    send.connection->SendFrame({stream_id, header.keyframe, frame, header.sequence});
    frames_out_.fetch_add(1, std::memory_order_relaxed);
  }
  sends.clear();  // release the connections until the next frame
}

void EdgeHub::OnState(const NatsMessage& m) {
  const auto parts = cluster::ParseStateSubject(m.subject());
  auto decoded = protocol::DecodeMessage(m.data());
  if (!parts || !decoded.ok() || !std::holds_alternative<protocol::PlaybackState>(*decoded)) {
    bad_messages_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  protocol::PlaybackState state = std::get<protocol::PlaybackState>(*decoded);
  std::lock_guard lock(mu_);
  auto it = streams_.find(parts->stream);
  if (it == streams_.end() || it->second.owner != parts->node) return;
  state.stream_id = it->second.id;
  it->second.playback = state;
  session_.SendToSubscribers(state.stream_id, state);
}

// <inbox>.k.<node>.<stream>.<lod>: a keyframe; <inbox>.c.<n>: a forwarded PLAYBACK_CONTROL's
// answer.
void EdgeHub::OnReply(const NatsMessage& m) {
  std::string_view rest = m.subject();
  if (rest.size() <= inbox_.size() + 1) return;
  rest.remove_prefix(inbox_.size() + 1);
  if (rest.starts_with("k.")) {
    if (m.data().empty()) return;  // no keyframe yet: it comes on the frame subject
    std::vector<std::string_view> parts;
    rest.remove_prefix(2);
    for (std::size_t start = 0;;) {
      const std::size_t dot = rest.find('.', start);
      parts.push_back(
          rest.substr(start, dot == std::string_view::npos ? std::string_view::npos : dot - start));
      if (dot == std::string_view::npos) break;
      start = dot + 1;
    }
    if (parts.size() != 3) return;
    const auto name = cluster::NameFromToken(parts[1]);
    int lod = -1;
    if (parts[2].size() == 1 && parts[2][0] >= '0' && parts[2][0] <= '9') lod = parts[2][0] - '0';
    if (!name || lod < 0) return;
    OnFrame(*name, std::string(parts[0]), lod, m.data(), true);
    return;
  }
  if (!rest.starts_with("c.")) return;
  std::uint64_t n = 0;
  for (char ch : rest.substr(2)) {
    if (ch < '0' || ch > '9') return;
    n = n * 10 + static_cast<std::uint64_t>(ch - '0');
  }
  auto decoded = protocol::DecodeMessage(m.data());
  ConnectionPtr c;
  std::uint32_t stream_id = 0;
  {
    std::lock_guard lock(mu_);
    auto it = pending_.find(n);
    if (it == pending_.end()) return;  // timed out already
    c = it->second.connection.lock();
    stream_id = it->second.stream_id;
    pending_.erase(it);
  }
  if (!c) return;
  const bool subscribed = session_.IsSubscribed(c->id(), stream_id);
  const auto type = static_cast<std::uint8_t>(protocol::MessageType::kPlaybackControl);
  if (!decoded.ok())
    return session_.SendError(c, ErrorCode::kInternal,
                              "the compute node's answer: " + decoded.status().message(), type,
                              stream_id);
  if (auto* e = std::get_if<protocol::Error>(&*decoded))
    return session_.SendError(c, e->code, e->text, type, stream_id);
  if (auto* p = std::get_if<protocol::PlaybackState>(&*decoded)) {
    p->stream_id = stream_id;
    if (!subscribed) c->SendControl(EncodeShared(*p));  // subscribers get it from the state subject
  }
}

void EdgeHub::Loop() {
  auto next_interest = Clock::now();
  auto last = Clock::now();
  bool was_connected = bus_->connected();
  while (running_) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const auto now = Clock::now();
    // Silence only counts while this edge could have heard the nodes: not while it is cut off
    // from NATS, and not across a pause of its own (stopped, starved of CPU) — else a stalled
    // edge would take every compute node for dead when it wakes up.
    const bool connected = bus_->connected();
    const bool deaf = !connected || !was_connected || now - last > std::chrono::milliseconds(500);
    was_connected = connected;
    last = now;
    Retired retired;
    std::vector<std::string> resubscribe;
    std::vector<std::pair<ConnectionPtr, std::uint32_t>> timed_out;
    {
      std::lock_guard lock(mu_);
      if (deaf)
        for (auto& [name, s] : streams_)
          for (auto& [node, cand] : s.nodes) cand.seen = now;
      // Compute nodes silent too long (killed, cut off): their streams taken over or removed.
      for (auto& [name, s] : streams_) {
        std::vector<std::string> stale;
        for (const auto& [node, cand] : s.nodes)
          if (now - cand.seen > cluster_.node_timeout) stale.push_back(node);
        for (const auto& node : stale) {
          spdlog::warn("edge {}: compute node {} silent for {} ms", cluster_.node, node,
                       cluster_.node_timeout.count());
          DropNodeLocked(s, node, retired, resubscribe);
        }
      }
      EraseRemovedLocked(retired);
      for (auto it = pending_.begin(); it != pending_.end();) {
        if (now < it->second.deadline) {
          ++it;
          continue;
        }
        if (auto c = it->second.connection.lock())
          timed_out.emplace_back(std::move(c), it->second.stream_id);
        it = pending_.erase(it);
      }
      resubscribe.insert(resubscribe.end(), resubscribe_.begin(), resubscribe_.end());
      resubscribe_.clear();
    }
    for (auto& [c, id] : timed_out) {
      control_timeouts_.fetch_add(1, std::memory_order_relaxed);
      session_.SendError(c, ErrorCode::kTimeout,
                         "the stream's compute node did not answer PLAYBACK_CONTROL in time",
                         static_cast<std::uint8_t>(protocol::MessageType::kPlaybackControl), id);
    }
    for (const auto& name : resubscribe) ConnectFeeds(name);
    session_.Housekeeping();
    if (now >= next_interest) {
      next_interest = now + std::chrono::seconds(1);
      PublishInterest();
    }
  }
}

std::string EdgeHub::StreamsJson() const {
  nlohmann::json out = nlohmann::json::array();
  std::lock_guard lock(mu_);
  for (const auto& [name, s] : streams_) {
    std::size_t viewers = 0;
    for (const auto& [lod, feed] : s.feeds) viewers += feed.viewers.size();
    nlohmann::json j = StreamRecordJson(s.Info());
    j["subscribers"] = viewers;
    j["compute_node"] = s.owner;
    out.push_back(std::move(j));
  }
  return nlohmann::json{{"streams", out}, {"edge", cluster_.node}}.dump(1) + "\n";
}

void EdgeHub::WriteMetrics(MetricsWriter& w) const {
  {
    std::lock_guard lock(mu_);
    w.Single("handcast_streams", MetricType::kGauge, "Streams served.",
             static_cast<std::uint64_t>(streams_.size()));
    w.Family("handcast_stream_viewers", MetricType::kGauge, "Viewers subscribed.");
    for (const auto& [name, s] : streams_) {
      std::uint64_t viewers = 0;
      for (const auto& [lod, feed] : s.feeds) viewers += feed.viewers.size();
      w.Sample(viewers, {{"stream", name}});
    }
  }
  w.Single("handcast_edge_frames_in_total", MetricType::kCounter, "Frames received from NATS.",
           frames_in_.load());
  w.Single("handcast_edge_frames_out_total", MetricType::kCounter,
           "Frames handed to viewers' queues.", frames_out_.load());
  w.Single("handcast_edge_takeovers_total", MetricType::kCounter,
           "Streams taken over by another compute node.", takeovers_.load());
  w.Single("handcast_edge_streams_removed_total", MetricType::kCounter,
           "Streams removed with their last compute node.", streams_removed_.load());
  w.Single("handcast_edge_controls_forwarded_total", MetricType::kCounter,
           "PLAYBACK_CONTROL messages forwarded to compute nodes.", controls_forwarded_.load());
  w.Single("handcast_edge_control_timeouts_total", MetricType::kCounter,
           "Forwarded PLAYBACK_CONTROL messages not answered in time.", control_timeouts_.load());
  w.Single("handcast_edge_bad_messages_total", MetricType::kCounter,
           "NATS messages refused as malformed.", bad_messages_.load());
  w.Single("handcast_edge_refused_announcements_total", MetricType::kCounter,
           "Announcements refused: the node named is not the subject's.",
           refused_announcements_.load());
  WriteNatsMetrics(bus_->Stats(), w);
}

}  // namespace handcast
