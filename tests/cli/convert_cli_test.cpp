// handcast-convert, run as a user runs it: a LeapJS recording to a handcast log, and replaying
// the log gives the same samples as replaying the recording directly (formats 0.1, 1 and 2 where
// the shared recordings are on this machine; the npm finger-tap, format 2, always).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>

#include "rig/rig_config.h"
#include "source/leap_to_angles.h"
#include "source/replay.h"
#include "source/sample_log.h"
#include "support/assets.h"
#include "support/shell.h"
#include "unit/source/test_paths.h"

namespace handcast {
namespace {

using Result = testing::ShellResult;
using testing::Shell;

std::string Temp(const std::string& name) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("handcast-convert-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

// Converts `recording` and checks the log against the direct conversion, sample by sample and
// through the replay cursor at many times.
void CheckSameReplay(const std::string& recording, const std::string& rig_file,
                     const std::string& expect_format) {
  auto rig = LoadRig(test::RigPath(rig_file));
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  const std::string out =
      Temp(std::filesystem::path(recording).stem().string() + "-" + rig_file + ".jsonl");
  std::filesystem::remove(out);
  auto r = Shell(std::string(HANDCAST_CONVERT_BIN) + " --leap " + recording + " --rig " +
                 test::RigPath(rig_file) + " -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("format " + expect_format), std::string::npos) << r.output;
  auto log = ReadSampleLog(out, rig->rig);
  ASSERT_TRUE(log.ok()) << log.status().ToString();
  EXPECT_FALSE(log->truncated);
  EXPECT_EQ(log->clamped, 0);  // the converter's angles are inside the limits already
  EXPECT_EQ(log->header.rig, rig->rig.name);
  auto direct = ConvertLeapRecording(recording, rig->rig);
  ASSERT_TRUE(direct.ok());
  ASSERT_EQ(log->samples.size(), direct->size());
  double worst = 0.0;
  for (std::size_t i = 0; i < direct->size(); ++i) {
    const JointSample &a = log->samples[i], &b = (*direct)[i];
    EXPECT_NEAR(a.t_s, b.t_s, 1e-9);
    for (std::size_t j = 0; j < a.angles_rad.size(); ++j)
      for (int k = 0; k < 3; ++k)
        worst = std::max(worst,
                         static_cast<double>(std::fabs(a.angles_rad[j][k] - b.angles_rad[j][k])));
    EXPECT_EQ(a.root_position_m, b.root_position_m) << i;
    // The reader normalises the quaternion again: an ulp or so.
    for (int k = 0; k < 4; ++k) EXPECT_NEAR(a.root_rotation[k], b.root_rotation[k], 1e-6) << i;
  }
  EXPECT_LT(worst, 1e-6) << "radians";  // degrees in the text, radians again: at most a float ulp
  auto ca = ReplayCursor::Create(log->samples), cb = ReplayCursor::Create(*direct);
  ASSERT_TRUE(ca.ok() && cb.ok());
  EXPECT_DOUBLE_EQ(ca->start_s(), cb->start_s());
  EXPECT_DOUBLE_EQ(ca->end_s(), cb->end_s());
  JointSample sa, sb;
  for (int i = 0; i <= 500; ++i) {
    const double t = ca->start_s() + (ca->end_s() - ca->start_s()) * i / 500.0;
    ca->SampleAt(t, &sa);
    cb->SampleAt(t, &sb);
    for (std::size_t j = 0; j < sa.angles_rad.size(); ++j)
      for (int k = 0; k < 3; ++k) ASSERT_NEAR(sa.angles_rad[j][k], sb.angles_rad[j][k], 1e-6) << t;
    for (int k = 0; k < 3; ++k)
      ASSERT_NEAR(sa.root_position_m[k], sb.root_position_m[k], 1e-7) << t;
  }
  // An existing log is never clobbered without --overwrite.
  auto again = Shell(std::string(HANDCAST_CONVERT_BIN) + " --leap " + recording + " --rig " +
                     test::RigPath(rig_file) + " -o " + out);
  EXPECT_EQ(again.exit_code, 1);
  auto forced = Shell(std::string(HANDCAST_CONVERT_BIN) + " --leap " + recording + " --rig " +
                      test::RigPath(rig_file) + " -o " + out + " --overwrite");
  EXPECT_EQ(forced.exit_code, 0) << forced.output;
}

TEST(ConvertCli, FingerTapLogReplaysLikeTheRecording) {
  HANDCAST_REQUIRE_ASSET(test::FingerTapPath(), "run scripts/setup.sh");
  CheckSameReplay(test::FingerTapPath(), "webxr-right.json", "2");
}

TEST(ConvertCli, SharedRecordingsOfEveryFormat) {
  // grab: format 0.1 (bare frames), HandSplay: 1, pinch: 2 (packed), three-claps: two hands.
  const std::vector<std::pair<std::string, std::string>> files = {{"grab.json.lz", ""},
                                                                  {"HandSplay-110fps.json.lz", ""},
                                                                  {"pinch-57fps.json.lz", "2"},
                                                                  {"three-claps.json.lz", ""}};
  int ran = 0;
  for (const auto& [file, format] : files) {
    const std::string path = test::SharedRecording(file);
    if (!std::filesystem::exists(path)) continue;
    auto rec = LoadLeapRecording(path);
    ASSERT_TRUE(rec.ok()) << rec.status().ToString();
    SCOPED_TRACE(file + " (format " + rec->format_version + ")");
    const bool left = rec->frames.front().FindHand(LeapHandType::kLeft) != nullptr;
    CheckSameReplay(path, left ? "webxr-left.json" : "webxr-right.json", rec->format_version);
    ++ran;
  }
  HANDCAST_OPTIONAL_SHARED_DATA(ran > 0, "no shared recordings on this machine");
}

// --hand picks the other side than the rig's: refused naming both hands, unless --mirror.
TEST(ConvertCli, TheOtherHandNeedsMirror) {
  HANDCAST_REQUIRE_ASSET(test::FingerTapPath(), "run scripts/setup.sh");
  const std::string base = std::string(HANDCAST_CONVERT_BIN) + " --leap " + test::FingerTapPath() +
                           " --rig " + test::RigPath("webxr-right.json") + " --overwrite -o " +
                           Temp("mirror.jsonl");
  auto refused = Shell(base + " --hand left");
  EXPECT_EQ(refused.exit_code, 1);
  EXPECT_NE(refused.output.find("is a right hand and the left Leap hand was chosen"),
            std::string::npos)
      << refused.output;
  // finger-tap has only a right hand: mirrored, the left one is looked for and not found.
  auto mirrored = Shell(base + " --hand left --mirror");
  EXPECT_EQ(mirrored.exit_code, 1);
  EXPECT_NE(mirrored.output.find("no left hand in any of the 89 frames"), std::string::npos)
      << mirrored.output;
  auto own = Shell(base + " --hand right");
  EXPECT_EQ(own.exit_code, 0) << own.output;
}

TEST(ConvertCli, BadInputExitsWithOneLine) {
  const std::string bad = Temp("bad.json.lz");
  FILE* f = std::fopen(bad.c_str(), "w");
  std::fputs("{\"metadata\": {\"formatVersion\": 7}, \"frames\": []}", f);
  std::fclose(f);
  auto r = Shell(std::string(HANDCAST_CONVERT_BIN) + " --leap " + bad + " -o " + Temp("bad.jsonl"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("metadata.formatVersion 7"), std::string::npos) << r.output;
  auto missing = Shell(std::string(HANDCAST_CONVERT_BIN) + " --leap /nonexistent.json.lz -o " +
                       Temp("x.jsonl"));
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.output.find("/nonexistent.json.lz"), std::string::npos) << missing.output;
}

}  // namespace
}  // namespace handcast
