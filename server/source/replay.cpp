#include "source/replay.h"

#include <algorithm>
#include <cmath>
#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>
#include <string>

namespace handcast {

StatusOr<ReplayCursor> ReplayCursor::Create(std::vector<JointSample> samples) {
  return Create(std::make_shared<const std::vector<JointSample>>(std::move(samples)));
}

StatusOr<ReplayCursor> ReplayCursor::Create(
    std::shared_ptr<const std::vector<JointSample>> samples) {
  if (!samples || samples->empty()) return InvalidArgument("replay: no samples");
  const std::size_t joints = samples->front().angles_rad.size();
  std::vector<double> intervals;
  intervals.reserve(samples->size());
  for (std::size_t i = 0; i < samples->size(); ++i) {
    const JointSample& s = (*samples)[i];
    if (!std::isfinite(s.t_s))
      return InvalidArgument("replay: sample " + std::to_string(i) + ": t is not finite");
    if (s.angles_rad.size() != joints)
      return InvalidArgument("replay: sample " + std::to_string(i) + " has " +
                             std::to_string(s.angles_rad.size()) + " joints, the first " +
                             std::to_string(joints));
    if (i > 0) {
      const double dt = s.t_s - (*samples)[i - 1].t_s;
      if (dt < 0.0)
        return InvalidArgument("replay: sample " + std::to_string(i) + ": t goes backwards");
      if (dt > 0.0) intervals.push_back(dt);
    }
  }
  ReplayCursor c;
  c.samples_ = std::move(samples);
  c.start_s_ = c.samples_->front().t_s;
  c.end_s_ = c.samples_->back().t_s;
  double gap = 0.0;
  if (!intervals.empty()) {
    std::nth_element(intervals.begin(),
                     intervals.begin() + static_cast<std::ptrdiff_t>(intervals.size() / 2),
                     intervals.end());
    gap = intervals[intervals.size() / 2];
  }
  c.period_s_ = c.end_s_ - c.start_s_ + gap;
  c.anchor_position_s_ = c.start_s_;
  return c;
}

double ReplayCursor::Position(double now_s) const {
  double p = anchor_position_s_;
  if (playing_) p += std::max(0.0, now_s - anchor_clock_s_) * speed_;
  if (loop_ && period_s_ > 0.0) {
    p = start_s_ + std::fmod(p - start_s_, period_s_);
  } else {
    p = std::min(p, end_s_);
  }
  return p;
}

ReplayState ReplayCursor::State(double now_s) const {
  ReplayState s;
  s.position_s = Position(now_s);
  s.loop = loop_;
  s.speed = speed_;
  s.start_s = start_s_;
  s.end_s = end_s_;
  s.ended = !(loop_ && period_s_ > 0.0) && s.position_s >= end_s_;
  s.playing = playing_ && !s.ended;
  return s;
}

void ReplayCursor::Anchor(double now_s) {
  anchor_position_s_ = Position(now_s);
  anchor_clock_s_ = now_s;
}

void ReplayCursor::Play(double now_s) {
  Anchor(now_s);
  if (!(loop_ && period_s_ > 0.0) && anchor_position_s_ >= end_s_) anchor_position_s_ = start_s_;
  playing_ = true;
}

void ReplayCursor::Pause(double now_s) {
  Anchor(now_s);
  playing_ = false;
}

Status ReplayCursor::SetSpeed(double now_s, double speed) {
  if (!std::isfinite(speed) || speed < kReplayMinSpeed || speed > kReplayMaxSpeed)
    return InvalidArgument("replay: speed " + std::to_string(speed) + " is outside [" +
                           std::to_string(kReplayMinSpeed) + ", " +
                           std::to_string(kReplayMaxSpeed) + "]");
  Anchor(now_s);
  speed_ = speed;
  return Status::Ok();
}

Status ReplayCursor::Seek(double now_s, double position_s) {
  if (!std::isfinite(position_s))
    return InvalidArgument("replay: seek position is not a finite number");
  anchor_position_s_ = std::clamp(position_s, start_s_, end_s_);
  anchor_clock_s_ = now_s;
  return Status::Ok();
}

void ReplayCursor::SetLoop(double now_s, bool loop) {
  Anchor(now_s);
  loop_ = loop;
}

void ReplayCursor::SampleAt(double t_s, JointSample* out) const {
  const std::vector<JointSample>& s = *samples_;
  // First sample after t; the one before it is the left neighbour.
  const auto after = std::upper_bound(s.begin(), s.end(), t_s,
                                      [](double t, const JointSample& x) { return t < x.t_s; });
  const JointSample* a;
  const JointSample* b = nullptr;
  double alpha = 0.0;
  if (after == s.begin()) {
    a = &s.front();
  } else if (after == s.end()) {
    a = &s.back();
  } else {
    a = &*(after - 1);
    b = &*after;
    alpha = (t_s - a->t_s) / (b->t_s - a->t_s);  // b->t_s > t_s >= a->t_s
  }
  out->angles_rad.resize(a->angles_rad.size());
  out->t_s = t_s;
  if (!b) {
    std::copy(a->angles_rad.begin(), a->angles_rad.end(), out->angles_rad.begin());
    out->root_position_m = a->root_position_m;
    out->root_rotation = a->root_rotation;
    return;
  }
  const float w = static_cast<float>(alpha);
  for (std::size_t j = 0; j < a->angles_rad.size(); ++j)
    out->angles_rad[j] = a->angles_rad[j] + (b->angles_rad[j] - a->angles_rad[j]) * w;
  out->root_position_m = a->root_position_m + (b->root_position_m - a->root_position_m) * w;
  glm::quat qb = b->root_rotation;
  if (glm::dot(a->root_rotation, qb) < 0.0f) qb = -qb;  // shortest arc
  out->root_rotation = glm::normalize(glm::slerp(a->root_rotation, qb, w));
}

}  // namespace handcast
