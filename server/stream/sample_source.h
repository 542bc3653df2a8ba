// Where a stream's samples come from: a live publisher (the newest sample wins) or a replayed
// recording (its own timing, under playback control). Both are read by the stream's tick and
// written by network threads, so each guards its state with its own small lock; no lock is ever
// held while encoding or writing to a socket.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "pose/joint_poses.h"
#include "pose/joint_sample.h"
#include "protocol/cpp/message.h"
#include "source/leap_to_angles.h"
#include "source/replay.h"

namespace handcast {

struct SourceSample {
  const JointSample* sample = nullptr;  // valid until the next Take()
  std::uint64_t capture_us = 0;         // when the sample was taken (publisher's or replay's)
  std::uint64_t receipt_us = 0;         // when the server got it
  bool fresh = false;                   // changed since the last Take()
};

// A live stream's publisher slot: newest wins, samples that arrive faster than the tick are
// coalesced (counted); with no new sample the stream holds the last pose.
class LiveSource {
 public:
  explicit LiveSource(int joint_count);
  void Publish(JointSample sample, std::uint64_t capture_us, std::uint64_t receipt_us);
  SourceSample Take();
  std::uint64_t coalesced() const;
  std::uint64_t received() const;
  // Back to the bind pose (shown by the next Take) and no sample received.
  void Reset();

 private:
  mutable std::mutex mu_;
  JointSample pending_, current_;
  std::uint64_t pending_capture_us_ = 0, pending_receipt_us_ = 0, capture_us_ = 0, receipt_us_ = 0;
  bool has_pending_ = false;
  std::uint64_t coalesced_ = 0, received_ = 0;
};

// A replay: a cursor over recorded samples, interpolated at the tick's time.
class ReplaySource {
 public:
  ReplaySource(ReplayCursor cursor, std::string origin);
  SourceSample Take(double now_s, std::uint64_t now_us);
  // Playback control; returns the state after it.
  Status Control(protocol::PlaybackAction action, double value, double now_s);
  ReplayState State(double now_s) const;
  const std::string& origin() const { return origin_; }

 private:
  mutable std::mutex mu_;
  ReplayCursor cursor_;
  JointSample current_;
  std::string origin_;
  bool changed_ = true;  // a control call moved the position: the next tick shows it
};

// A PUBLISH_SAMPLE body to the stream rig's canonical sample (PROTOCOL.md §5, PUBLISH_SAMPLE):
//   json         the canonical JSON (joint names, degrees), pose/joint_sample.h
//   angles       joint indices of the rig, radians
//   joint_poses  WebXR joint poses (pose/joint_poses.h), for a rig mapped onto the WebXR joints
//                (finger metacarpals optional)
//   leap         one Leap v6 frame, the hand of the rig's side (or the other one, mirrored:
//                LeapConversionOptions::mirror) converted by LeapToAngles
//                (source/leap_to_angles.h), for a rig mapped onto the WebXR joints (finger
//                metacarpals optional)
// Angles outside the rig's limits are clamped and counted (or refused with clamp_to_limits off).
// Prepared once per stream; Decode only reads it (any thread).
struct DecodeResult {
  bool has_sample = false;  // false: a Leap frame without the rig's hand (nothing to show)
  int clamped = 0;
};

class SampleDecoder {
 public:
  explicit SampleDecoder(const Rig& rig, SampleParseOptions options = {},
                         const JointPoseChecks& pose_checks = {},
                         const LeapConversionOptions& leap = {});
  // Errors are the text of a bad_sample ERROR, naming the field.
  StatusOr<DecodeResult> Decode(const protocol::SampleBody& body, JointSample* out) const;
  std::uint32_t capabilities() const;  // the samples_* bits this rig takes

 private:
  const Rig* rig_;
  SampleParseOptions options_;
  std::optional<LeapToAngles> leap_;
  std::string no_leap_;  // why not, when !leap_
  std::optional<JointPoseConverter> poses_;
  std::string no_poses_;
};

}  // namespace handcast
