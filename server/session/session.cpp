#include "session/session.h"

#include <algorithm>
#include <bit>
#include <nlohmann/json.hpp>
#include <random>

#include "protocol/cpp/codec.h"

namespace handcast {
namespace {

using protocol::ErrorCode;
using protocol::MessageType;

std::uint64_t RandomSessionId() {
  static thread_local std::mt19937_64 rng(std::random_device{}());
  return rng() | 1;
}

constexpr std::size_t kClockSamples = 8;  // PONGs kept per client for its clock offset

}  // namespace

SharedBytes EncodeShared(const protocol::Message& m) {
  auto bytes = std::make_shared<std::vector<std::uint8_t>>();
  protocol::EncodeMessage(m, *bytes);
  return bytes;
}

std::string RootFramesRefusal(const std::string& stream_name) {
  return "stream '" + stream_name +
         "' sends root frames (the mesh relative to the hand's root, the root in each FRAME); "
         "SUBSCRIBE needs capability root_frames (0x1000)";
}

std::string OptionsRefusal(std::uint32_t options, std::uint32_t offered,
                           const std::string& stream_name, const std::string& why_not) {
  if (const std::uint32_t unknown = options & ~protocol::kKnownOptions; unknown != 0)
    return "SUBSCRIBE.options: " + protocol::OptionNames(unknown) +
           (std::popcount(unknown) == 1 ? " is not an option" : " are not options") +
           " this server knows (it knows " + protocol::OptionNames(protocol::kKnownOptions) + ")";
  if (const std::uint32_t missing = options & ~offered; missing != 0)
    return "SUBSCRIBE.options: " + protocol::OptionNames(missing) + ": stream '" + stream_name +
           "' does not offer it (" + why_not + ")";
  return "";
}

Refusal Refuse(ErrorCode code, std::string text, MessageType related, std::uint32_t stream_id) {
  protocol::Error e;
  e.code = code;
  e.related_type = static_cast<std::uint8_t>(related);
  e.stream_id = stream_id;
  e.text = std::move(text);
  return e;
}

std::optional<protocol::Error> CheckHello(const protocol::Hello& hello, const std::string& token,
                                          bool token_for_viewing) {
  protocol::Error e;
  e.related_type = static_cast<std::uint8_t>(MessageType::kHello);
  e.closing = true;
  if (hello.protocol_version < protocol::kMinProtocolVersion) {
    e.code = ErrorCode::kUnsupportedVersion;
    e.text = "protocol version " + std::to_string(hello.protocol_version) +
             " is not supported; this server speaks " +
             std::to_string(protocol::kMinProtocolVersion) + ".." +
             std::to_string(protocol::kMaxProtocolVersion);
    return e;
  }
  const bool needs_token =
      !token.empty() &&
      ((hello.roles & (protocol::kRolePublisher | protocol::kRoleController)) || token_for_viewing);
  if (needs_token && hello.token != token) {
    e.code = ErrorCode::kNotAuthenticated;
    e.text = hello.token.empty() ? "this server needs a token" : "wrong token";
    return e;
  }
  return std::nullopt;
}

NetHooks ProtocolFramingHooks() {
  NetHooks h;
  h.patch_frame = [](const OutboundItem& item, std::uint64_t send_us,
                     std::span<std::uint8_t> prefix) -> std::size_t {
    if (prefix.size() < protocol::kFrameHeaderBytes) return 0;
    // The shared buffer holds the whole FRAME; this viewer's copy of its header gets the
    // per-viewer fields (dropped_since_last, send_us; PROTOCOL.md, FRAME).
    protocol::SetFrameViewerFields(prefix.first<protocol::kFrameHeaderBytes>(), item.dropped_before,
                                   send_us, item.ack_requested);
    if (item.latency && item.capture_us != 0 && send_us >= item.capture_us)
      item.latency->Observe(static_cast<double>(send_us - item.capture_us) * 1e-6);
    return protocol::kFrameHeaderBytes;
  };
  h.tcp_message_length = [](std::span<const std::uint8_t> bytes) -> StatusOr<std::size_t> {
    if (bytes.size() < protocol::kHeaderBytes) {
      if (!bytes.empty() && bytes[0] != protocol::kMagic)
        return InvalidArgument("not a handcast message (bad magic byte)");
      return std::size_t{0};
    }
    auto header = protocol::DecodeHeader(bytes.first(protocol::kHeaderBytes),
                                         protocol::kMaxControlMessageBytes);
    if (!header.ok()) return header.status();
    return bytes.size() >= header->message_bytes() ? header->message_bytes() : std::size_t{0};
  };
  h.error_message = [](const Status& s) {
    protocol::Error e;
    e.code = s.message().find("too large") != std::string::npos       ? ErrorCode::kTooLarge
             : s.message().find("slow consumer") != std::string::npos ? ErrorCode::kSlowConsumer
                                                                      : ErrorCode::kMalformed;
    e.text = s.message();
    e.closing = true;
    return EncodeShared(e);
  };
  return h;
}

Session::Session(SessionBackend& backend, SessionOptions options)
    : backend_(backend), options_(std::move(options)) {}

NetHooks Session::Hooks() {
  NetHooks h = ProtocolFramingHooks();
  h.on_open = [this](const ConnectionPtr& c) { OnOpen(c); };
  h.on_message = [this](const ConnectionPtr& c, std::span<const std::uint8_t> b) {
    OnMessage(c, b);
  };
  h.on_close = [this](const ConnectionPtr& c, std::string_view why) { OnClose(c, why); };
  h.ack_refused = [this](const ConnectionPtr& c, std::uint32_t stream_id, std::uint64_t sequence) {
    SendError(c, ErrorCode::kInvalidArgument,
              "FRAME_ACK.sequence: " + std::to_string(sequence) + " was not sent on stream " +
                  std::to_string(stream_id),
              static_cast<std::uint8_t>(MessageType::kFrameAck), stream_id);
  };
  h.http = [this](const HttpRequestInfo& r) { return OnHttp(r); };
  return h;
}

HttpReply Session::OnHttp(const HttpRequestInfo& r) const {
  const std::string path = r.target.substr(0, r.target.find('?'));
  if (path == "/healthz") {
    if (auto why = backend_.Unhealthy()) return {503, "text/plain; charset=utf-8", *why + "\n"};
    return {200, "text/plain; charset=utf-8", "ok\n"};
  }
  if (path == "/api/streams") return {200, "application/json", backend_.StreamsJson()};
  if (path == "/metrics") return {200, "text/plain; version=0.0.4", MetricsText()};
  return {};
}

template <typename Pick>
std::vector<ConnectionPtr> Session::Select(Pick pick) const {
  std::vector<ConnectionPtr> out;
  std::lock_guard lock(mu_);
  for (const auto& [id, client] : clients_) {
    if (!pick(id, client)) continue;
    if (auto it = connections_.find(id); it != connections_.end())
      if (auto c = it->second.lock()) out.push_back(std::move(c));
  }
  return out;
}

void Session::Send(const ConnectionPtr& c, const protocol::Message& m) {
  c->SendControl(EncodeShared(m));
}

void Session::SendError(const ConnectionPtr& c, const protocol::Error& e) {
  const auto idx = static_cast<std::size_t>(e.code);
  if (idx < errors_by_code_.size()) errors_by_code_[idx].fetch_add(1, std::memory_order_relaxed);
  Send(c, e);
  if (e.closing) c->Close(e.text);
}

void Session::SendError(const ConnectionPtr& c, ErrorCode code, std::string text,
                        std::uint8_t related, std::uint32_t stream_id, bool closing) {
  protocol::Error e;
  e.code = code;
  e.related_type = related;
  e.stream_id = stream_id;
  e.text = std::move(text);
  e.closing = closing;
  SendError(c, e);
}

void Session::Broadcast(const protocol::Message& m) { Broadcast(EncodeShared(m)); }

void Session::Broadcast(const SharedBytes& bytes) {
  for (auto& c : Select([](std::uint64_t, const Client& client) { return client.welcomed; }))
    c->SendControl(bytes);
}

void Session::SendToSubscribers(std::uint32_t stream_id, const protocol::Message& m,
                                const ConnectionPtr& also) {
  SendToSubscribers(stream_id, EncodeShared(m), also);
}

void Session::SendToSubscribers(std::uint32_t stream_id, const SharedBytes& bytes,
                                const ConnectionPtr& also) {
  const std::uint64_t also_id = also ? also->id() : 0;
  for (auto& c : Select([&](std::uint64_t id, const Client&client) {
         return id == also_id || std::find(client.subscriptions.begin(), client.subscriptions.end(),
                                           stream_id) != client.subscriptions.end();
       }))
    c->SendControl(bytes);
}

bool Session::IsSubscribed(std::uint64_t connection_id, std::uint32_t stream_id) const {
  std::lock_guard lock(mu_);
  auto it = clients_.find(connection_id);
  return it != clients_.end() &&
         std::find(it->second.subscriptions.begin(), it->second.subscriptions.end(), stream_id) !=
             it->second.subscriptions.end();
}

void Session::ForgetStream(std::uint32_t stream_id) {
  std::lock_guard lock(mu_);
  for (auto& [id, client] : clients_) {
    std::erase(client.subscriptions, stream_id);
    client.auto_lod.erase(stream_id);
    client.windows.erase(stream_id);
  }
}

void Session::Housekeeping() {
  const auto now = std::chrono::steady_clock::now();
  {
    std::lock_guard lock(mu_);
    if (now < next_ping_) return;
    next_ping_ = now + options_.ping_interval;
  }
  const SharedBytes ping = EncodeShared(protocol::Ping{NowMicros()});
  for (auto& c : Select([](std::uint64_t, const Client& client) { return client.welcomed; }))
    c->SendControl(ping);
}

std::size_t Session::client_count() const {
  std::lock_guard lock(mu_);
  return clients_.size();
}

std::uint64_t Session::errors_sent(ErrorCode code) const {
  const auto idx = static_cast<std::size_t>(code);
  return idx < errors_by_code_.size() ? errors_by_code_[idx].load() : 0;
}

void Session::OnOpen(const ConnectionPtr& c) {
  connections_total_.fetch_add(1, std::memory_order_relaxed);
  std::lock_guard lock(mu_);
  Client client;
  client.view.id = c->id();
  clients_[c->id()] = std::move(client);
  connections_[c->id()] = c;
}

void Session::OnClose(const ConnectionPtr& c, std::string_view reason) {
  Client gone;
  {
    std::lock_guard lock(mu_);
    auto it = clients_.find(c->id());
    if (it == clients_.end()) return;
    gone = std::move(it->second);
    clients_.erase(it);
    connections_.erase(c->id());
  }
  backend_.Closed(c, gone.subscriptions, reason);
}

void Session::OnHello(const ConnectionPtr& c, const protocol::Hello& hello) {
  const auto type = static_cast<std::uint8_t>(MessageType::kHello);
  const std::optional<protocol::Error> refusal =
      CheckHello(hello, options_.token, options_.token_for_viewing);
  bool again = false;
  {
    std::lock_guard lock(mu_);
    auto it = clients_.find(c->id());
    if (it == clients_.end()) return;
    again = it->second.welcomed;
    if (!again && !refusal) {
      it->second.welcomed = true;
      it->second.view.roles = hello.roles;
      it->second.view.capabilities = hello.capabilities;
      it->second.ack_tokens = options_.max_acks_per_second;
      it->second.ack_refill = std::chrono::steady_clock::now();
    }
  }
  if (again) return SendError(c, ErrorCode::kUnexpectedMessage, "HELLO: already welcomed", type);
  if (refusal) return SendError(c, *refusal);
  protocol::Welcome w;
  w.protocol_version = std::min(hello.protocol_version, protocol::kMaxProtocolVersion);
  w.roles = hello.roles;
  w.session_id = RandomSessionId();
  w.capabilities = protocol::kCapDeltaFrames | protocol::kCapStretch | protocol::kCapNormals |
                   protocol::kCapStatus | protocol::kCapFrameAck | protocol::kCapAutoLod |
                   protocol::kCapSparseAcks | backend_.Capabilities();
  if (hello.capabilities & protocol::kCapFrameAck)
    c->SetFrameWindow(options_.frame_window, (hello.capabilities & protocol::kCapSparseAcks) != 0);
  w.server_time_us = NowMicros();
  Send(c, w);
  Send(c, backend_.List());
  // A first round trip at once (not at the next housekeeping PING): the frame window needs it.
  if (hello.capabilities & protocol::kCapFrameAck) Send(c, protocol::Ping{NowMicros()});
}

void Session::OnSubscribe(const ConnectionPtr& c, const ClientView& client,
                          const protocol::Subscribe& s) {
  protocol::Subscribe request = s;
  if (s.auto_lod) {
    if (!(client.capabilities & protocol::kCapFrameAck))
      return SendError(c, ErrorCode::kInvalidArgument,
                       "SUBSCRIBE.auto_lod needs capability frame_ack",
                       static_cast<std::uint8_t>(MessageType::kSubscribe));
    request.auto_lod = false;
    request.lod = 0;  // auto starts at the lowest level and climbs
  }
  SessionBackend::Subscribed r = backend_.Subscribe(c, client, request);
  if (r.refusal) return SendError(c, *r.refusal);
  std::vector<std::uint32_t> vertex_counts;
  if (s.auto_lod)
    for (const auto& info : backend_.List().streams)
      if (info.stream_id == r.stream_id) vertex_counts = info.vertex_counts;
  std::lock_guard lock(mu_);
  auto it = clients_.find(c->id());
  if (it == clients_.end()) return;
  auto& subs = it->second.subscriptions;
  if (std::find(subs.begin(), subs.end(), r.stream_id) == subs.end()) {
    subs.push_back(r.stream_id);
    c->ResetFrameWindow(r.stream_id);  // a new subscription: nothing of it in flight
    if (client.capabilities & protocol::kCapFrameAck)
      it->second.windows.insert_or_assign(
          r.stream_id, FrameWindowPolicy(options_.frame_window,
                                         (client.capabilities & protocol::kCapSparseAcks) != 0));
  } else {
    // SUBSCRIBE again (another level): the viewer drops what still arrives of the old one, so
    // nothing of it may hold the window; the window's width stays.
    c->ResetFrameWindow(r.stream_id);
    if (auto w = it->second.windows.find(r.stream_id); w != it->second.windows.end()) {
      w->second.Restart();  // frames of another size
      if (w->second.window() < options_.frame_window)
        c->SetStreamWindow(r.stream_id, w->second.window(), w->second.lead(), true);
    }
  }
  it->second.auto_lod.erase(r.stream_id);
  if (s.auto_lod && !vertex_counts.empty())
    it->second.auto_lod.emplace(r.stream_id,
                                AutoLod{request, LodController(std::move(vertex_counts), s.lod)});
}

void Session::OnFrameAck(const ConnectionPtr& c, const protocol::FrameAck& ack) {
  const auto type = static_cast<std::uint8_t>(MessageType::kFrameAck);
  const std::uint64_t now_us = NowMicros();
  const auto now = std::chrono::steady_clock::now();
  frame_acks_.fetch_add(1, std::memory_order_relaxed);
  ClientView view;
  const AckSample sample{now_us,
                         ack.sequence,
                         ack.lod,
                         ack.bytes,
                         ack.decode_us,
                         ack.send_us,
                         std::max<std::uint32_t>(ack.frames, 1)};
  std::optional<LodChange> change;
  std::optional<FrameWindow> window;  // the subscription's new frame window
  FrameWindow previous_window;
  protocol::Subscribe resubscribe;
  bool welcomed = false, capable = false, subscribed = false, limited = false, tell = false;
  std::uint64_t dropped = 0;
  {
    std::lock_guard lock(mu_);
    auto it = clients_.find(c->id());
    if (it == clients_.end()) return;
    Client& client = it->second;
    welcomed = client.welcomed;
    view = client.view;
    capable = welcomed && (view.capabilities & protocol::kCapFrameAck) != 0;
    client.ack_tokens = std::min(
        options_.max_acks_per_second,
        client.ack_tokens + std::chrono::duration<double>(now - client.ack_refill).count() *
                                options_.max_acks_per_second);
    client.ack_refill = now;
    limited = client.ack_tokens < 1.0;
    if (!limited) client.ack_tokens -= 1.0;
    if (limited) {
      ++client.acks_dropped;
      if (now - client.last_ack_error >= std::chrono::seconds(1)) {
        tell = true;
        dropped = std::exchange(client.acks_dropped, 0);
        client.last_ack_error = now;
      }
    }
    subscribed = std::find(client.subscriptions.begin(), client.subscriptions.end(),
                           ack.stream_id) != client.subscriptions.end();
    if (capable && !limited && subscribed)
      if (auto a = client.auto_lod.find(ack.stream_id); a != client.auto_lod.end()) {
        change = a->second.controller.OnAck(sample);
        if (change) {
          resubscribe = a->second.request;
          resubscribe.lod = static_cast<std::uint8_t>(change->lod);
        }
      }
    if (capable && !limited && subscribed)
      if (auto w = client.windows.find(ack.stream_id); w != client.windows.end()) {
        std::optional<std::uint64_t> rtt_us;
        if (!client.clock.empty())
          rtt_us = static_cast<std::uint64_t>(
              std::max<std::int64_t>(0, protocol::BestClockSample(client.clock).rtt_us));
        previous_window = w->second.current();
        window = w->second.OnAck(sample, rtt_us);
      }
  }
  if (!welcomed)
    return SendError(c, ErrorCode::kNotAuthenticated, "the first message must be HELLO", type, 0,
                     true);
  if (!capable)
    return SendError(c, ErrorCode::kUnexpectedMessage,
                     "FRAME_ACK: this connection did not announce capability frame_ack", type);
  if (limited) {
    if (tell)
      SendError(c, ErrorCode::kRateLimited,
                "more than " + std::to_string(static_cast<int>(options_.max_acks_per_second)) +
                    " FRAME_ACKs per second; " + std::to_string(dropped) + " dropped",
                type);
    return;
  }
  if (!subscribed)
    return SendError(
        c, ErrorCode::kUnknownStream,
        "FRAME_ACK.stream_id: not subscribed to stream " + std::to_string(ack.stream_id), type,
        ack.stream_id);
  if (window) {
    const bool narrowed = window->window < options_.frame_window;
    if (window->ack_every_frame != previous_window.ack_every_frame)
      (window->ack_every_frame ? sparse_off_ : sparse_on_).fetch_add(1, std::memory_order_relaxed);
    else if (window->window != previous_window.window)
      (narrowed ? windows_narrowed_ : windows_widened_).fetch_add(1, std::memory_order_relaxed);
    const bool plain = window->window == options_.frame_window && window->ack_every_frame;
    c->SetStreamWindow(ack.stream_id, plain ? 0 : window->window, window->lead,
                       window->ack_every_frame);
  }
  c->Acknowledge(ack.stream_id, ack.sequence);  // refused: Hooks().ack_refused
  if (!change) return;
  (change->lod > change->previous ? lod_changes_up_ : lod_changes_down_)
      .fetch_add(1, std::memory_order_relaxed);
  SessionBackend::Subscribed r = backend_.Subscribe(c, view, resubscribe);
  if (r.refusal) return SendError(c, *r.refusal);
  if (view.capabilities & protocol::kCapStatus) {
    const nlohmann::json status = {{"type", "lod"},
                                   {"stream_id", ack.stream_id},
                                   {"lod", change->lod},
                                   {"previous", change->previous},
                                   {"reason", change->reason}};
    Send(c, protocol::StatusReport{status.dump()});
  }
}

void Session::OnMessage(const ConnectionPtr& c, std::span<const std::uint8_t> bytes) {
  ErrorCode code = ErrorCode::kNone;
  auto decoded = protocol::DecodeMessage(bytes, &code);
  const std::uint8_t type = bytes.size() > 2 ? bytes[2] : 0;
  if (!decoded.ok()) {
    return SendError(c, code == ErrorCode::kNone ? ErrorCode::kMalformed : code,
                     decoded.status().message(), type, 0, protocol::ErrorClosesConnection(code));
  }
  protocol::Message& m = *decoded;
  if (auto* hello = std::get_if<protocol::Hello>(&m)) return OnHello(c, *hello);
  // The most frequent message by far: it checks the HELLO under its own lock (one per ack).
  if (auto* ack = std::get_if<protocol::FrameAck>(&m)) return OnFrameAck(c, *ack);
  ClientView client;
  bool welcomed = false;
  {
    std::lock_guard lock(mu_);
    auto it = clients_.find(c->id());
    if (it == clients_.end()) return;
    welcomed = it->second.welcomed;
    if (welcomed) {
      if (auto* pong = std::get_if<protocol::Pong>(&m)) {
        // The answer to our PING: the offset of the sample with the smallest round trip.
        auto& clock = it->second.clock;
        clock.push_back(protocol::MeasureClock(*pong, NowMicros()));
        if (clock.size() > kClockSamples) clock.erase(clock.begin());
        it->second.view.clock_offset_us = protocol::BestClockSample(clock).offset_us;
        return;
      }
      client = it->second.view;
    }
  }
  if (!welcomed)
    return SendError(c, ErrorCode::kNotAuthenticated, "the first message must be HELLO", type, 0,
                     true);
  if (auto* ping = std::get_if<protocol::Ping>(&m)) {
    const std::uint64_t now = NowMicros();
    return Send(c, protocol::Pong{ping->send_us, now, NowMicros()});
  }
  if (auto* sub = std::get_if<protocol::Subscribe>(&m)) return OnSubscribe(c, client, *sub);
  if (auto* unsub = std::get_if<protocol::Unsubscribe>(&m)) {
    {
      std::lock_guard lock(mu_);
      if (auto it = clients_.find(c->id()); it != clients_.end()) {
        std::erase(it->second.subscriptions, unsub->stream_id);
        it->second.auto_lod.erase(unsub->stream_id);
        it->second.windows.erase(unsub->stream_id);
      }
    }
    c->DropStream(unsub->stream_id);
    return backend_.Unsubscribe(c, unsub->stream_id);
  }
  if (std::holds_alternative<protocol::StreamList>(m)) return Send(c, backend_.List());
  Refusal refusal;
  if (auto* kr = std::get_if<protocol::KeyframeRequest>(&m))
    refusal = backend_.RequestKeyframe(c, *kr);
  else if (auto* pc = std::get_if<protocol::PlaybackControl>(&m))
    refusal = backend_.Control(c, client, *pc);
  else if (auto* rc = std::get_if<protocol::RecordControl>(&m))
    refusal = backend_.Record(c, client, *rc);
  else if (auto* pub = std::get_if<protocol::PublishSample>(&m))
    refusal = backend_.Publish(c, client, *pub);
  else
    refusal =
        Refuse(ErrorCode::kUnexpectedMessage, "this message type is not accepted from a client",
               static_cast<MessageType>(type));
  if (refusal) SendError(c, *refusal);
}

std::string Session::MetricsText() const {
  MetricsWriter w;
  w.Single("handcast_connections", MetricType::kGauge, "Open connections.",
           static_cast<std::uint64_t>(client_count()));
  w.Single("handcast_connections_total", MetricType::kCounter, "Connections accepted.",
           connections_total_.load());
  w.Family("handcast_errors_total", MetricType::kCounter, "ERROR messages sent, by code.");
  for (std::size_t i = 1; i < errors_by_code_.size(); ++i)
    if (const auto n = errors_by_code_[i].load())
      w.Sample(n, {{"code", std::to_string(i)},
                   {"name", protocol::ErrorCodeName(static_cast<ErrorCode>(i))}});
  w.Single("handcast_frame_acks_total", MetricType::kCounter, "FRAME_ACK messages received.",
           frame_acks_.load());
  w.Family("handcast_lod_changes_total", MetricType::kCounter,
           "Levels of detail changed for auto subscriptions.");
  w.Sample(lod_changes_up_.load(), {{"direction", "up"}});
  w.Sample(lod_changes_down_.load(), {{"direction", "down"}});
  w.Family("handcast_frame_window_changes_total", MetricType::kCounter,
           "Frame windows narrowed to one frame (the link limits) or widened back.");
  w.Sample(windows_narrowed_.load(), {{"direction", "narrowed"}});
  w.Sample(windows_widened_.load(), {{"direction", "widened"}});
  w.Family(
      "handcast_sparse_acks_changes_total", MetricType::kCounter,
      "Subscriptions of viewers far ahead of the stream asked to ack one frame in 4 to 8 (on), "
      "and back to every frame (off).");
  w.Sample(sparse_on_.load(), {{"direction", "on"}});
  w.Sample(sparse_off_.load(), {{"direction", "off"}});
  backend_.WriteMetrics(w);
  return w.Take();
}

}  // namespace handcast
