// A replay cursor: plays a list of timed samples (a handcast-log, a converted Leap recording) at
// its own timing, under control calls (play, pause, resume, speed, seek, loop).
//
// Time: the caller passes its clock (`now_s`, monotonic seconds, any origin) to every call; the
// cursor keeps an anchor (media position, clock time) that each control call moves, and the
// position at `now_s` is anchor + (now_s - anchor_clock) * speed while playing. All state lives in
// the cursor object (no statics, no clock of its own), so the same control calls at the same
// clock times give the same samples, bit for bit. A clock that goes backwards counts as no time.
//
// Media time is the samples' own t_s, from start_s (first sample) to end_s (last). Not looping,
// the position stops at end_s (state `ended`; Play then starts again from start_s). Looping, the
// period is (end_s - start_s) + the median sample interval, so the last sample is shown for one
// ordinary interval before the first comes back; no blending across the wrap.
//
// Interpolation (SampleAt): between the two samples around t, with a = (t - t_i) / (t_i+1 - t_i):
// root position lerp, root rotation slerp (shortest arc); joint angles (flex, abd, twist) lerp.
// Lerping the angles instead of slerping the per-joint rotations JointDelta(angles) is chosen
// because (1) between neighbouring samples of a recording (10-20 ms apart) the two agree to
// within 0.25 degrees (tests/unit/source/replay_test.cpp measures it on the real finger-tap
// recording; the worst is the thumb's IP joint), (2) the result is always inside the rig's limits
// (a box is convex), and (3) it needs no conversion of a rotation back to angles, which is
// ill-conditioned near 90 degrees of flexion (where abduction and twist axes line up) and would
// make the PIP joints of a fist jitter.
#pragma once

#include <memory>
#include <vector>

#include "core/status.h"
#include "pose/joint_sample.h"

namespace handcast {

inline constexpr double kReplayMinSpeed = 1.0 / 16.0;
inline constexpr double kReplayMaxSpeed = 16.0;

struct ReplayState {
  bool playing = false;
  bool loop = false;
  bool ended = false;  // not looping and at end_s
  double speed = 1.0;
  double position_s = 0.0;
  double start_s = 0.0;
  double end_s = 0.0;
};

class ReplayCursor {
 public:
  // `samples` must be non-empty, of one joint count, finite and sorted by t_s (not decreasing).
  // The cursor starts paused at start_s, speed 1, not looping.
  static StatusOr<ReplayCursor> Create(std::shared_ptr<const std::vector<JointSample>> samples);
  static StatusOr<ReplayCursor> Create(std::vector<JointSample> samples);

  void Play(double now_s);   // from the current position (from start_s after the end)
  void Pause(double now_s);  // holds the current position
  void Resume(double now_s) { Play(now_s); }
  // speed in [kReplayMinSpeed, kReplayMaxSpeed]; refused (InvalidArgument) otherwise.
  Status SetSpeed(double now_s, double speed);
  // Position in the samples' seconds, clamped to [start_s, end_s]; refused when not finite.
  Status Seek(double now_s, double position_s);
  void SetLoop(double now_s, bool loop);

  double Position(double now_s) const;
  ReplayState State(double now_s) const;

  // The interpolated sample at media time t (held at the ends); out->t_s = t. Reuses out's
  // storage: no allocation once out has the joint count.
  void SampleAt(double t_s, JointSample* out) const;
  // SampleAt(Position(now_s)).
  void Tick(double now_s, JointSample* out) const { SampleAt(Position(now_s), out); }

  double start_s() const { return start_s_; }
  double end_s() const { return end_s_; }
  double loop_period_s() const { return period_s_; }
  const std::vector<JointSample>& samples() const { return *samples_; }

 private:
  ReplayCursor() = default;
  void Anchor(double now_s);  // moves the anchor to now_s at the current position

  std::shared_ptr<const std::vector<JointSample>> samples_;
  double start_s_ = 0.0, end_s_ = 0.0, period_s_ = 0.0;
  bool playing_ = false;
  bool loop_ = false;
  double speed_ = 1.0;
  double anchor_position_s_ = 0.0;
  double anchor_clock_s_ = 0.0;
};

}  // namespace handcast
