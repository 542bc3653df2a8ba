// A stream's "mirror" (server/app/server_config.h): a left hand for a right rig. Taken by leap
// and live sources only (refused for the others, naming the field); a Leap replay converts the
// other side's hand mirrored, and without "mirror" a recording of the other hand only is refused
// as before ("no right hand ...").
#include <gtest/gtest.h>

#include <string>

#include "app/server_config.h"
#include "support/assets.h"
#include "unit/source/test_paths.h"

namespace handcast {
namespace {

std::string Config(const std::string& source, const std::string& extra) {
  return R"({"format": "handcast-server", "version": 1, "streams": [{"name": "hand", "rig": ")" +
         test::RigPath("webxr-right.json") + R"(", "lods": [0], "source": )" + source + extra +
         "}]}";
}

TEST(MirrorConfig, IsReadForLeapAndLiveSourcesAndRefusedForOthers) {
  auto live = ParseServerConfig(Config(R"({"type": "live"})", R"(, "mirror": true)"), "c.json");
  ASSERT_TRUE(live.ok()) << live.status().ToString();
  EXPECT_TRUE(live->streams[0].settings.pose_checks.mirror);
  EXPECT_TRUE(live->streams[0].settings.leap.mirror);
  auto plain = ParseServerConfig(Config(R"({"type": "live"})", ""), "c.json");
  ASSERT_TRUE(plain.ok());
  EXPECT_FALSE(plain->streams[0].settings.pose_checks.mirror);
  EXPECT_FALSE(plain->streams[0].settings.leap.mirror);
  auto cycle =
      ParseServerConfig(Config(R"({"type": "flex-cycle"})", R"(, "mirror": true)"), "c.json");
  ASSERT_FALSE(cycle.ok());
  EXPECT_NE(cycle.status().message().find("c.json: streams[0].mirror: expected false"),
            std::string::npos)
      << cycle.status().message();
  auto typed = ParseServerConfig(Config(R"({"type": "live"})", R"(, "mirror": 1)"), "c.json");
  ASSERT_FALSE(typed.ok());
  EXPECT_NE(typed.status().message().find("streams[0].mirror"), std::string::npos);
}

TEST(MirrorConfig, ALeapReplayTakesTheOtherHandMirrored) {
  HANDCAST_REQUIRE_ASSET(test::FingerTapPath(), "finger-tap not installed (scripts/setup.sh)");
  const std::string source = R"({"type": "leap", "path": ")" + test::FingerTapPath() + R"("})";
  auto config = ParseServerConfig(Config(source, R"(, "mirror": true)"), "c.json");
  ASSERT_TRUE(config.ok()) << config.status().ToString();
  // finger-tap has a right hand only: mirrored onto the right rig, the left hand is looked for.
  auto streams = CreateStreams(*config);
  ASSERT_FALSE(streams.ok());
  EXPECT_NE(streams.status().message().find("no left hand in any of the 89 frames"),
            std::string::npos)
      << streams.status().message();
}

}  // namespace
}  // namespace handcast
