#include "source/sample_log.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "core/file_io.h"
#include "rig/builtin_finger.h"
#include "rig/rig_config.h"
#include "source/leap_to_angles.h"
#include "support/assets.h"
#include "unit/source/test_paths.h"

namespace handcast {
namespace {

namespace fs = std::filesystem;

// "2024-05-01T12:00:00Z" (std::regex trips a GCC 12 warning under the sanitizers).
bool IsIso8601Utc(const std::string& s) {
  const std::string pattern = "dddd-dd-ddTdd:dd:ddZ";
  if (s.size() != pattern.size()) return false;
  for (std::size_t i = 0; i < s.size(); ++i)
    if (pattern[i] == 'd' ? !std::isdigit(static_cast<unsigned char>(s[i])) : s[i] != pattern[i])
      return false;
  return true;
}

class SampleLogTest : public ::testing::Test {
 protected:
  void SetUp() override {
    rig_ = MakeBuiltinFinger();
    dir_ = fs::temp_directory_path() /
           ("handcast-sample-log-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

  // Samples inside the finger's limits, with root motion, starting at t = 5 s.
  std::vector<JointSample> MakeSamples(int n) const {
    std::vector<JointSample> out;
    for (int i = 0; i < n; ++i) {
      JointSample s = JointSample::Bind(rig_.skeleton.joint_count());
      s.t_s = 5.0 + i / 60.0;
      for (std::size_t j = 0; j < s.angles_rad.size(); ++j)
        s.angles_rad[j] = glm::vec3(0.3f * std::sin(0.1f * static_cast<float>(i + j)),
                                    0.05f * static_cast<float>(j % 2), 0.0f);
      s.root_position_m = {0.01f * static_cast<float>(i), 0.0f, -0.002f};
      s.root_rotation = glm::angleAxis(0.01f * static_cast<float>(i), glm::vec3(0, 1, 0));
      out.push_back(s);
    }
    return out;
  }

  std::string WriteLog(const std::string& name, const std::vector<JointSample>& samples,
                       const SampleLogWriterOptions& options = {}) {
    auto w = SampleLogWriter::Create(Path(name), rig_, 60.0, options);
    EXPECT_TRUE(w.ok()) << w.status().ToString();
    if (!w.ok()) return "";
    for (const JointSample& s : samples) EXPECT_TRUE((*w)->Append(s).ok());
    EXPECT_TRUE((*w)->Close().ok());
    return Path(name);
  }

  void WriteBytes(const std::string& path, const std::string& bytes) {
    std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
  }

  Rig rig_;
  fs::path dir_;
};

TEST_F(SampleLogTest, RoundTripIsExact) {
  const auto samples = MakeSamples(50);
  const std::string path = WriteLog("a.jsonl", samples);
  auto log = ReadSampleLog(path, rig_);
  ASSERT_TRUE(log.ok()) << log.status().ToString();
  EXPECT_EQ(log->header.rig, rig_.name);
  EXPECT_EQ(log->header.version, 1);
  EXPECT_DOUBLE_EQ(log->header.rate_hz, 60.0);
  EXPECT_TRUE(IsIso8601Utc(log->header.created)) << log->header.created;
  EXPECT_FALSE(log->truncated);
  EXPECT_EQ(log->clamped, 0);
  ASSERT_EQ(log->samples.size(), samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) {
    EXPECT_NEAR(log->samples[i].t_s, samples[i].t_s - 5.0, 1e-12);  // rebased to the first record
    EXPECT_EQ(log->samples[i].angles_rad, samples[i].angles_rad) << i;  // bit for bit
    EXPECT_EQ(log->samples[i].root_position_m, samples[i].root_position_m) << i;
    // ParseJointSample renormalises the quaternion: equal to a float's last bit.
    for (int k = 0; k < 4; ++k)
      EXPECT_NEAR(log->samples[i].root_rotation[k], samples[i].root_rotation[k], 2e-7f);
  }
  // The header is the first line, its fields in the documented order.
  auto text = ReadFileToString(path);
  ASSERT_TRUE(text.ok());
  EXPECT_EQ(text->rfind("{\"format\":\"handcast-log\",\"version\":1,\"rig\":\"" + rig_.name +
                            "\",\"created\":",
                        0),
            0u);
}

TEST_F(SampleLogTest, NeverOverwritesUnlessAsked) {
  const std::string path = WriteLog("b.jsonl", MakeSamples(2));
  auto again = SampleLogWriter::Create(path, rig_, 60.0);
  ASSERT_FALSE(again.ok());
  EXPECT_NE(again.status().message().find("exists"), std::string::npos);
  SampleLogWriterOptions o;
  o.overwrite = true;
  o.sync = LogSyncPolicy::kEveryRecord;
  WriteLog("b.jsonl", MakeSamples(3), o);
  auto log = ReadSampleLog(path, rig_);
  ASSERT_TRUE(log.ok());
  EXPECT_EQ(log->samples.size(), 3u);
}

TEST_F(SampleLogTest, AppendChecksItsInput) {
  auto w = SampleLogWriter::Create(Path("c.jsonl"), rig_, 0.0);
  ASSERT_TRUE(w.ok());
  auto samples = MakeSamples(2);
  EXPECT_TRUE((*w)->Append(samples[1]).ok());
  EXPECT_FALSE((*w)->Append(samples[0]).ok());            // time going backwards
  EXPECT_FALSE((*w)->Append(JointSample::Bind(3)).ok());  // wrong joint count
  EXPECT_EQ((*w)->records(), 1);
  EXPECT_TRUE((*w)->Close().ok());
  EXPECT_FALSE((*w)->Append(samples[1]).ok());  // closed
}

TEST_F(SampleLogTest, ACutFileReplaysItsWholeRecordsAndSaysSo) {
  const int n = 6;
  const std::string path = WriteLog("d.jsonl", MakeSamples(n));
  auto bytes = ReadFileToString(path);
  ASSERT_TRUE(bytes.ok());
  const std::string& full = *bytes;
  ASSERT_EQ(full.back(), '\n');
  const std::size_t last_line = full.rfind('\n', full.size() - 2) + 1;  // start of the last record
  const std::string cut_path = Path("cut.jsonl");
  for (std::size_t cut = last_line; cut <= full.size(); ++cut) {
    WriteBytes(cut_path, full.substr(0, cut));
    auto log = ReadSampleLog(cut_path, rig_);
    ASSERT_TRUE(log.ok()) << "cut at " << cut << ": " << log.status().ToString();
    if (cut == last_line || cut == full.size()) {
      EXPECT_FALSE(log->truncated) << cut;
      EXPECT_EQ(log->samples.size(), cut == full.size() ? std::size_t{n} : std::size_t{n - 1});
    } else {
      EXPECT_TRUE(log->truncated) << cut;
      EXPECT_EQ(log->truncated_line, n + 1);  // header is line 1, sample i is line i + 2
      EXPECT_EQ(log->dropped_bytes, cut - last_line);
      EXPECT_EQ(log->samples.size(), std::size_t{n - 1}) << cut;
    }
  }
  // A header cut short is not a log.
  WriteBytes(cut_path, full.substr(0, 20));
  auto header_cut = ReadSampleLog(cut_path, rig_);
  ASSERT_FALSE(header_cut.ok());
  EXPECT_NE(header_cut.status().message().find(cut_path + ":1: truncated header"),
            std::string::npos)
      << header_cut.status().message();
}

TEST_F(SampleLogTest, BadHeadersAreRefusedNamingFileAndLine) {
  const std::string path = Path("h.jsonl");
  struct Case {
    std::string header;
    const char* expect;
    StatusCode code;
  };
  const Case cases[] = {
      {"hello", ":1: not valid JSON", StatusCode::kParseError},
      {"[1, 2]", ":1: expected a handcast-log header", StatusCode::kInvalidArgument},
      {R"({"format": "other-log", "version": 1, "rig": "x"})", ":1: format",
       StatusCode::kInvalidArgument},
      {R"({"format": "handcast-log", "version": 2, "rig": "x"})", ":1: version 2 is newer",
       StatusCode::kUnsupported},
      {R"({"format": "handcast-log", "version": "1", "rig": "x"})", ":1: version",
       StatusCode::kInvalidArgument},
      {R"({"format": "handcast-log", "version": 1})", ":1: rig", StatusCode::kInvalidArgument},
      {R"({"format": "handcast-log", "version": 1, "rig": "x", "rate_hz": -3})", ":1: rate_hz",
       StatusCode::kInvalidArgument},
      {"", ":1: ", StatusCode::kParseError},
  };
  for (const Case& c : cases) {
    WriteBytes(path, c.header + "\n{\"t\": 0}\n");
    auto log = ReadSampleLog(path, rig_);
    ASSERT_FALSE(log.ok()) << c.header;
    EXPECT_EQ(log.status().code(), c.code) << c.header << ": " << log.status().ToString();
    EXPECT_NE(log.status().message().find(path + c.expect), std::string::npos)
        << log.status().message();
  }
  WriteBytes(path, "");
  EXPECT_NE(ReadSampleLog(path, rig_).status().message().find(":1: empty file"), std::string::npos);
}

TEST_F(SampleLogTest, BadLinesAreErrorsNamingTheLine) {
  const std::string path = Path("l.jsonl");
  const std::string header =
      R"({"format": "handcast-log", "version": 1, "rig": "finger", "rate_hz": 60})";
  struct Case {
    std::string body;
    const char* expect;
  };
  const Case cases[] = {
      {"{\"t\": 0}\n{\"t\": 0.1, \"angles\": \n", ":3: not valid JSON"},
      {"{\"t\": 0}\n{\"t\": 0.1}\n{\"t\": 0.2, \"angles\": {\"elbow\": [1]}}\n",
       ":4: angles: unknown joint 'elbow'"},
      {"{\"t\": 0.5}\n{\"t\": 0.2}\n", ":3: t: 0.200000 is before"},
      {"{\"angles\": {}}\n", ":2: t: missing"},
      {"{\"t\": -1}\n", ":2: t: -1.000000 is negative"},
      {"{\"t\": 0, \"angles\": {\"index-finger-phalanx-proximal\": [1, \"x\"]}}\n",
       ":2: angles.index-finger-phalanx-proximal[1]"},
      {"{\"t\": 0}\n" + std::string(kMaxSampleLogLineBytes + 10, ' ') + "\n", ":3: line of"},
  };
  for (const Case& c : cases) {
    WriteBytes(path, header + "\n" + c.body);
    auto log = ReadSampleLog(path, rig_);
    ASSERT_FALSE(log.ok()) << c.body.substr(0, 80);
    EXPECT_NE(log.status().message().find(path + c.expect), std::string::npos)
        << log.status().message();
  }
  // Blank lines and CRLF are tolerated; out-of-range angles are clamped and counted.
  WriteBytes(
      path,
      header + "\r\n\n{\"t\": 0, \"angles\": {\"index-finger-phalanx-proximal\": [500]}}\r\n");
  auto log = ReadSampleLog(path, rig_);
  ASSERT_TRUE(log.ok()) << log.status().ToString();
  EXPECT_EQ(log->samples.size(), 1u);
  EXPECT_EQ(log->clamped, 1);
}

TEST_F(SampleLogTest, ConvertedFingerTapRoundTripsWithoutASecondClamp) {
  auto loaded = LoadRig(test::RigPath("webxr-right.json"));
  HANDCAST_REQUIRE_ASSET(loaded.ok() && fs::exists(test::FingerTapPath()),
                         "WebXR hand or finger-tap not installed (run scripts/setup.sh)");
  const Rig& hand = loaded->rig;
  LeapConversionReport report;
  auto samples = ConvertLeapRecording(test::FingerTapPath(), hand, {}, &report);
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  EXPECT_GT(report.clamped, 0);  // the conversion clamps (twist, mostly) ...
  auto w = SampleLogWriter::Create(Path("tap.jsonl"), hand, 54.0);
  ASSERT_TRUE(w.ok());
  for (const JointSample& s : *samples) ASSERT_TRUE((*w)->Append(s).ok());
  ASSERT_TRUE((*w)->Close().ok());
  auto log = ReadSampleLog(Path("tap.jsonl"), hand);
  ASSERT_TRUE(log.ok()) << log.status().ToString();
  EXPECT_EQ(log->header.rig, "webxr-right");
  EXPECT_EQ(log->clamped, 0);  // ... but what it stored is inside the limits when read back
  ASSERT_EQ(log->samples.size(), samples->size());
  for (std::size_t i = 0; i < samples->size(); ++i) {
    EXPECT_EQ(log->samples[i].angles_rad, (*samples)[i].angles_rad) << i;
    EXPECT_EQ(log->samples[i].root_position_m, (*samples)[i].root_position_m) << i;
  }
}

}  // namespace
}  // namespace handcast
