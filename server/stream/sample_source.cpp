#include "stream/sample_source.h"

#include <algorithm>
#include <cmath>
#include <glm/geometric.hpp>

#include "core/json.h"
#include "source/leap_recording.h"

namespace handcast {
namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

bool Finite(const std::array<float, 3>& v) {
  return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

// Clamps (counted) or refuses an angle outside the joint's limits.
Status Limit(float& rad, float lo_deg, float hi_deg, const SampleParseOptions& options,
             int* clamped, const std::string& field) {
  const double deg = rad / kDegToRad;
  if (deg >= lo_deg && deg <= hi_deg) return Status::Ok();
  if (!options.clamp_to_limits)
    return InvalidArgument(field + ": " + std::to_string(deg) +
                           " degrees is outside the rig's limits [" + std::to_string(lo_deg) +
                           ", " + std::to_string(hi_deg) + "]");
  rad = static_cast<float>(
      std::clamp(deg, static_cast<double>(lo_deg), static_cast<double>(hi_deg)) * kDegToRad);
  ++*clamped;
  return Status::Ok();
}

}  // namespace

LiveSource::LiveSource(int joint_count)
    : pending_(JointSample::Bind(joint_count)), current_(JointSample::Bind(joint_count)) {}

void LiveSource::Publish(JointSample sample, std::uint64_t capture_us, std::uint64_t receipt_us) {
  std::lock_guard lock(mu_);
  if (has_pending_) ++coalesced_;
  pending_ = std::move(sample);
  pending_capture_us_ = capture_us;
  pending_receipt_us_ = receipt_us;
  has_pending_ = true;
  ++received_;
}

SourceSample LiveSource::Take() {
  std::lock_guard lock(mu_);
  SourceSample s;
  if (has_pending_) {
    std::swap(current_, pending_);
    capture_us_ = pending_capture_us_;
    receipt_us_ = pending_receipt_us_;
    has_pending_ = false;
    s.fresh = true;
  }
  s.sample = &current_;
  s.capture_us = capture_us_;
  s.receipt_us = receipt_us_;
  return s;
}

std::uint64_t LiveSource::coalesced() const {
  std::lock_guard lock(mu_);
  return coalesced_;
}

void LiveSource::Reset() {
  std::lock_guard lock(mu_);
  pending_ = JointSample::Bind(static_cast<int>(current_.angles_rad.size()));
  pending_capture_us_ = pending_receipt_us_ = 0;
  has_pending_ = true;
  received_ = 0;
}

std::uint64_t LiveSource::received() const {
  std::lock_guard lock(mu_);
  return received_;
}

ReplaySource::ReplaySource(ReplayCursor cursor, std::string origin)
    : cursor_(std::move(cursor)), origin_(std::move(origin)) {}

SourceSample ReplaySource::Take(double now_s, std::uint64_t now_us) {
  std::lock_guard lock(mu_);
  cursor_.Tick(now_s, &current_);
  SourceSample s;
  s.sample = &current_;
  s.capture_us = now_us;  // a replayed sample is "captured" when the replay produces it
  s.receipt_us = now_us;
  s.fresh = cursor_.State(now_s).playing || changed_;
  changed_ = false;
  return s;
}

Status ReplaySource::Control(protocol::PlaybackAction action, double value, double now_s) {
  std::lock_guard lock(mu_);
  changed_ = true;
  switch (action) {
    case protocol::PlaybackAction::kPlay:
      cursor_.Play(now_s);
      return Status::Ok();
    case protocol::PlaybackAction::kPause:
      cursor_.Pause(now_s);
      return Status::Ok();
    case protocol::PlaybackAction::kSeek:
      return cursor_.Seek(now_s, value);
    case protocol::PlaybackAction::kSpeed:
      return cursor_.SetSpeed(now_s, value);
    case protocol::PlaybackAction::kLoop:
      cursor_.SetLoop(now_s, value != 0.0);
      return Status::Ok();
    default:
      return InvalidArgument("playback: unknown action " +
                             std::to_string(static_cast<int>(action)));
  }
}

ReplayState ReplaySource::State(double now_s) const {
  std::lock_guard lock(mu_);
  return cursor_.State(now_s);
}

namespace {

// clamp_to_limits off: a joint-pose or Leap sample whose conversion clamped an angle is refused,
// as an angle sample outside the limits is (the converters clamp and count; this tells it).
Status RefuseClamped(const SampleParseOptions& options, int clamped, const char* format,
                     const Rig& rig) {
  if (options.clamp_to_limits || clamped == 0) return Status::Ok();
  return InvalidArgument(std::string(format) + ": the pose needs " + std::to_string(clamped) +
                         " joint angles outside the rig's limits (rig '" + rig.name +
                         "'; clamp_to_limits is false)");
}

}  // namespace

SampleDecoder::SampleDecoder(const Rig& rig, SampleParseOptions options,
                             const JointPoseChecks& pose_checks,
                             const LeapConversionOptions& leap_options)
    : rig_(&rig), options_(options) {
  auto leap = LeapToAngles::Create(rig, leap_options);
  if (leap.ok())
    leap_.emplace(std::move(leap).value());
  else
    no_leap_ = leap.status().message();
  auto poses = JointPoseConverter::Create(rig, pose_checks);
  if (poses.ok())
    poses_.emplace(std::move(poses).value());
  else
    no_poses_ = poses.status().message();
}

std::uint32_t SampleDecoder::capabilities() const {
  return protocol::kCapSamplesJson | protocol::kCapSamplesAngles |
         (poses_ ? protocol::kCapSamplesJointPoses : 0u) | (leap_ ? protocol::kCapSamplesLeap : 0u);
}

StatusOr<DecodeResult> SampleDecoder::Decode(const protocol::SampleBody& body,
                                             JointSample* out) const {
  const Rig& rig = *rig_;
  DecodeResult result;
  const std::size_t n = static_cast<std::size_t>(rig.skeleton.joint_count());
  if (const auto* j = std::get_if<protocol::SampleJson>(&body)) {
    SampleParseReport report;
    HANDCAST_ASSIGN_OR_RETURN(*out, ParseJointSample(j->text, rig, options_, &report));
    result.clamped = report.clamped;
  } else if (const auto* a = std::get_if<protocol::SampleAngles>(&body)) {
    *out = JointSample::Bind(static_cast<int>(n));
    std::vector<int> seen(n, -1);
    for (std::size_t i = 0; i < a->joints.size(); ++i) {
      const protocol::JointAngles& ja = a->joints[i];
      const std::string field = "joints[" + std::to_string(i) + "]";
      if (ja.index >= n)
        return InvalidArgument(field + ".index: " + std::to_string(ja.index) + ", the rig has " +
                               std::to_string(n) + " joints");
      if (seen[ja.index] >= 0)
        return InvalidArgument(field + ".index: " + std::to_string(ja.index) + " (" +
                               rig.skeleton.names[ja.index] + ") appears twice");
      seen[ja.index] = static_cast<int>(i);
      if (!Finite(ja.angles_rad))
        return InvalidArgument(field + ".angles_rad: expected finite numbers");
      const JointLimitsDeg lim =
          ja.index < rig.limits.size() ? rig.limits[ja.index] : JointLimitsDeg{};
      for (int k = 0; k < 3; ++k) {
        float v = ja.angles_rad[static_cast<std::size_t>(k)];
        HANDCAST_RETURN_IF_ERROR(Limit(v, lim.min[k], lim.max[k], options_, &result.clamped,
                                       field + ".angles_rad[" + std::to_string(k) + "] (" +
                                           rig.skeleton.names[ja.index] + ")"));
        out->angles_rad[ja.index][k] = v;
      }
    }
    if (a->root) {
      if (!Finite(a->root->position_m))
        return InvalidArgument("root.position_m: expected finite numbers");
      const auto& q = a->root->rotation;
      const glm::quat r(q[3], q[0], q[1], q[2]);
      const float norm = glm::length(r);
      // As in the json format: any non-zero quaternion, normalised.
      if (!std::isfinite(norm) || norm < 1e-6f)
        return InvalidArgument("root.rotation: expected a non-zero quaternion");
      out->root_position_m = {a->root->position_m[0], a->root->position_m[1],
                              a->root->position_m[2]};
      out->root_rotation = r / norm;
    }
  } else if (const auto* p = std::get_if<protocol::SampleJointPoses>(&body)) {
    if (!poses_)
      return InvalidArgument("joint_poses: stream rig '" + rig.name +
                             "' cannot take them: " + no_poses_);
    std::vector<JointPoseInput> joints;
    joints.reserve(p->joints.size());
    for (const auto& jp : p->joints)
      joints.push_back(
          {jp.index,
           {jp.position_m[0], jp.position_m[1], jp.position_m[2]},
           glm::quat(jp.orientation[3], jp.orientation[0], jp.orientation[1], jp.orientation[2])});
    HANDCAST_RETURN_IF_ERROR(poses_->Convert(joints, out, &result.clamped));
    HANDCAST_RETURN_IF_ERROR(RefuseClamped(options_, result.clamped, "joint_poses", rig));
  } else if (const auto* l = std::get_if<protocol::SampleLeap>(&body)) {
    if (!leap_)
      return InvalidArgument("leap: stream rig '" + rig.name +
                             "' cannot take Leap frames: " + no_leap_);
    HANDCAST_ASSIGN_OR_RETURN(nlohmann::json doc, ParseJson(l->text, "leap"));
    HANDCAST_ASSIGN_OR_RETURN(LeapFrame frame, ParseLeapFrameJson(doc, "leap"));
    const LeapHand* hand = frame.FindHand(leap_->hand_type());
    if (!hand) return result;  // no hand of the rig's side in this frame: the stream holds its pose
    HANDCAST_RETURN_IF_ERROR(leap_->ConvertInto(*hand, 0.0, out, &result.clamped));
    HANDCAST_RETURN_IF_ERROR(RefuseClamped(options_, result.clamped, "leap", rig));
  } else {
    return InvalidArgument("unknown sample format");
  }
  result.has_sample = true;
  return result;
}

}  // namespace handcast
