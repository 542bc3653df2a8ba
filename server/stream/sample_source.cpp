#include "stream/sample_source.h"

namespace handcast {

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

Status ReplaySource::Control(int action, double value, double now_s) {
  std::lock_guard lock(mu_);
  changed_ = true;
  switch (action) {
    case 1: cursor_.Play(now_s); return Status::Ok();
    case 2: cursor_.Pause(now_s); return Status::Ok();
    case 3: return cursor_.Seek(now_s, value);
    case 4: return cursor_.SetSpeed(now_s, value);
    case 5: cursor_.SetLoop(now_s, value != 0.0); return Status::Ok();
    default: return InvalidArgument("playback: unknown action " + std::to_string(action));
  }
}

ReplayState ReplaySource::State(double now_s) const {
  std::lock_guard lock(mu_);
  return cursor_.State(now_s);
}

}  // namespace handcast
