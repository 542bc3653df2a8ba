// The samples a client publishes from a file: a handcast log (JSON Lines, see
// server/source/sample_log.h) or a LeapJS Playback recording (.json.lz, converted to joint
// angles for the rig), as canonical sample JSON texts with their times. Used by the load
// tester's publishers.
#pragma once

#include <string>
#include <vector>

#include "core/status.h"

namespace handcast {

struct TimedSampleText {
  double t_s = 0.0;
  std::string json;
};

// `rig_spec` as LoadRig takes it (configs/rigs/*.json, a .glb, builtin:finger). A path ending in
// ".lz" is read as a Leap recording, anything else as a handcast log. Fails for an unreadable
// file or rig, or a file with no samples.
StatusOr<std::vector<TimedSampleText>> LoadPublishSamples(const std::string& path,
                                                          const std::string& rig_spec);

}  // namespace handcast
