#include "stream/hub.h"

#include <spdlog/spdlog.h>

#include <cctype>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "core/json.h"
#include "protocol/cpp/codec.h"

namespace handcast {
namespace {

using protocol::ErrorCode;

SharedBytes Encode(const protocol::Message& m) { return EncodeShared(m); }

}  // namespace

std::uint64_t RandomSessionId() {
  static thread_local std::mt19937_64 rng(std::random_device{}());
  return rng() | 1;
}

std::optional<protocol::Error> CheckHello(const protocol::Hello& hello, const std::string& token,
                                          bool token_for_viewing) {
  protocol::Error e;
  e.related_type = static_cast<std::uint8_t>(protocol::MessageType::kHello);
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

SharedBytes EncodeShared(const protocol::Message& m) {
  auto bytes = std::make_shared<std::vector<std::uint8_t>>();
  protocol::EncodeMessage(m, *bytes);
  return bytes;
}

NetHooks ProtocolFramingHooks() {
  NetHooks h;
  h.patch_frame = [](const OutboundItem& item, std::uint64_t send_us,
                     std::span<std::uint8_t> prefix) -> std::size_t {
    if (prefix.size() < protocol::kFrameHeaderBytes) return 0;
    // The shared buffer holds the whole FRAME; this viewer's copy of its header gets the
    // per-viewer fields (dropped_since_last, send_us; PROTOCOL.md, FRAME).
    protocol::SetFrameViewerFields(prefix.first<protocol::kFrameHeaderBytes>(), item.dropped_before,
                                   send_us);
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

Hub::Hub(HubOptions options) : options_(std::move(options)) {}

Hub::~Hub() { Stop(); }

void Hub::AddStream(std::unique_ptr<Stream> stream) {
  SampleParseOptions parse;
  parse.clamp_to_limits = options_.clamp_to_limits;
  decoders_[stream.get()] = std::make_unique<SampleDecoder>(stream->rig(), parse);
  if (stream->id() >= next_stream_id_) next_stream_id_ = stream->id() + 1;
  streams_.push_back(std::move(stream));
}

std::size_t Hub::stream_count() const { return streams_.size(); }

double Hub::NowSeconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void Hub::Start() {
  if (running_.exchange(true)) return;
  const double now = NowSeconds();
  for (auto& s : streams_)
    if (s->replay())
      (void)s->replay()->Control(1, 0.0, now);  // replays start playing (cannot fail)
  int n = options_.tick_threads > 0
              ? options_.tick_threads
              : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  n = std::max(1, std::min<int>(n, static_cast<int>(streams_.size())));
  for (int i = 0; i < n; ++i) tick_threads_.emplace_back([this, i, n] { TickLoop(i, n); });
}

void Hub::Stop() {
  if (!running_.exchange(false)) return;
  for (auto& t : tick_threads_)
    if (t.joinable()) t.join();
  tick_threads_.clear();
  for (auto& s : streams_) {
    const Status st = s->CloseRecording();
    if (!st.ok()) spdlog::error("stream {}: {}", s->name(), st.ToString());
  }
}

// Streams i, i + n, i + 2n, ... on this thread, each at its own rate (deadline scheduling:
// a late tick is not made up, the next deadline is the next period boundary).
void Hub::TickLoop(int thread_index, int thread_count) {
  using Clock = std::chrono::steady_clock;
  struct Due {
    Stream* stream;
    Clock::time_point next;
  };
  std::vector<Due> mine;
  for (std::size_t i = static_cast<std::size_t>(thread_index); i < streams_.size();
       i += static_cast<std::size_t>(thread_count))
    mine.push_back({streams_[i].get(), Clock::now()});
  while (running_) {
    auto soonest = std::min_element(mine.begin(), mine.end(),
                                    [](const Due& a, const Due& b) { return a.next < b.next; });
    if (soonest == mine.end()) return;
    std::this_thread::sleep_until(
        std::min(soonest->next, Clock::now() + std::chrono::milliseconds(50)));
    const auto now = Clock::now();
    if (thread_index == 0) Housekeeping();
    for (auto& d : mine) {
      if (now < d.next) continue;
      d.stream->Tick(NowSeconds(), NowMicros());
      const auto period = d.stream->period();
      d.next += period;
      if (d.next < now) d.next = now + period;  // fell behind: skip, don't burst
    }
  }
}

void Hub::SendToSubscribers(std::uint32_t stream_id, const protocol::Message& m,
                            const ConnectionPtr& also) {
  const SharedBytes bytes = Encode(m);
  std::vector<ConnectionPtr> to;
  {
    std::lock_guard lock(clients_mu_);
    for (auto& [id, client] : clients_) {
      const bool subscribed = std::find(client.subscriptions.begin(), client.subscriptions.end(),
                                        stream_id) != client.subscriptions.end();
      if (!subscribed && !(also && also->id() == id)) continue;
      if (auto it = connections_.find(id); it != connections_.end())
        if (auto c = it->second.lock()) to.push_back(std::move(c));
    }
  }
  for (auto& c : to) c->SendControl(bytes);
}

void Hub::Housekeeping() {
  const auto now = std::chrono::steady_clock::now();
  // Live streams whose publisher has not come back in time: removed, and offered again anew.
  std::vector<Stream*> expired;
  if (options_.publisher_timeout_s > 0) {
    std::lock_guard lock(clients_mu_);
    for (auto it = publisher_gone_since_.begin(); it != publisher_gone_since_.end();) {
      if (std::chrono::duration<double>(now - it->second).count() >= options_.publisher_timeout_s) {
        expired.push_back(it->first);
        it = publisher_gone_since_.erase(it);
      } else {
        ++it;
      }
    }
  }
  for (Stream* s : expired) {
    if (s->publisher_present()) continue;  // came back just now
    const std::uint32_t old_id = s->id();
    const std::uint32_t new_id = next_stream_id_.fetch_add(1);
    {
      std::lock_guard lock(clients_mu_);
      for (auto& [id, client] : clients_) {
        std::erase(client.subscriptions, old_id);
        std::erase(client.publishing, old_id);
      }
    }
    s->Reassign(new_id);
    streams_expired_.fetch_add(1, std::memory_order_relaxed);
    spdlog::info("stream {}: no publisher for {} s; removed (id {}), offered again as id {}",
                 s->name(), options_.publisher_timeout_s, old_id, new_id);
    Broadcast(protocol::StreamRemoved{old_id});
    Broadcast(protocol::StreamAdvertise{s->Info()});
  }
  // PING every client every 5 s (PROTOCOL.md section 6): the PONGs give each client's clock
  // offset, and a TCP client that only reads still answers, so it is not taken for half-open.
  if (now >= next_ping_) {
    next_ping_ = now + std::chrono::seconds(5);
    std::vector<ConnectionPtr> to;
    {
      std::lock_guard lock(clients_mu_);
      for (auto& [id, client] : clients_) {
        if (!client.welcomed) continue;
        if (auto it = connections_.find(id); it != connections_.end())
          if (auto c = it->second.lock()) to.push_back(std::move(c));
      }
    }
    const SharedBytes ping = Encode(protocol::Ping{NowMicros()});
    for (auto& c : to) c->SendControl(ping);
  }
  // PLAYBACK_STATE to every subscriber once a second while a replay plays.
  if (now >= next_playback_report_) {
    next_playback_report_ = now + std::chrono::seconds(1);
    const double t = NowSeconds();
    for (auto& s : streams_)
      if (s->replay() && s->replay()->State(t).playing)
        if (auto p = s->Playback(t)) SendToSubscribers(s->id(), *p);
  }
}

NetHooks Hub::Hooks() {
  NetHooks h = ProtocolFramingHooks();
  h.on_open = [this](const ConnectionPtr& c) { OnOpen(c); };
  h.on_message = [this](const ConnectionPtr& c, std::span<const std::uint8_t> b) {
    OnMessage(c, b);
  };
  h.on_close = [this](const ConnectionPtr& c, std::string_view why) { OnClose(c, why); };
  h.http = [this](const HttpRequestInfo& r) {
    HttpReply reply;
    const std::string path = r.target.substr(0, r.target.find('?'));
    if (path == "/healthz")
      reply = {200, "text/plain; charset=utf-8", "ok\n"};
    else if (path == "/api/streams")
      reply = {200, "application/json", StreamsJson()};
    else if (path == "/metrics")
      reply = {200, "text/plain; version=0.0.4", MetricsText()};
    return reply;
  };
  return h;
}

void Hub::Send(const ConnectionPtr& c, const protocol::Message& m) { c->SendControl(Encode(m)); }

void Hub::SendError(const ConnectionPtr& c, ErrorCode code, std::string text, std::uint8_t related,
                    std::uint32_t stream_id, bool closing) {
  const auto idx = static_cast<std::size_t>(code);
  if (idx < std::size(errors_by_code_))
    errors_by_code_[idx].fetch_add(1, std::memory_order_relaxed);
  protocol::Error e;
  e.code = code;
  e.related_type = related;
  e.stream_id = stream_id;
  e.text = std::move(text);
  e.closing = closing;
  Send(c, e);
  if (closing) c->Close(e.text);
}

Stream* Hub::Find(std::uint32_t id, const std::string& name) {
  for (auto& s : streams_)
    if ((id != 0 && s->id() == id) || (id == 0 && s->name() == name)) return s.get();
  return nullptr;
}

protocol::StreamList Hub::List() const {
  protocol::StreamList list;
  for (const auto& s : streams_) list.streams.push_back(s->Info());
  return list;
}

void Hub::Broadcast(const protocol::Message& m) {
  const SharedBytes bytes = Encode(m);
  std::vector<ConnectionPtr> all;
  {
    std::lock_guard lock(clients_mu_);
    for (auto& [id, weak] : connections_)
      if (auto c = weak.lock(); c && clients_[id].welcomed) all.push_back(std::move(c));
  }
  for (auto& c : all) c->SendControl(bytes);
}

void Hub::OnOpen(const ConnectionPtr& c) {
  connections_total_.fetch_add(1, std::memory_order_relaxed);
  std::lock_guard lock(clients_mu_);
  clients_[c->id()] = Client{};
  connections_[c->id()] = c;
}

void Hub::OnClose(const ConnectionPtr& c, std::string_view reason) {
  Client gone;
  {
    std::lock_guard lock(clients_mu_);
    auto it = clients_.find(c->id());
    if (it == clients_.end()) return;
    gone = std::move(it->second);
    clients_.erase(it);
    connections_.erase(c->id());
  }
  for (std::uint32_t id : gone.subscriptions)
    if (Stream* s = Find(id, "")) s->Unsubscribe(c->id());
  for (std::uint32_t id : gone.publishing)
    if (Stream* s = Find(id, "")) {
      s->ReleasePublisherSlot(c->id());
      {
        std::lock_guard lock(clients_mu_);
        publisher_gone_since_[s] = std::chrono::steady_clock::now();
      }
      spdlog::info("stream {}: publisher left ({}); holding the last pose", s->name(), reason);
      Broadcast(protocol::StreamAdvertise{s->Info()});
    }
}

void Hub::OnMessage(const ConnectionPtr& c, std::span<const std::uint8_t> bytes) {
  ErrorCode code = ErrorCode::kNone;
  auto decoded = protocol::DecodeMessage(bytes, &code);
  const std::uint8_t type = bytes.size() > 2 ? bytes[2] : 0;
  if (!decoded.ok()) {
    SendError(c, code == ErrorCode::kNone ? ErrorCode::kMalformed : code,
              decoded.status().message(), type, 0, protocol::ErrorClosesConnection(code));
    return;
  }
  protocol::Message& m = *decoded;
  std::unique_lock lock(clients_mu_);
  auto it = clients_.find(c->id());
  if (it == clients_.end()) return;
  Client& client = it->second;

  if (auto* hello = std::get_if<protocol::Hello>(&m)) {
    if (client.welcomed) {
      lock.unlock();
      return SendError(c, ErrorCode::kUnexpectedMessage, "HELLO: already welcomed", type);
    }
    if (auto e = CheckHello(*hello, options_.token, options_.token_for_viewing)) {
      lock.unlock();
      return SendError(c, e->code, std::move(e->text), type, 0, true);
    }
    client.welcomed = true;
    client.roles = hello->roles;
    client.capabilities = hello->capabilities;
    client.tokens = options_.max_samples_per_second;
    lock.unlock();
    protocol::Welcome w;
    w.protocol_version = std::min(hello->protocol_version, protocol::kMaxProtocolVersion);
    w.roles = hello->roles;
    w.session_id = RandomSessionId();
    w.capabilities = protocol::kCapDeltaFrames | protocol::kCapStretch | protocol::kCapNormals |
                     protocol::kCapSamplesJson | protocol::kCapSamplesAngles |
                     protocol::kCapSamplesJointPoses | protocol::kCapSamplesLeap |
                     protocol::kCapPlaybackControl;
    for (const auto& [stream, decoder] : decoders_) w.capabilities |= decoder->capabilities();
    if (!options_.recordings_dir.empty()) w.capabilities |= protocol::kCapRecording;
    w.server_time_us = NowMicros();
    Send(c, w);
    Send(c, List());
    return;
  }
  if (!client.welcomed) {
    lock.unlock();
    return SendError(c, ErrorCode::kNotAuthenticated, "the first message must be HELLO", type, 0,
                     true);
  }
  if (auto* ping = std::get_if<protocol::Ping>(&m)) {
    lock.unlock();
    const std::uint64_t now = NowMicros();
    return Send(c, protocol::Pong{ping->send_us, now, NowMicros()});
  }
  if (auto* pong = std::get_if<protocol::Pong>(&m)) {
    // The answer to our PING: the offset of the sample with the smallest round trip of the last 8.
    client.clock.push_back(protocol::MeasureClock(*pong, NowMicros()));
    if (client.clock.size() > 8) client.clock.erase(client.clock.begin());
    client.clock_offset_us = protocol::BestClockSample(client.clock).offset_us;
    return;
  }
  if (auto* sub = std::get_if<protocol::Subscribe>(&m)) {
    Stream* s = Find(sub->stream_id, sub->stream_name);
    if (!s) {
      lock.unlock();
      return SendError(c, ErrorCode::kUnknownStream,
                       "no stream " + (sub->stream_id ? std::to_string(sub->stream_id)
                                                      : "'" + sub->stream_name + "'"),
                       type);
    }
    const Status st = s->Subscribe(c, sub->lod);
    if (!st.ok()) {
      lock.unlock();
      return SendError(c, ErrorCode::kInvalidArgument, st.message(), type, s->id());
    }
    if (std::find(client.subscriptions.begin(), client.subscriptions.end(), s->id()) ==
        client.subscriptions.end())
      client.subscriptions.push_back(s->id());
    lock.unlock();
    if (auto p = s->Playback(NowSeconds())) Send(c, *p);
    return;
  }
  if (auto* unsub = std::get_if<protocol::Unsubscribe>(&m)) {
    std::erase(client.subscriptions, unsub->stream_id);
    lock.unlock();
    if (Stream* s = Find(unsub->stream_id, "")) s->Unsubscribe(c->id());
    return;
  }
  if (auto* kr = std::get_if<protocol::KeyframeRequest>(&m)) {
    lock.unlock();
    if (Stream* s = Find(kr->stream_id, "")) return s->RequestKeyframe(c->id());
    return SendError(c, ErrorCode::kUnknownStream, "no stream " + std::to_string(kr->stream_id),
                     type);
  }
  if (std::holds_alternative<protocol::StreamList>(m)) {
    lock.unlock();
    return Send(c, List());
  }
  if (auto* pc = std::get_if<protocol::PlaybackControl>(&m)) {
    const bool allowed = (client.roles & protocol::kRoleController) != 0;
    lock.unlock();
    if (auto e = Control(*pc, allowed, c))
      SendError(c, e->code, std::move(e->text), e->related_type, e->stream_id);
    return;
  }
  if (auto* rc = std::get_if<protocol::RecordControl>(&m)) {
    const bool allowed = (client.roles & protocol::kRoleController) != 0;
    lock.unlock();
    return HandleRecord(c, *rc, allowed);
  }
  if (auto* pub = std::get_if<protocol::PublishSample>(&m)) {
    return HandlePublish(c, client, *pub, lock);  // releases the lock
  }
  lock.unlock();
  SendError(c, ErrorCode::kUnexpectedMessage, "this message type is not accepted from a client",
            type);
}

std::optional<protocol::Error> Hub::Control(const protocol::PlaybackControl& pc, bool allowed,
                                            const ConnectionPtr& also,
                                            protocol::PlaybackState* state) {
  const auto type = static_cast<std::uint8_t>(protocol::MessageType::kPlaybackControl);
  auto refuse = [&](ErrorCode code, std::string text, std::uint32_t stream_id) {
    protocol::Error e;
    e.code = code;
    e.related_type = type;
    e.stream_id = stream_id;
    e.text = std::move(text);
    return std::optional<protocol::Error>(std::move(e));
  };
  Stream* s = Find(pc.stream_id, "");
  if (!s) return refuse(ErrorCode::kUnknownStream, "no stream " + std::to_string(pc.stream_id), 0);
  if (!allowed)
    return refuse(ErrorCode::kForbidden, "playback control needs the controller role", s->id());
  if (!s->replay())
    return refuse(ErrorCode::kInvalidArgument, "stream '" + s->name() + "' is live, not a replay",
                  s->id());
  const double now = NowSeconds();
  const ReplayState before = s->replay()->State(now);
  if (pc.action == protocol::PlaybackAction::kSeek &&
      !(pc.value >= 0.0 && pc.value <= before.end_s - before.start_s))
    return refuse(ErrorCode::kInvalidArgument,
                  "PLAYBACK_CONTROL.value: seek to " + std::to_string(pc.value) + " s, stream '" +
                      s->name() + "' has 0.." + std::to_string(before.end_s - before.start_s) +
                      " s",
                  s->id());
  if (pc.action == protocol::PlaybackAction::kSeek) {
    const Status st = s->replay()->Control(3, before.start_s + pc.value, now);
    if (!st.ok()) return refuse(ErrorCode::kInvalidArgument, st.message(), s->id());
  } else {
    const Status st = s->replay()->Control(static_cast<int>(pc.action), pc.value, now);
    if (!st.ok())
      return refuse(ErrorCode::kInvalidArgument, "PLAYBACK_CONTROL.value: " + st.message(),
                    s->id());
  }
  if (auto p = s->Playback(now)) {
    SendToSubscribers(s->id(), *p, also);
    if (state) *state = *p;
  }
  Broadcast(
      protocol::StreamAdvertise{s->Info()});  // the state (playing, paused, ended) may have changed
  return std::nullopt;
}

std::vector<Stream*> Hub::streams() const {
  std::vector<Stream*> out;
  for (const auto& s : streams_) out.push_back(s.get());
  return out;
}

namespace {

// A recording name from RECORD_CONTROL, or why it is refused (PROTOCOL.md §5 RECORD_CONTROL).
std::string RecordNameFault(const std::string& name) {
  if (name.find('/') != std::string::npos || name.find('\\') != std::string::npos)
    return "has a path separator";
  if (!name.empty() && name[0] == '.') return "starts with a dot";
  for (unsigned char ch : name)
    if (ch < 0x20 || ch == 0x7f) return "has a control character";
  return "";
}

std::string UtcStamp() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%SZ", &tm);
  return buf;
}

}  // namespace

void Hub::HandleRecord(const ConnectionPtr& c, const protocol::RecordControl& r, bool allowed) {
  const auto type = static_cast<std::uint8_t>(protocol::MessageType::kRecordControl);
  Stream* s = Find(r.stream_id, "");
  if (!s)
    return SendError(c, ErrorCode::kUnknownStream, "no stream " + std::to_string(r.stream_id),
                     type);
  if (!allowed)
    return SendError(c, ErrorCode::kForbidden, "recording control needs the controller role", type,
                     s->id());
  if (!s->live())
    return SendError(c, ErrorCode::kInvalidArgument,
                     "stream '" + s->name() + "' is a replay; only live streams are recorded", type,
                     s->id());
  if (options_.recordings_dir.empty())
    return SendError(c, ErrorCode::kInvalidArgument,
                     "recording is not configured on this server (recordings_dir)", type, s->id());
  if (r.action == protocol::RecordAction::kStop) {
    if (s->recording_path().empty())
      return SendError(c, ErrorCode::kInvalidArgument,
                       "stream '" + s->name() + "' is not recording", type, s->id());
    const Status st = s->CloseRecording();
    if (!st.ok())
      SendError(c, ErrorCode::kInternal, "closing the recording: " + st.message(), type, s->id());
    Broadcast(protocol::StreamAdvertise{s->Info()});
    return;
  }
  if (const std::string fault = RecordNameFault(r.name); !fault.empty())
    return SendError(c, ErrorCode::kInvalidArgument,
                     "RECORD_CONTROL.name: '" + r.name + "' " + fault, type, s->id());
  std::string name = r.name;
  if (name.empty()) {
    for (unsigned char ch : s->name())
      name += std::isalnum(ch) || ch == '-' || ch == '_' ? static_cast<char>(ch) : '_';
    name += "-" + UtcStamp();
  }
  if (name.size() < 6 || name.compare(name.size() - 6, 6, ".jsonl") != 0) name += ".jsonl";
  const Status st =
      s->StartRecording((std::filesystem::path(options_.recordings_dir) / name).string());
  if (!st.ok()) return SendError(c, ErrorCode::kInvalidArgument, st.message(), type, s->id());
  Broadcast(protocol::StreamAdvertise{s->Info()});
}

void Hub::HandlePublish(const ConnectionPtr& c, Client& client, const protocol::PublishSample& p,
                        std::unique_lock<std::mutex>& lock) {
  const std::uint8_t type = static_cast<std::uint8_t>(protocol::MessageType::kPublishSample);
  const std::uint64_t receipt = NowMicros();
  // Rate limit: a token bucket per connection.
  const auto now = std::chrono::steady_clock::now();
  client.tokens =
      std::min(options_.max_samples_per_second,
               client.tokens + std::chrono::duration<double>(now - client.refill).count() *
                                   options_.max_samples_per_second);
  client.refill = now;
  const bool limited = client.tokens < 1.0;
  if (!limited) client.tokens -= 1.0;
  // A flood is dropped, counted, and told once a second (an ERROR per dropped sample would fill
  // the control queue and cost the publisher its connection).
  bool tell = false;
  std::uint64_t dropped = 0;
  if (limited) {
    ++client.rate_dropped;
    if (now - client.last_rate_error >= std::chrono::seconds(1)) {
      tell = true;
      dropped = client.rate_dropped;
      client.rate_dropped = 0;
      client.last_rate_error = now;
    }
  }
  const bool publisher = (client.roles & protocol::kRolePublisher) != 0;
  Stream* s = Find(p.stream_id, p.stream_name);
  bool newly_publishing = false;
  if (s && publisher && s->live() &&
      std::find(client.publishing.begin(), client.publishing.end(), s->id()) ==
          client.publishing.end()) {
    if (s->TakePublisherSlot(c->id())) {
      client.publishing.push_back(s->id());
      publisher_gone_since_.erase(s);
      newly_publishing = true;
    }
  }
  const bool holds_slot = s && std::find(client.publishing.begin(), client.publishing.end(),
                                         s->id()) != client.publishing.end();
  const std::int64_t offset_us = client.clock_offset_us;
  lock.unlock();  // `client` is not touched after this
  if (limited) {
    samples_rate_limited_.fetch_add(1, std::memory_order_relaxed);
    if (tell)
      SendError(c, ErrorCode::kRateLimited,
                "more than " + std::to_string(static_cast<int>(options_.max_samples_per_second)) +
                    " samples per second; " + std::to_string(dropped) + " dropped",
                type);
    return;
  }
  if (!publisher)
    return SendError(c, ErrorCode::kForbidden, "publishing needs the publisher role", type);
  if (!s)
    return SendError(
        c, ErrorCode::kUnknownStream,
        "no stream " + (p.stream_id ? std::to_string(p.stream_id) : "'" + p.stream_name + "'"),
        type);
  if (!s->live())
    return SendError(c, ErrorCode::kInvalidArgument,
                     "stream '" + s->name() + "' is a replay, not live", type, s->id());
  if (!holds_slot)
    return SendError(c, ErrorCode::kPublisherExists,
                     "stream '" + s->name() + "' already has a publisher", type, s->id());
  JointSample sample;
  const auto decoded = decoders_.at(s)->Decode(p.body, &sample);
  if (!decoded.ok())
    return SendError(c, ErrorCode::kBadSample, decoded.status().message(), type, s->id());
  samples_received_.fetch_add(1, std::memory_order_relaxed);
  if (decoded->clamped > 0) samples_clamped_.fetch_add(1, std::memory_order_relaxed);
  if (decoded->has_sample) {
    // The publisher's capture time on our clock (its offset from our PINGs; none measured yet:
    // the same clock), never after our receipt (PROTOCOL.md section 8).
    std::uint64_t capture = receipt;
    if (p.capture_us != 0) {
      const std::int64_t ours = static_cast<std::int64_t>(p.capture_us) - offset_us;
      capture = ours > 0 ? std::min(static_cast<std::uint64_t>(ours), receipt) : receipt;
    }
    sample.t_s = static_cast<double>(capture) * 1e-6;
    s->live()->Publish(std::move(sample), capture, receipt);
  } else {
    samples_without_hand_.fetch_add(1, std::memory_order_relaxed);
  }
  if (newly_publishing) Broadcast(protocol::StreamAdvertise{s->Info()});
}

std::string Hub::StreamsJson() const {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& s : streams_) {
    const auto info = s->Info();
    nlohmann::json j = {{"id", info.stream_id},
                        {"name", info.name},
                        {"rig", info.rig},
                        {"kind", info.kind == protocol::StreamKind::kLive ? "live" : "replay"},
                        {"publisher_present", info.publisher_present},
                        {"state", static_cast<int>(info.state)},
                        {"recording", s->recording_path()},
                        {"vertex_counts", info.vertex_counts},
                        {"joints", s->rig().skeleton.names},
                        {"subscribers", s->subscriber_count()},
                        {"rate_hz", s->settings().rate_hz},
                        {"ticks", s->counters().ticks.load()},
                        {"frames_sent", s->counters().frames_sent.load()}};
    out.push_back(std::move(j));
  }
  return nlohmann::json{{"streams", out}}.dump(1) + "\n";
}

std::string Hub::MetricsText() const {
  std::ostringstream o;
  std::size_t clients = 0;
  {
    std::lock_guard lock(clients_mu_);
    clients = clients_.size();
  }
  o << "# HELP handcast_connections Open connections.\n# TYPE handcast_connections "
       "gauge\nhandcast_connections "
    << clients << "\n";
  o << "# TYPE handcast_connections_total counter\nhandcast_connections_total "
    << connections_total_.load() << "\n";
  o << "# TYPE handcast_streams gauge\nhandcast_streams " << streams_.size() << "\n";
  o << "# HELP handcast_streams_expired_total Live streams removed after their publisher stayed "
       "away too long.\n";
  o << "# TYPE handcast_streams_expired_total counter\nhandcast_streams_expired_total "
    << streams_expired_.load() << "\n";
  o << "# TYPE handcast_samples_received_total counter\nhandcast_samples_received_total "
    << samples_received_.load() << "\n";
  o << "# TYPE handcast_samples_rate_limited_total counter\nhandcast_samples_rate_limited_total "
    << samples_rate_limited_.load() << "\n";
  o << "# HELP handcast_samples_clamped_total Samples with angles clamped to the rig's limits.\n";
  o << "# TYPE handcast_samples_clamped_total counter\nhandcast_samples_clamped_total "
    << samples_clamped_.load() << "\n";
  o << "# HELP handcast_samples_without_hand_total Leap frames without a hand of the rig's side "
       "(the stream held its pose).\n";
  o << "# TYPE handcast_samples_without_hand_total counter\nhandcast_samples_without_hand_total "
    << samples_without_hand_.load() << "\n";
  o << "# TYPE handcast_stream_viewers gauge\n";
  for (const auto& s : streams_)
    o << "handcast_stream_viewers{stream=\"" << s->name() << "\"} " << s->subscriber_count()
      << "\n";
  o << "# TYPE handcast_stream_publishers gauge\n";
  for (const auto& s : streams_)
    o << "handcast_stream_publishers{stream=\"" << s->name() << "\"} "
      << (s->publisher_present() ? 1 : 0) << "\n";
  o << "# TYPE handcast_frames_encoded_total counter\n";
  for (const auto& s : streams_)
    o << "handcast_frames_encoded_total{stream=\"" << s->name() << "\"} "
      << s->counters().frames_encoded.load() << "\n";
  o << "# TYPE handcast_keyframes_total counter\n";
  for (const auto& s : streams_)
    o << "handcast_keyframes_total{stream=\"" << s->name() << "\"} "
      << s->counters().keyframes.load() << "\n";
  o << "# TYPE handcast_frames_sent_total counter\n";
  for (const auto& s : streams_)
    o << "handcast_frames_sent_total{stream=\"" << s->name() << "\"} "
      << s->counters().frames_sent.load() << "\n";
  o << "# TYPE handcast_bytes_encoded_total counter\n";
  for (const auto& s : streams_)
    o << "handcast_bytes_encoded_total{stream=\"" << s->name() << "\"} "
      << s->counters().bytes_encoded.load() << "\n";
  o << "# TYPE handcast_pipeline_seconds_total counter\n";
  for (const auto& s : streams_)
    o << "handcast_pipeline_seconds_total{stream=\"" << s->name() << "\"} "
      << s->counters().pipeline_us_total.load() * 1e-6 << "\n";
  o << "# TYPE handcast_encode_seconds_total counter\n";
  for (const auto& s : streams_)
    o << "handcast_encode_seconds_total{stream=\"" << s->name() << "\"} "
      << s->counters().encode_us_total.load() * 1e-6 << "\n";
  o << "# TYPE handcast_errors_total counter\n";
  for (std::size_t i = 1; i < std::size(errors_by_code_); ++i)
    if (const auto n = errors_by_code_[i].load())
      o << "handcast_errors_total{code=\"" << i << "\"} " << n << "\n";
  if (options_.extra_metrics) o << options_.extra_metrics();
  return o.str();
}

}  // namespace handcast
