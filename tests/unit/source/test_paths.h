// Where the source tests find real recordings and rigs.
#pragma once

#include <string>

namespace handcast::test {

// The project's default demo recording (npm leapjs-plugins@0.1.12, installed by scripts/setup.sh).
inline std::string FingerTapPath() {
  return std::string(HANDCAST_SOURCE_DIR) +
         "/node_modules/leapjs-plugins/main/transform/finger-tap-54fps.json.lz";
}
// ../shared/data/leap-recordings/<name>: only on a developer's machine; tests skip without it.
inline std::string SharedRecording(const std::string& name) {
  return std::string(HANDCAST_SHARED_DATA_DIR) + "/leap-recordings/" + name;
}
inline std::string RigPath(const std::string& name) {
  return std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/" + name;
}

}  // namespace handcast::test
