// The flex-cycle source (server/app/server_config.cpp) curls the index finger by its WebXR roles:
// a rig with its own joint names gets its stream, and a rig with no joint playing the index
// finger's phalanges is refused at start, naming the rig and the roles, instead of a stream that
// silently moves nothing.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include "app/server_config.h"
#include "support/assets.h"
#include "support/gltf_rewrite.h"

namespace handcast {
namespace {

std::string WriteTemp(const std::string& name, const std::string& bytes) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("handcast-app-test-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / name).string();
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

ServerConfig FlexCycleOn(const std::string& rig) {
  ServerConfig config;
  StreamConfig sc;
  sc.settings.name = "finger";
  sc.settings.rig = rig;
  sc.settings.lod_levels = {0};
  sc.source_type = "flex-cycle";
  sc.flex_cycle_s = 1.0;
  config.streams.push_back(sc);
  return config;
}

TEST(FlexCycle, ARigWithoutIndexFingerRolesIsRefusedNamingTheRigAndRoles) {
  tinygltf::Model model;
  HANDCAST_REQUIRE_ASSET(test::LoadGltfModel(test::kWebXrRightGlb, &model),
                         test::kWebXrRightGlb << " (run scripts/setup.sh)");
  test::ChainWebXrJoints(model);
  // A four-fingered hand: the index finger's joints removed (their weights go to the wrist).
  test::RemoveJoints(model, {"index-finger-tip", "index-finger-phalanx-distal",
                             "index-finger-phalanx-intermediate", "index-finger-phalanx-proximal",
                             "index-finger-metacarpal"});
  ASSERT_FALSE(::testing::Test::HasFatalFailure());
  const std::string path =
      WriteTemp("four-fingers.glb",
                test::Rewritten(model, 1.0, glm::dvec3(0.0), glm::dquat(1, 0, 0, 0), 1.0));
  auto streams = CreateStreams(FlexCycleOn(path));
  std::filesystem::remove(path);
  ASSERT_FALSE(streams.ok());
  const std::string& m = streams.status().message();
  EXPECT_NE(m.find("stream 'finger'"), std::string::npos) << m;
  EXPECT_NE(m.find("flex-cycle curls the index finger"), std::string::npos) << m;
  EXPECT_NE(m.find("index-finger-phalanx-proximal"), std::string::npos) << m;
  EXPECT_NE(m.find("handcast-rig inspect"), std::string::npos) << m;
}

TEST(FlexCycle, ARenamedRigGetsItsStream) {
  tinygltf::Model model;
  HANDCAST_REQUIRE_ASSET(test::LoadGltfModel(test::kWebXrRightGlb, &model),
                         test::kWebXrRightGlb << " (run scripts/setup.sh)");
  test::ChainWebXrJoints(model);
  const std::string path = WriteTemp(
      "rigify.glb", test::Rewritten(model, 1.0, glm::dvec3(0.0), glm::dquat(1, 0, 0, 0), 1.0,
                                    {{"wrist", "hand.R"},
                                     {"index-finger-phalanx-proximal", "f_index.01.R"},
                                     {"index-finger-phalanx-intermediate", "f_index.02.R"},
                                     {"index-finger-phalanx-distal", "f_index.03.R"},
                                     {"index-finger-tip", "f_index.tip.R"}}));
  auto streams = CreateStreams(FlexCycleOn(path));
  std::filesystem::remove(path);
  ASSERT_TRUE(streams.ok()) << streams.status().ToString();
  ASSERT_EQ(streams->size(), 1u);
  // The cycle curls the rig's own joints: f_index.02.R (index-finger-phalanx-intermediate) up to
  // 90 degrees at mid-cycle.
  const Stream& stream = *streams->front();
  const int j = stream.rig().skeleton.Find("f_index.02.R");
  ASSERT_GE(j, 0);
  const auto& samples = stream.settings().replay_samples;
  ASSERT_TRUE(samples && !samples->empty());
  float most = 0.0f;
  for (const JointSample& s : *samples)
    most = std::max(most, glm::degrees(s.angles_rad[static_cast<std::size_t>(j)].x));
  EXPECT_NEAR(most, 90.0f, 1e-3f);
}

}  // namespace
}  // namespace handcast
