#include "stream/hub.h"

#include <spdlog/spdlog.h>

#include <cctype>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "core/text.h"
#include "session/stream_json.h"

namespace handcast {

using protocol::ErrorCode;
using protocol::MessageType;

Hub::Hub(HubOptions options)
    : options_(std::move(options)),
      session_(*this, SessionOptions{options_.token, options_.token_for_viewing}) {}

Hub::~Hub() { Stop(); }

void Hub::AddStream(std::unique_ptr<Stream> stream) {
  SampleParseOptions parse;
  parse.clamp_to_limits = options_.clamp_to_limits;
  decoders_[stream.get()] = std::make_unique<SampleDecoder>(
      stream->rig(), parse, stream->settings().pose_checks, stream->settings().leap);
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
    if (s->replay_source())  // replays start playing (cannot fail)
      (void)s->replay_source()->Control(protocol::PlaybackAction::kPlay, 0.0, now);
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

void Hub::Housekeeping() {
  const auto now = std::chrono::steady_clock::now();
  // Live streams whose publisher has not come back in time: removed, and offered again anew.
  std::vector<Stream*> expired;
  if (options_.publisher_timeout_s > 0) {
    std::lock_guard lock(publishers_mu_);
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
    session_.ForgetStream(old_id);
    {
      std::lock_guard lock(publishers_mu_);
      for (auto& [id, publisher] : publishers_) std::erase(publisher.publishing, old_id);
    }
    s->Reassign(new_id);
    streams_expired_.fetch_add(1, std::memory_order_relaxed);
    spdlog::info("stream {}: no publisher for {} s; removed (id {}), offered again as id {}",
                 s->name(), options_.publisher_timeout_s, old_id, new_id);
    session_.Broadcast(protocol::StreamRemoved{old_id});
    session_.Broadcast(protocol::StreamAdvertise{s->Info()});
  }
  session_.Housekeeping();
  // PLAYBACK_STATE to every subscriber once a second while a replay plays.
  if (now >= next_playback_report_) {
    next_playback_report_ = now + std::chrono::seconds(1);
    const double t = NowSeconds();
    for (auto& s : streams_)
      if (s->replay_source() && s->replay_source()->State(t).playing)
        if (auto p = s->Playback(t)) session_.SendToSubscribers(s->id(), *p);
  }
}

Stream* Hub::Find(std::uint32_t id, const std::string& name) const {
  for (auto& s : streams_)
    if ((id != 0 && s->id() == id) || (id == 0 && s->name() == name)) return s.get();
  return nullptr;
}

protocol::StreamList Hub::List() const {
  protocol::StreamList list;
  for (const auto& s : streams_) list.streams.push_back(s->Info());
  return list;
}

std::vector<Stream*> Hub::streams() const {
  std::vector<Stream*> out;
  for (const auto& s : streams_) out.push_back(s.get());
  return out;
}

std::uint32_t Hub::Capabilities() const {
  std::uint32_t caps = protocol::kCapSamplesJson | protocol::kCapSamplesAngles |
                       protocol::kCapSamplesJointPoses | protocol::kCapSamplesLeap |
                       protocol::kCapPlaybackControl | protocol::kCapRootFrames |
                       protocol::kCapMeshoptUpdates;
  for (const auto& [stream, decoder] : decoders_) caps |= decoder->capabilities();
  if (!options_.recordings_dir.empty()) caps |= protocol::kCapRecording;
  return caps;
}

Hub::Subscribed Hub::Subscribe(const ConnectionPtr& c, const ClientView& client,
                               const protocol::Subscribe& sub) {
  const MessageType type = MessageType::kSubscribe;
  Stream* s = Find(sub.stream_id, sub.stream_name);
  if (!s)
    return {0, Refuse(ErrorCode::kUnknownStream,
                      "no stream " + (sub.stream_id ? std::to_string(sub.stream_id)
                                                    : "'" + sub.stream_name + "'"),
                      type)};
  if (s->settings().codec.root_frames && !(client.capabilities & protocol::kCapRootFrames))
    return {0, Refuse(ErrorCode::kInvalidArgument, RootFramesRefusal(s->name()), type, s->id())};
  if (std::string refusal = OptionsRefusal(sub.options, s->offered_options(), s->name(),
                                           "it has no wrinkles: its rig has no wrinkle curves, "
                                           "or they are off in its configuration");
      !refusal.empty())
    return {0, Refuse(ErrorCode::kInvalidArgument, std::move(refusal), type, s->id())};
  // meshopt_updates: granted in WELCOME (Capabilities) to every client; edge nodes do not offer
  // it (their frames come over NATS as the compute node encoded them, Draco only).
  const Status st = s->Subscribe(c, sub.lod, sub.options,
                                 (client.capabilities & protocol::kCapMeshoptUpdates) != 0);
  if (!st.ok()) return {0, Refuse(ErrorCode::kInvalidArgument, st.message(), type, s->id())};
  if (auto p = s->Playback(NowSeconds())) session_.Send(c, *p);
  return {s->id(), std::nullopt};
}

void Hub::Unsubscribe(const ConnectionPtr& c, std::uint32_t stream_id) {
  if (Stream* s = Find(stream_id, "")) s->Unsubscribe(c->id());
}

Refusal Hub::RequestKeyframe(const ConnectionPtr& c, const protocol::KeyframeRequest& kr) {
  Stream* s = Find(kr.stream_id, "");
  if (!s)
    return Refuse(ErrorCode::kUnknownStream, "no stream " + std::to_string(kr.stream_id),
                  MessageType::kKeyframeRequest);
  s->RequestKeyframe(c->id());
  return std::nullopt;
}

Refusal Hub::Control(const ConnectionPtr& c, const ClientView& client,
                     const protocol::PlaybackControl& pc) {
  return Control(pc, client.controller(), c);
}

void Hub::Closed(const ConnectionPtr& c, std::span<const std::uint32_t> subscriptions,
                 std::string_view reason) {
  for (std::uint32_t id : subscriptions)
    if (Stream* s = Find(id, "")) s->Unsubscribe(c->id());
  std::vector<std::uint32_t> publishing;
  {
    std::lock_guard lock(publishers_mu_);
    auto it = publishers_.find(c->id());
    if (it == publishers_.end()) return;
    publishing = std::move(it->second.publishing);
    publishers_.erase(it);
  }
  for (std::uint32_t id : publishing)
    if (Stream* s = Find(id, "")) {
      s->ReleasePublisherSlot(c->id());
      {
        std::lock_guard lock(publishers_mu_);
        publisher_gone_since_[s] = std::chrono::steady_clock::now();
      }
      spdlog::info("stream {}: publisher left ({}); holding the last pose", s->name(), reason);
      session_.Broadcast(protocol::StreamAdvertise{s->Info()});
    }
}

Refusal Hub::Control(const protocol::PlaybackControl& pc, bool allowed, const ConnectionPtr& also,
                     protocol::PlaybackState* state) {
  const MessageType type = MessageType::kPlaybackControl;
  Stream* s = Find(pc.stream_id, "");
  if (!s)
    return Refuse(ErrorCode::kUnknownStream, "no stream " + std::to_string(pc.stream_id), type);
  if (!allowed)
    return Refuse(ErrorCode::kForbidden, "playback control needs the controller role", type,
                  s->id());
  ReplaySource* replay = s->replay_source();
  if (!replay)
    return Refuse(ErrorCode::kInvalidArgument, "stream '" + s->name() + "' is live, not a replay",
                  type, s->id());
  const double now = NowSeconds();
  const ReplayState before = replay->State(now);
  if (pc.action == protocol::PlaybackAction::kSeek) {
    if (!(pc.value >= 0.0 && pc.value <= before.end_s - before.start_s))
      return Refuse(ErrorCode::kInvalidArgument,
                    "PLAYBACK_CONTROL.value: seek to " + std::to_string(pc.value) + " s, stream '" +
                        s->name() + "' has 0.." + std::to_string(before.end_s - before.start_s) +
                        " s",
                    type, s->id());
    const Status st = replay->Control(pc.action, before.start_s + pc.value, now);
    if (!st.ok()) return Refuse(ErrorCode::kInvalidArgument, st.message(), type, s->id());
  } else {
    const Status st = replay->Control(pc.action, pc.value, now);
    if (!st.ok())
      return Refuse(ErrorCode::kInvalidArgument, "PLAYBACK_CONTROL.value: " + st.message(), type,
                    s->id());
  }
  if (auto p = s->Playback(now)) {
    session_.SendToSubscribers(s->id(), *p, also);
    if (state) *state = *p;
  }
  // The state (playing, paused, ended) may have changed.
  session_.Broadcast(protocol::StreamAdvertise{s->Info()});
  return std::nullopt;
}

namespace {

// A recording name from RECORD_CONTROL, or why it is refused (PROTOCOL.md §5 RECORD_CONTROL).
std::string RecordNameFault(const std::string& name) {
  if (name.find('/') != std::string::npos || name.find('\\') != std::string::npos)
    return "has a path separator";
  if (!name.empty() && name[0] == '.') return "starts with a dot";
  return ControlCharacterFault(name);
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

Refusal Hub::Record(const ConnectionPtr&, const ClientView& client,
                    const protocol::RecordControl& r) {
  const MessageType type = MessageType::kRecordControl;
  Stream* s = Find(r.stream_id, "");
  if (!s)
    return Refuse(ErrorCode::kUnknownStream, "no stream " + std::to_string(r.stream_id), type);
  if (!client.controller())
    return Refuse(ErrorCode::kForbidden, "recording control needs the controller role", type,
                  s->id());
  if (!s->is_live())
    return Refuse(ErrorCode::kInvalidArgument,
                  "stream '" + s->name() + "' is a replay; only live streams are recorded", type,
                  s->id());
  if (options_.recordings_dir.empty())
    return Refuse(ErrorCode::kInvalidArgument,
                  "recording is not configured on this server (recordings_dir)", type, s->id());
  if (r.action == protocol::RecordAction::kStop) {
    if (s->recording_path().empty())
      return Refuse(ErrorCode::kInvalidArgument, "stream '" + s->name() + "' is not recording",
                    type, s->id());
    const Status st = s->CloseRecording();
    session_.Broadcast(protocol::StreamAdvertise{s->Info()});
    if (!st.ok())
      return Refuse(ErrorCode::kInternal, "closing the recording: " + st.message(), type, s->id());
    return std::nullopt;
  }
  if (const std::string fault = RecordNameFault(r.name); !fault.empty())
    return Refuse(ErrorCode::kInvalidArgument, "RECORD_CONTROL.name: '" + r.name + "' " + fault,
                  type, s->id());
  std::string name = r.name;
  if (name.empty()) {
    for (unsigned char ch : s->name())
      name += std::isalnum(ch) || ch == '-' || ch == '_' ? static_cast<char>(ch) : '_';
    name += "-" + UtcStamp();
  }
  if (name.size() < 6 || name.compare(name.size() - 6, 6, ".jsonl") != 0) name += ".jsonl";
  const Status st =
      s->StartRecording((std::filesystem::path(options_.recordings_dir) / name).string());
  if (!st.ok()) return Refuse(ErrorCode::kInvalidArgument, st.message(), type, s->id());
  session_.Broadcast(protocol::StreamAdvertise{s->Info()});
  return std::nullopt;
}

Refusal Hub::Publish(const ConnectionPtr& c, const ClientView& client,
                     const protocol::PublishSample& p) {
  const MessageType type = MessageType::kPublishSample;
  const std::uint64_t receipt = NowMicros();
  const auto now = std::chrono::steady_clock::now();
  Stream* s = Find(p.stream_id, p.stream_name);
  bool limited = false, tell = false, newly_publishing = false, holds_slot = false;
  std::uint64_t dropped = 0;
  {
    std::lock_guard lock(publishers_mu_);
    auto [it, first] = publishers_.try_emplace(c->id());
    Publisher& pub = it->second;
    if (first) {
      pub.tokens = options_.max_samples_per_second;
      pub.refill = now;
    }
    // Rate limit: a token bucket per connection. A flood is dropped, counted, and told once a
    // second (an ERROR per dropped sample would fill the control queue and cost the publisher
    // its connection).
    pub.tokens = std::min(options_.max_samples_per_second,
                          pub.tokens + std::chrono::duration<double>(now - pub.refill).count() *
                                           options_.max_samples_per_second);
    pub.refill = now;
    limited = pub.tokens < 1.0;
    if (!limited) pub.tokens -= 1.0;
    if (limited) {
      ++pub.rate_dropped;
      if (now - pub.last_rate_error >= std::chrono::seconds(1)) {
        tell = true;
        dropped = pub.rate_dropped;
        pub.rate_dropped = 0;
        pub.last_rate_error = now;
      }
    }
    auto holds = [&] {
      return std::find(pub.publishing.begin(), pub.publishing.end(), s->id()) !=
             pub.publishing.end();
    };
    if (!limited && s && client.publisher() && s->is_live() && !holds() &&
        s->TakePublisherSlot(c->id())) {
      pub.publishing.push_back(s->id());
      publisher_gone_since_.erase(s);
      newly_publishing = true;
    }
    holds_slot = s && holds();
  }
  if (limited) {
    samples_rate_limited_.fetch_add(1, std::memory_order_relaxed);
    if (s) WarnPublisher(c, client, s, 0, "", true);
    if (!tell) return std::nullopt;
    return Refuse(ErrorCode::kRateLimited,
                  "more than " + std::to_string(static_cast<int>(options_.max_samples_per_second)) +
                      " samples per second; " + std::to_string(dropped) + " dropped",
                  type);
  }
  if (!client.publisher())
    return Refuse(ErrorCode::kForbidden, "publishing needs the publisher role", type);
  if (!s)
    return Refuse(
        ErrorCode::kUnknownStream,
        "no stream " + (p.stream_id ? std::to_string(p.stream_id) : "'" + p.stream_name + "'"),
        type);
  if (!s->is_live())
    return Refuse(ErrorCode::kInvalidArgument, "stream '" + s->name() + "' is a replay, not live",
                  type, s->id());
  if (!holds_slot)
    return Refuse(ErrorCode::kPublisherExists, "stream '" + s->name() + "' already has a publisher",
                  type, s->id());
  if (newly_publishing) session_.Broadcast(protocol::StreamAdvertise{s->Info()});
  JointSample sample;
  const auto decoded = decoders_.at(s)->Decode(p.body, &sample);
  if (!decoded.ok()) {
    samples_refused_.fetch_add(1, std::memory_order_relaxed);
    WarnPublisher(c, client, s, 0, decoded.status().message(), false);
    return Refuse(ErrorCode::kBadSample, decoded.status().message(), type, s->id());
  }
  WarnPublisher(c, client, s, static_cast<std::uint64_t>(decoded->clamped), "", false);
  samples_received_.fetch_add(1, std::memory_order_relaxed);
  if (decoded->clamped > 0) samples_clamped_.fetch_add(1, std::memory_order_relaxed);
  if (!decoded->has_sample) {
    samples_without_hand_.fetch_add(1, std::memory_order_relaxed);
    return std::nullopt;
  }
  // The publisher's capture time on our clock (its offset from our PINGs; none measured yet: the
  // same clock), never after our receipt (PROTOCOL.md section 8).
  std::uint64_t capture = receipt;
  if (p.capture_us != 0) {
    const std::int64_t ours = static_cast<std::int64_t>(p.capture_us) - client.clock_offset_us;
    capture = ours > 0 ? std::min(static_cast<std::uint64_t>(ours), receipt) : receipt;
  }
  sample.t_s = static_cast<double>(capture) * 1e-6;
  s->live_source()->Publish(std::move(sample), capture, receipt);
  return std::nullopt;
}

void Hub::WarnPublisher(const ConnectionPtr& c, const ClientView& client, Stream* s,
                        std::uint64_t clamped_angles, const std::string& refusal, bool dropped) {
  const auto now = std::chrono::steady_clock::now();
  const std::uint64_t vertices = s->counters().clamped_vertices.load(std::memory_order_relaxed);
  const std::uint64_t frames = s->counters().clamped_frames.load(std::memory_order_relaxed);
  nlohmann::json status;
  {
    std::lock_guard lock(publishers_mu_);
    auto it = publishers_.find(c->id());
    if (it == publishers_.end()) return;
    Publisher& pub = it->second;
    auto [wit, fresh] = pub.warnings.try_emplace(s->id());
    Publisher::Warnings& w = wit->second;
    if (fresh) {  // only what happens from now on is this publisher's
      w.vertices_clamped_seen = vertices;
      w.frames_clamped_seen = frames;
    }
    if (clamped_angles > 0) {
      ++w.samples_clamped;
      w.angles_clamped += clamped_angles;
    }
    if (!refusal.empty()) {
      ++w.samples_refused;
      w.last_refusal = refusal;
    }
    if (dropped) ++w.samples_dropped;
    const bool clamped_mesh = frames > w.frames_clamped_seen;
    if (!(client.capabilities & protocol::kCapStatus) || !(w.any() || clamped_mesh) ||
        now - pub.last_status < std::chrono::seconds(1))
      return;
    pub.last_status = now;
    status = {{"type", "publisher"},
              {"stream_id", s->id()},
              {"stream", s->name()},
              {"period_s", 1.0},
              {"samples_clamped", w.samples_clamped},
              {"angles_clamped", w.angles_clamped},
              {"samples_refused", w.samples_refused},
              {"samples_dropped", w.samples_dropped},
              {"vertices_clamped", vertices - w.vertices_clamped_seen},
              {"frames_clamped", frames - w.frames_clamped_seen}};
    std::vector<std::string> warnings;
    if (w.samples_clamped > 0)
      warnings.push_back(std::to_string(w.angles_clamped) + " joint angles of " +
                         std::to_string(w.samples_clamped) +
                         " samples clamped to the rig's limits");
    if (w.samples_refused > 0)
      warnings.push_back(std::to_string(w.samples_refused) +
                         " samples refused (bad_sample), the last: " + w.last_refusal);
    if (w.samples_dropped > 0)
      warnings.push_back(std::to_string(w.samples_dropped) + " samples dropped (rate_limited)");
    if (clamped_mesh)
      warnings.push_back(std::to_string(vertices - w.vertices_clamped_seen) +
                         " mesh vertices clamped into the stream's quantisation box in " +
                         std::to_string(frames - w.frames_clamped_seen) + " frames");
    status["warnings"] = warnings;
    if (!w.last_refusal.empty()) status["last_refusal"] = w.last_refusal;
    w = Publisher::Warnings{};
    w.vertices_clamped_seen = vertices;
    w.frames_clamped_seen = frames;
  }
  session_.Send(c, protocol::StatusReport{status.dump()});
}

std::string Hub::StreamsJson() const {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& s : streams_) {
    nlohmann::json j = StreamRecordJson(s->Info());
    j["recording"] = s->recording_path();
    j["joints"] = s->rig().skeleton.names;
    j["subscribers"] = s->subscriber_count();
    j["rate_hz"] = s->settings().rate_hz;
    j["ticks"] = s->counters().ticks.load();
    j["frames_sent"] = s->counters().frames_sent.load();
    out.push_back(std::move(j));
  }
  return nlohmann::json{{"streams", out}}.dump(1) + "\n";
}

void Hub::WriteMetrics(MetricsWriter& w) const {
  w.Single("handcast_streams", MetricType::kGauge, "Streams served.",
           static_cast<std::uint64_t>(streams_.size()));
  w.Single("handcast_streams_expired_total", MetricType::kCounter,
           "Live streams removed after their publisher stayed away too long.",
           streams_expired_.load());
  w.Single("handcast_samples_received_total", MetricType::kCounter,
           "Samples accepted from publishers.", samples_received_.load());
  w.Single("handcast_samples_rate_limited_total", MetricType::kCounter,
           "Samples dropped by the per-publisher rate limit.", samples_rate_limited_.load());
  w.Single("handcast_samples_refused_total", MetricType::kCounter,
           "Samples refused with bad_sample (malformed or failing the semantic checks).",
           samples_refused_.load());
  w.Single("handcast_samples_clamped_total", MetricType::kCounter,
           "Samples with angles clamped to the rig's limits.", samples_clamped_.load());
  w.Single("handcast_samples_without_hand_total", MetricType::kCounter,
           "Leap frames without a hand of the rig's side (the stream held its pose).",
           samples_without_hand_.load());
  auto per_stream = [&](const char* name, MetricType type, const char* help, auto value) {
    w.Family(name, type, help);
    for (const auto& s : streams_) w.Sample(value(*s), {{"stream", s->name()}});
  };
  using U = std::uint64_t;
  per_stream("handcast_stream_viewers", MetricType::kGauge, "Viewers subscribed.",
             [](const Stream& s) { return static_cast<U>(s.subscriber_count()); });
  per_stream("handcast_stream_publishers", MetricType::kGauge, "1 while a publisher is connected.",
             [](const Stream& s) { return static_cast<U>(s.publisher_present() ? 1 : 0); });
  per_stream("handcast_frames_encoded_total", MetricType::kCounter, "Frames encoded (all levels).",
             [](const Stream& s) { return s.counters().frames_encoded.load(); });
  per_stream("handcast_stream_clamped_vertices_total", MetricType::kCounter,
             "Vertices the encoder clamped into the stream's quantisation box (every level).",
             [](const Stream& s) { return s.counters().clamped_vertices.load(); });
  per_stream("handcast_stream_clamped_frames_total", MetricType::kCounter,
             "Encoded frames with a vertex clamped into the quantisation box.",
             [](const Stream& s) { return s.counters().clamped_frames.load(); });
  per_stream("handcast_keyframes_total", MetricType::kCounter, "Keyframes encoded.",
             [](const Stream& s) { return s.counters().keyframes.load(); });
  per_stream("handcast_frames_sent_total", MetricType::kCounter,
             "Frames handed to viewers' queues.",
             [](const Stream& s) { return s.counters().frames_sent.load(); });
  per_stream("handcast_bytes_encoded_total", MetricType::kCounter, "Bytes of encoded frames.",
             [](const Stream& s) { return s.counters().bytes_encoded.load(); });
  per_stream("handcast_pipeline_seconds_total", MetricType::kCounter,
             "Time in the geometry pipeline (pose to normals).",
             [](const Stream& s) { return s.counters().pipeline_us_total.load() * 1e-6; });
  per_stream("handcast_encode_seconds_total", MetricType::kCounter, "Time encoding frames.",
             [](const Stream& s) { return s.counters().encode_us_total.load() * 1e-6; });
  auto per_level = [&](const char* name, const char* help, auto histogram) {
    w.Family(name, MetricType::kHistogram, help);
    for (const auto& s : streams_)
      for (std::size_t l = 0; l < s->settings().lod_levels.size(); ++l)
        w.Histogram(histogram(s->timings(l)).Read(),
                    {{"stream", s->name()}, {"lod", std::to_string(l)}});
  };
  per_level("handcast_encode_seconds", "Encoding time of one frame.",
            [](const LodTimings& t) -> const Histogram& { return *t.encode_seconds; });
  per_level("handcast_capture_to_send_seconds",
            "Sample capture to the frame's write to a viewer's socket.",
            [](const LodTimings& t) -> const Histogram& { return *t.capture_to_send_seconds; });
  if (options_.extra_metrics) options_.extra_metrics(w);
}

}  // namespace handcast
