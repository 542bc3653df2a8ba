#include "stream/stream.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <glm/geometric.hpp>
#include <mutex>

#include "protocol/cpp/codec.h"

namespace handcast {
namespace {

std::uint64_t ElapsedUs(std::chrono::steady_clock::time_point since) {
  return static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::microseconds>(
                                        std::chrono::steady_clock::now() - since)
                                        .count());
}

// The quantisation cube of a rig: every vertex within the rig's reach from its root (the
// largest rest distance from the root joint), grown by 20 % and the wrinkle height. Root
// motion is relative to the bind placement; a stream whose root travels far uses a bigger box
// (codec.box in the stream config).
StatusOr<QuantizationBox> ReachBox(const Rig& rig) {
  int root = 0;
  for (int j = 0; j < rig.skeleton.joint_count(); ++j)
    if (rig.skeleton.parents[static_cast<std::size_t>(j)] < 0) {
      root = j;
      break;
    }
  const glm::vec3 centre(rig.skeleton.bind_world[static_cast<std::size_t>(root)][3]);
  float reach = 0.0f;
  for (const auto& p : rig.mesh.positions_m) reach = std::max(reach, glm::distance(p, centre));
  return QuantizationBoxForReach(centre, reach * 1.2f + 0.005f);
}

}  // namespace

StatusOr<std::unique_ptr<Stream>> Stream::Create(std::uint32_t id, const StreamSettings& settings,
                                                 const std::string& cache_dir) {
  const std::string where = "stream '" + settings.name + "'";
  if (settings.lod_levels.empty() || settings.lod_levels.size() > protocol::kMaxLods)
    return InvalidArgument(where + ": lods: expected 1.." + std::to_string(protocol::kMaxLods) +
                           " levels");
  if (!(settings.rate_hz >= 1.0 && settings.rate_hz <= 1000.0))
    return InvalidArgument(where + ": rate_hz: expected 1..1000");
  std::unique_ptr<Stream> s(new Stream());
  s->id_ = id;
  s->settings_ = settings;
  auto loaded = LoadRig(settings.rig);
  if (!loaded.ok()) return loaded.status().WithContext(where);
  s->loaded_ = std::move(loaded).value();
  auto stages = ReadRigStageConfig(s->loaded_.config);
  if (!stages.ok()) return stages.status().WithContext(where);
  s->stages_ = std::move(stages).value();
  auto weights = ResolveSkinWeights(s->loaded_.rig, s->loaded_.rig.default_weights, s->stages_.heat,
                                    cache_dir);
  if (!weights.ok()) return weights.status().WithContext(where);
  s->weights_ = std::move(weights).value();

  FrameCodecOptions codec = settings.codec;
  if (!(codec.box.range_m > 0.0f)) {
    HANDCAST_ASSIGN_OR_RETURN(codec.box, ReachBox(s->loaded_.rig));
  }
  codec.compression = settings.stretch;
  // Meshopt updates need the keyframe every viewer of the level holds (kFromKeyframe).
  codec.meshopt_updates = codec.meshopt_updates && codec.delta_format == DeltaFormat::kFromKeyframe;
  s->settings_.codec = codec;
  const bool wrinkles = settings.wrinkles && s->stages_.curves.has_value();
  // A stream with wrinkles offers its viewers the mesh without them (PROTOCOL.md, variants).
  s->offered_options_ = wrinkles ? protocol::kOptionNoWrinkles : 0u;
  std::vector<std::uint32_t> variants = {0u};
  if (wrinkles) variants.push_back(protocol::kOptionNoWrinkles);
  for (int level : settings.lod_levels) {
    Lod lod;
    lod.level = level;
    DeformOptions o;
    o.subdiv_level = level;
    o.wrinkles = wrinkles;
    o.stretch_map = settings.stretch;
    o.wrinkle = s->stages_.wrinkle;
    o.r_min_override_m = s->stages_.r_min_override_m;
    auto plan = DeformPlan::Create(s->loaded_.rig, s->weights_,
                                   wrinkles ? &*s->stages_.curves : nullptr, o);
    if (!plan.ok())
      return plan.status().WithContext(where + ": lod level " + std::to_string(level));
    lod.plan = std::move(plan).value();
    lod.frame = DeformFrame::For(*lod.plan);
    for (std::uint32_t options : variants) {
      Variant variant;
      variant.options = options;
      auto enc =
          FrameEncoder::Create(codec, lod.plan->output_indices(), lod.plan->output_vertex_count());
      if (!enc.ok())
        return enc.status().WithContext(where + ": encoder, level " + std::to_string(level));
      variant.encoder.emplace(std::move(enc).value());
      lod.variants.push_back(std::move(variant));
    }
    lod.timings.encode_seconds = std::make_shared<Histogram>(Histogram::LatencyBucketsSeconds());
    lod.timings.capture_to_send_seconds =
        std::make_shared<Histogram>(Histogram::LatencyBucketsSeconds());
    s->lods_.push_back(std::move(lod));
  }
  const int joints = s->loaded_.rig.skeleton.joint_count();
  if (settings.live) {
    s->live_ = std::make_unique<LiveSource>(joints);
    if (!settings.record_path.empty())
      HANDCAST_RETURN_IF_ERROR(
          s->StartRecording(settings.record_path).WithContext(where + ": record"));
  } else {
    if (!settings.replay_samples || settings.replay_samples->empty())
      return InvalidArgument(where + ": a replay stream needs samples");
    if (settings.replay_samples->front().angles_rad.size() != static_cast<std::size_t>(joints))
      return InvalidArgument(where + ": the recording's joint count does not match rig " +
                             s->loaded_.rig.name);
    auto cursor = ReplayCursor::Create(settings.replay_samples);
    if (!cursor.ok()) return cursor.status().WithContext(where);
    s->replay_ = std::make_unique<ReplaySource>(std::move(cursor).value(), settings.replay_origin);
    const double now = 0.0;
    HANDCAST_RETURN_IF_ERROR(s->replay_->Control(protocol::PlaybackAction::kLoop,
                                                 settings.replay_loop ? 1.0 : 0.0, now));
    HANDCAST_RETURN_IF_ERROR(
        s->replay_->Control(protocol::PlaybackAction::kSpeed, settings.replay_speed, now));
  }
  return s;
}

Status Stream::StartRecording(const std::string& requested) {
  if (!live_)
    return InvalidArgument("stream '" + name() + "' is a replay; only live streams are recorded");
  std::lock_guard lock(recorder_mu_);
  if (recorder_)
    return InvalidArgument("stream '" + name() + "' is already recording to " + recorder_->path());
  std::string path = requested;
  std::error_code ec;
  if (const auto dir = std::filesystem::path(path).parent_path(); !dir.empty())
    std::filesystem::create_directories(dir, ec);
  for (int i = 1; std::filesystem::exists(path) && i < 1000; ++i)
    path = requested + "." + std::to_string(i);
  SampleLogWriterOptions wo;
  wo.sync = LogSyncPolicy::kPeriodic;
  HANDCAST_ASSIGN_OR_RETURN(recorder_,
                            SampleLogWriter::Create(path, loaded_.rig, settings_.rate_hz, wo));
  recording_.store(true);
  spdlog::info("stream {}: recording to {}", name(), path);
  return Status::Ok();
}

std::string Stream::recording_path() const {
  std::lock_guard lock(recorder_mu_);
  return recorder_ ? recorder_->path() : "";
}

Status Stream::CloseRecording() {
  std::lock_guard lock(recorder_mu_);
  if (!recorder_) return Status::Ok();
  const Status st = recorder_->Close();
  spdlog::info("stream {}: recording {} closed ({} records)", name(), recorder_->path(),
               recorder_->records());
  recorder_.reset();
  recording_.store(false);
  return st;
}

void Stream::Reassign(std::uint32_t new_id) {
  {
    std::lock_guard lock(subscribers_mu_);
    subscribers_.clear();
  }
  // A recording goes on across the publisher's gap (issue 15): the next publisher's samples are
  // appended to the same log, their times showing the gap (a replay holds the pose through it).
  if (const std::string path = recording_path(); !path.empty())
    spdlog::info("stream {}: recording to {} goes on; the publisher's next samples follow the gap",
                 name(), path);
  if (live_) live_->Reset();
  publisher_.store(0);
  id_.store(new_id, std::memory_order_release);
}

std::chrono::nanoseconds Stream::period() const {
  return std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / settings_.rate_hz));
}

protocol::StreamInfo Stream::Info() const {
  protocol::StreamInfo info;
  info.stream_id = id();
  info.name = settings_.name;
  info.rig = loaded_.rig.name.substr(0, protocol::kMaxNameBytes);
  info.kind = live_ ? protocol::StreamKind::kLive : protocol::StreamKind::kReplay;
  info.has_stretch = settings_.stretch;
  info.publisher_present = publisher_present();
  info.recording = recording_.load();
  info.root_frames = settings_.codec.root_frames;
  for (const auto& lod : lods_)
    info.vertex_counts.push_back(
        static_cast<std::uint32_t>(lod.variants.front().encoder->decoded_vertex_count()));
  info.options = offered_options_;
  // The grid every level's encoder quantises on (the box as Draco rounds it; one per stream).
  const FrameCodecOptions& codec = lods_.front().variants.front().encoder->options();
  info.grid_origin_m = {codec.box.origin_m.x, codec.box.origin_m.y, codec.box.origin_m.z};
  info.grid_range_m = codec.box.range_m;
  info.position_bits = static_cast<std::uint8_t>(codec.position_bits);
  info.compression_bits = static_cast<std::uint8_t>(codec.compression_bits);
  switch (codec.delta_format) {
    case DeltaFormat::kPositions:
      info.delta_format = protocol::DeltaFormat::kPositions;
      break;
    case DeltaFormat::kFromPrevious:
      info.delta_format = protocol::DeltaFormat::kFromPrevious;
      break;
    case DeltaFormat::kFromKeyframe:
      info.delta_format = protocol::DeltaFormat::kFromKeyframe;
      break;
  }
  if (live_) {
    info.state = publisher_present() ? protocol::StreamState::kPlaying
                                     : protocol::StreamState::kPublisherGone;
    if (!publisher_present() && live_->received() == 0)
      info.state = protocol::StreamState::kWaiting;
  } else {
    const ReplayState r = replay_->State(0.0);
    info.state =
        r.ended ? protocol::StreamState::kEnded
                : (r.playing ? protocol::StreamState::kPlaying : protocol::StreamState::kPaused);
  }
  return info;
}

std::optional<protocol::PlaybackState> Stream::Playback(double now_s) const {
  if (!replay_) return std::nullopt;
  const ReplayState r = replay_->State(now_s);
  protocol::PlaybackState p;
  p.stream_id = id();
  p.playing = r.playing;
  p.loop = r.loop;
  p.speed = r.speed;
  p.position_s = r.position_s - r.start_s;
  p.duration_s = r.end_s - r.start_s;
  return p;
}

Status Stream::Subscribe(const ConnectionPtr& connection, int lod, std::uint32_t options,
                         bool meshopt) {
  if (lod < 0 || lod >= static_cast<int>(lods_.size()))
    return InvalidArgument("stream '" + name() + "' has levels of detail 0.." +
                           std::to_string(lods_.size() - 1));
  // The session refuses what the stream does not offer with the protocol's text
  // (OptionsRefusal); this is the stream's own check.
  std::size_t variant = 0;
  const auto& variants = lods_.front().variants;
  while (variant < variants.size() && variants[variant].options != options) ++variant;
  if (variant == variants.size())
    return InvalidArgument("options " + protocol::OptionNames(options) + ": stream '" + name() +
                           "' does not offer this variant");
  std::lock_guard lock(subscribers_mu_);
  for (auto& s : subscribers_)
    if (s.connection_id == connection->id()) {
      s.lod = lod;
      s.variant = variant;
      s.needs_keyframe = true;
      s.meshopt = meshopt;
      s.meshopt = meshopt;
      return Status::Ok();
    }
  subscribers_.push_back({connection, connection->id(), lod, variant, true, meshopt});
  return Status::Ok();
}

void Stream::Unsubscribe(std::uint64_t connection_id) {
  std::lock_guard lock(subscribers_mu_);
  std::erase_if(subscribers_,
                [&](const Subscriber& s) { return s.connection_id == connection_id; });
}

void Stream::RequestKeyframe(std::uint64_t connection_id) {
  std::lock_guard lock(subscribers_mu_);
  for (auto& s : subscribers_)
    if (s.connection_id == connection_id) s.needs_keyframe = true;
}

std::size_t Stream::subscriber_count() const {
  std::lock_guard lock(subscribers_mu_);
  return subscribers_.size();
}

bool Stream::TakePublisherSlot(std::uint64_t connection_id) {
  std::uint64_t expected = 0;
  return publisher_.compare_exchange_strong(expected, connection_id) || expected == connection_id;
}

void Stream::ReleasePublisherSlot(std::uint64_t connection_id) {
  std::uint64_t expected = connection_id;
  publisher_.compare_exchange_strong(expected, 0);
}

namespace {

SharedBytes BuildFrameMessage(protocol::FrameHeader header, std::span<const std::uint8_t> payload,
                              const FrameRoot* root) {
  auto bytes = std::make_shared<std::vector<std::uint8_t>>();
  const std::size_t root_bytes = root != nullptr ? kFrameRootBytes : 0;
  bytes->reserve(protocol::kFrameHeaderBytes + root_bytes + payload.size());
  header.root = root != nullptr;
  protocol::EncodeFrameHeader(header, root_bytes + payload.size(), *bytes);
  if (root != nullptr) AppendFrameRoot(*root, *bytes);
  bytes->insert(bytes->end(), payload.begin(), payload.end());
  return bytes;
}

// The meshopt update against the keyframe, as a FRAME message, made by the first connection
// that needs it (a viewer that skipped a frame) on its own strand, shared by the others.
class MeshoptFromKeyframeMessage final : public DeferredBytes {
 public:
  MeshoptFromKeyframeMessage(FrameEncoder::MeshoptFromKeyframe update,
                             const protocol::FrameHeader& header, const FrameRoot* root)
      : update_(std::move(update)), header_(header), has_root_(root != nullptr) {
    if (root) root_ = *root;
  }
  SharedBytes Get() const override {
    std::call_once(once_, [this] {
      std::vector<std::uint8_t> payload;
      const Status st = update_.Write(payload);
      if (!st.ok()) {
        spdlog::error("stream {}: meshopt update against the keyframe: {}", header_.stream_id,
                      st.ToString());
        return;
      }
      bytes_ = BuildFrameMessage(header_, payload, has_root_ ? &root_ : nullptr);
    });
    return bytes_;
  }

 private:
  FrameEncoder::MeshoptFromKeyframe update_;
  protocol::FrameHeader header_;
  bool has_root_;
  FrameRoot root_;
  mutable std::once_flag once_;
  mutable SharedBytes bytes_;
};

}  // namespace

SharedBytes Stream::FrameMessage(protocol::FrameHeader header,
                                 std::span<const std::uint8_t> payload,
                                 const FrameRoot* root) const {
  return BuildFrameMessage(header, payload, root);
}

void Stream::NoteClamped(std::size_t clamped, std::size_t lod) {
  if (clamped == 0) return;
  counters_.clamped_vertices.fetch_add(clamped, std::memory_order_relaxed);
  counters_.clamped_frames.fetch_add(1, std::memory_order_relaxed);
  if (clamp_logged_) return;
  clamp_logged_ = true;
  const QuantizationBox& b = lods_[lod].variants.front().encoder->options().box;
  spdlog::warn(
      "stream {}: {} vertices of a frame (level {}) clamped into the quantisation box (origin "
      "({}, {}, {}) m, side {} m{}); counted in handcast_stream_clamped_vertices_total, logged "
      "once per stream",
      name(), clamped, lod, b.origin_m.x, b.origin_m.y, b.origin_m.z, b.range_m,
      settings_.codec.root_frames ? ", about the hand's root" : ", absolute: codec.box");
}

void Stream::EncodeAndSend(const TickFrame& tick, std::size_t l, std::size_t v,
                           std::span<const glm::vec3> positions, std::span<const glm::vec3> normals,
                           bool any_keyframe) {
  Lod& lod = lods_[l];
  Variant& out = lod.variants[v];
  const std::vector<Target>& targets = targets_;
  const SourceSample& sample = *tick.sample;
  const std::uint64_t sequence = tick.sequence;
  const std::uint32_t stream_id = tick.stream_id;
  const FrameRoot* frame_root = tick.root;
  // 3. Encode: a keyframe on the interval (to everyone) or for late joiners; else an update.
  // Who gets a keyframe off the interval depends on the delta format (frame_codec.h):
  //   kPositions     updates are self-contained: a keyframe is encoded for the joiners only.
  //   kFromKeyframe  updates are relative to the last keyframe every viewer of the level holds:
  //                  joiners get that keyframe's message (cached) and then this tick's update.
  //   kFromPrevious  updates chain: a keyframe restarts every viewer's chain, so all get it.
  const DeltaFormat format = out.encoder->options().delta_format;
  const bool interval_keyframe =
      out.ticks_since_keyframe == 0 ||
      out.ticks_since_keyframe >= static_cast<std::uint64_t>(settings_.keyframe_interval) ||
      (any_keyframe && format == DeltaFormat::kFromPrevious) ||
      (format == DeltaFormat::kFromKeyframe && !out.last_keyframe);
  const bool joiners_share_keyframe = format == DeltaFormat::kFromKeyframe;
  protocol::FrameHeader header;
  header.stream_id = stream_id;
  header.sequence = sequence;
  header.lod = static_cast<std::uint8_t>(l);
  header.stretch = settings_.stretch;
  header.capture_us = sample.capture_us;
  header.receipt_us = sample.receipt_us;
  SharedBytes keyframe, update, meshopt;
  std::shared_ptr<const DeferredBytes> meshopt_fallback;
  std::uint64_t meshopt_reference = 0;
  const auto t1 = std::chrono::steady_clock::now();
  const std::span<const float> compression = settings_.stretch
                                                 ? std::span<const float>(lod.frame.out_compression)
                                                 : std::span<const float>();
  if (interval_keyframe || (any_keyframe && !joiners_share_keyframe)) {
    const std::span<const glm::vec3> keyframe_normals =
        out.encoder->options().normals ? normals : std::span<const glm::vec3>();
    const Status enc = out.encoder->EncodeKeyframe(positions, keyframe_normals, compression,
                                                   out.payload, sequence);
    if (!enc.ok()) {
      spdlog::error("stream {}: keyframe: {}", name(), enc.ToString());
      return;
    }
    header.keyframe = true;
    header.normals = out.encoder->options().normals;
    header.encode_done_us = NowMicros();
    NoteClamped(out.encoder->last_clamped_count(), l);
    keyframe = FrameMessage(header, out.payload, frame_root);
    if (interval_keyframe) {
      out.last_keyframe = keyframe;
      out.last_keyframe_sequence = sequence;
    }
    counters_.keyframes.fetch_add(1, std::memory_order_relaxed);
    counters_.bytes_encoded.fetch_add(keyframe->size(), std::memory_order_relaxed);
  }
  if (!interval_keyframe) {
    bool anyone_updated = false, anyone_meshopt = false;
    const bool meshopt_on = out.encoder->options().meshopt_updates;
    for (const auto& t : targets) {
      if (t.lod != static_cast<int>(l) || t.variant != v ||
          !(!t.needs_keyframe || joiners_share_keyframe))
        continue;
      if (meshopt_on && t.meshopt)
        anyone_meshopt = true;
      else
        anyone_updated = true;
    }
    if (anyone_meshopt) {
      const Status enc =
          out.encoder->EncodeMeshoptUpdate(positions, compression, out.payload, sequence);
      if (!enc.ok()) {
        spdlog::error("stream {}: meshopt update: {}", name(), enc.ToString());
        return;
      }
      header.keyframe = false;
      header.normals = false;
      header.encode_done_us = NowMicros();
      NoteClamped(out.encoder->last_clamped_count(), l);
      meshopt = FrameMessage(header, out.payload, frame_root);
      meshopt_reference = out.encoder->last_meshopt_reference();
      meshopt_fallback = std::make_shared<const MeshoptFromKeyframeMessage>(
          out.encoder->LastMeshoptFromKeyframe(), header, frame_root);
      counters_.bytes_encoded.fetch_add(meshopt->size(), std::memory_order_relaxed);
    }
    if (anyone_updated) {
      const Status enc = out.encoder->EncodeDelta(positions, compression, out.payload);
      if (!enc.ok()) {
        spdlog::error("stream {}: update: {}", name(), enc.ToString());
        return;
      }
      header.keyframe = false;
      header.normals = false;
      header.encode_done_us = NowMicros();
      NoteClamped(out.encoder->last_clamped_count(), l);
      update = FrameMessage(header, out.payload, frame_root);
      counters_.bytes_encoded.fetch_add(update->size(), std::memory_order_relaxed);
    }
  }
  const std::uint64_t encode_us = ElapsedUs(t1);
  counters_.encode_us_total.fetch_add(encode_us, std::memory_order_relaxed);
  lod.timings.encode_seconds->Observe(static_cast<double>(encode_us) * 1e-6);
  counters_.frames_encoded.fetch_add(1, std::memory_order_relaxed);
  out.ticks_since_keyframe = interval_keyframe ? 1 : out.ticks_since_keyframe + 1;
  out.last_update = update;
  out.last_update_sequence = sequence;
  out.last_meshopt = meshopt;
  out.last_meshopt_reference = meshopt_reference;
  out.last_meshopt_fallback = meshopt_fallback;
  const auto interval = static_cast<std::uint64_t>(settings_.keyframe_interval);
  const auto to_keyframe = static_cast<std::uint32_t>(
      interval > out.ticks_since_keyframe ? interval - out.ticks_since_keyframe : 1);
  // 4. Publish: one shared buffer per encoded frame for every viewer of this level.
  // A held pose's frames are not this sample's latency (its capture time is old).
  const std::shared_ptr<Histogram> latency =
      sample.fresh ? lod.timings.capture_to_send_seconds : nullptr;
  for (const auto& t : targets) {
    if (t.lod != static_cast<int>(l) || t.variant != v) continue;
    if (interval_keyframe || (t.needs_keyframe && !joiners_share_keyframe)) {
      if (!keyframe) continue;
      t.connection->SendFrame({stream_id, true, keyframe, sequence, latency, sample.capture_us});
      counters_.frames_sent.fetch_add(1, std::memory_order_relaxed);
      continue;
    }
    if (t.needs_keyframe) {  // kFromKeyframe: the keyframe the updates refer to, then the update
      // Not this sample's: no latency observed.
      t.connection->SendFrame({stream_id, true, out.last_keyframe, out.last_keyframe_sequence});
      counters_.frames_sent.fetch_add(1, std::memory_order_relaxed);
    }
    if (meshopt && t.meshopt) {
      OutboundFrame f{stream_id, false, meshopt, sequence, latency, sample.capture_us, to_keyframe};
      f.chained_reference = meshopt_reference;
      f.fallback = meshopt_fallback;
      t.connection->SendFrame(std::move(f));
      counters_.frames_sent.fetch_add(1, std::memory_order_relaxed);
      continue;
    }
    if (!update) continue;
    t.connection->SendFrame(
        {stream_id, false, update, sequence, latency, sample.capture_us, to_keyframe});
    counters_.frames_sent.fetch_add(1, std::memory_order_relaxed);
  }
}

void Stream::Tick(double now_s, std::uint64_t now_us) {
  counters_.ticks.fetch_add(1, std::memory_order_relaxed);
  // Who wants what, copied out under the lock (never held while encoding or sending).
  // Reused every tick (capacity kept): only the tick thread touches it.
  std::vector<Target>& targets = targets_;
  targets.clear();
  {
    std::lock_guard lock(subscribers_mu_);
    std::erase_if(subscribers_, [](const Subscriber& s) { return s.connection.expired(); });
    for (auto& s : subscribers_)
      if (auto c = s.connection.lock()) {
        targets.push_back({std::move(c), s.lod, s.variant, s.needs_keyframe, s.meshopt});
        s.needs_keyframe = false;
      }
  }
  // 1. Sample (recorded as rendered, so replaying the recording gives the same meshes).
  const SourceSample sample = live_ ? live_->Take() : replay_->Take(now_s, now_us);
  // The bind pose of a stream offered anew (Reassign; capture time 0) is no publisher's sample.
  if (sample.fresh && sample.capture_us != 0) {
    std::lock_guard lock(recorder_mu_);
    if (recorder_) {
      record_scratch_ = *sample.sample;
      record_scratch_.t_s = static_cast<double>(sample.capture_us) * 1e-6;
      const Status st = recorder_->Append(record_scratch_);
      if (!st.ok()) {
        spdlog::error("stream {}: recording stopped: {}", name(), st.ToString());
        recorder_.reset();
        recording_.store(false);
      }
    }
  }
  // Root frames: the mesh is deformed and encoded without the sample's root motion, in the
  // root's frame (the box about the rig's root holds it wherever the hand is), and each FRAME
  // carries the root (frame_codec.h). Exact: skinning, wrinkles and stretch do not depend on a
  // rigid motion of the whole rig.
  const bool root_frames = settings_.codec.root_frames;
  FrameRoot root;
  const JointSample* pose = sample.sample;
  if (root_frames) {
    local_scratch_ = *sample.sample;
    root.position_m = local_scratch_.root_position_m;
    root.rotation = local_scratch_.root_rotation;
    local_scratch_.root_position_m = glm::vec3(0.0f);
    local_scratch_.root_rotation = glm::quat(1.0f, 0.0f, 0.0f, 0.0f);
    pose = &local_scratch_;
  }
  TickFrame tick;
  tick.sample = &sample;
  tick.root = root_frames ? &root : nullptr;
  tick.sequence = ++sequence_;
  tick.stream_id = id();
  for (std::size_t l = 0; l < lods_.size(); ++l) {
    Lod& lod = lods_[l];
    std::array<bool, kMaxVariants> watched{}, any_keyframe{}, encode{};
    for (const auto& t : targets)
      if (t.lod == static_cast<int>(l)) {
        watched[t.variant] = true;
        any_keyframe[t.variant] = any_keyframe[t.variant] || t.needs_keyframe;
      }
    bool any_encode = false;
    for (std::size_t v = 0; v < lod.variants.size(); ++v) {
      Variant& variant = lod.variants[v];
      if (!watched[v]) {
        // Nobody watches this (level, variant): it costs nothing, and its next viewer starts it
        // with a fresh keyframe (not one from before it was left).
        variant.ticks_since_keyframe = 0;
        variant.last_keyframe = nullptr;
        variant.last_update = nullptr;
        variant.last_meshopt = nullptr;
        variant.last_meshopt_fallback = nullptr;
        continue;
      }
      // A held pose with nobody new to serve: nothing to send, but the last update once more (a
      // connection that has it ignores it).
      if (!sample.fresh && !any_keyframe[v] && variant.ticks_since_keyframe > 0) {
        for (const auto& t : targets) {
          if (t.lod != static_cast<int>(l) || t.variant != v) continue;
          if (t.meshopt && variant.last_meshopt) {
            OutboundFrame f{tick.stream_id, false, variant.last_meshopt,
                            variant.last_update_sequence};
            f.chained_reference = variant.last_meshopt_reference;
            f.fallback = variant.last_meshopt_fallback;
            t.connection->SendFrame(std::move(f));
          } else if (!t.meshopt && variant.last_update) {
            t.connection->SendFrame(
                {tick.stream_id, false, variant.last_update, variant.last_update_sequence});
          }
        }
        variant.last_update = nullptr;
        variant.last_meshopt = nullptr;
        variant.last_meshopt_fallback = nullptr;
        continue;
      }
      encode[v] = true;
      any_encode = true;
    }
    if (!any_encode) continue;
    const auto t0 = std::chrono::steady_clock::now();
    // 2. Pose → skin → subdivide → wrinkles → normals, once for the level: the wrinkle stage only
    // when the wrinkled variant is watched, the plain surface kept before it when that one is.
    const bool has_plain = lod.variants.size() > 1;
    DeformOutputs outputs;
    outputs.wrinkled = encode[0];
    outputs.plain = has_plain && encode[1];
    const Status st = RunDeform(*lod.plan, *pose, lod.frame, outputs);
    if (!st.ok()) {
      spdlog::error("stream {}: {}", name(), st.ToString());
      continue;
    }
    counters_.pipeline_us_total.fetch_add(ElapsedUs(t0), std::memory_order_relaxed);
    if (encode[0])
      EncodeAndSend(tick, l, 0, lod.frame.out_positions_m, lod.frame.out_normals, any_keyframe[0]);
    if (has_plain && encode[1])
      EncodeAndSend(tick, l, 1, lod.frame.plain_positions_m, lod.frame.plain_normals,
                    any_keyframe[1]);
  }
  targets.clear();  // release the connections until the next tick
}

}  // namespace handcast
