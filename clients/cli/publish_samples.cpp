#include "publish_samples.h"

#include "pose/joint_sample.h"
#include "rig/rig_config.h"
#include "source/leap_to_angles.h"
#include "source/sample_log.h"

namespace handcast {

StatusOr<std::vector<TimedSampleText>> LoadPublishSamples(const std::string& path,
                                                          const std::string& rig_spec) {
  HANDCAST_ASSIGN_OR_RETURN(auto rig, LoadRig(rig_spec));
  std::vector<JointSample> samples;
  const bool leap = path.size() > 3 && path.compare(path.size() - 3, 3, ".lz") == 0;
  if (leap) {
    HANDCAST_ASSIGN_OR_RETURN(samples, ConvertLeapRecording(path, rig.rig));
  } else {
    HANDCAST_ASSIGN_OR_RETURN(auto log, ReadSampleLog(path, rig.rig));
    samples = std::move(log.samples);
  }
  if (samples.empty()) return InvalidArgument(path + ": no samples to publish");
  std::vector<TimedSampleText> out;
  out.reserve(samples.size());
  for (const auto& s : samples)
    out.push_back({s.t_s, JointSampleToJson(s, rig.rig.skeleton).dump()});
  return out;
}

}  // namespace handcast
