#include "source/leap_recording.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "support/assets.h"
#include "unit/source/test_paths.h"

namespace handcast {
namespace {

// LZString.compressToBase64 of a two-frame format 0.1 recording (one right hand with a thumb at
// palm (0, 200, 0) mm in the first frame, no hands in the second).
constexpr const char* kTinyRecording =
    "N4IgtgpgLghgJjWIBcoBmB7ATmRA1CLAZwEsMA7FABgDoBGAGhDSxkiJQCYBfJltiB2QBtUCTgpGIKCXawwAB0lUVqpgAs"
    "Y5OENEhxK"
    "AKxMoATwUQUILCQDm6qCCYKYAGzAAFDKRkUUwqgZOFQYqAF1nNzAAOWxcV39AgFpGcKY4EiwIAGNfShFA5Low7giQBQwSc"
    "lgAI1dBfzE"
    "JZENAkE1tAElm42lzS2Q2sGyFLx8yfOEkgGZA4MKyhRJR7xI8/yTWoJCk4LKMlfG/"
    "ESSANjmdgBY06WWxtYmN0+N5hk3DMqgMDATkND"
    "ciBBSrwmlwTLJBPIlMg6FRYWp2lodP5FpVqjA6g0RCUSkA";

TEST(LeapRecording, ReadsACompressedFormat01Recording) {
  auto rec = ParseLeapRecording(kTinyRecording, "tiny.json.lz");
  ASSERT_TRUE(rec.ok()) << rec.status().ToString();
  EXPECT_EQ(rec->format_version, "0.1");
  ASSERT_EQ(rec->frames.size(), 2u);
  EXPECT_DOUBLE_EQ(rec->frames[0].t_s, 0.0);
  EXPECT_NEAR(rec->frames[1].t_s, 0.010, 1e-12);
  ASSERT_EQ(rec->frames[0].hands.size(), 1u);
  const LeapHand& h = rec->frames[0].hands[0];
  EXPECT_EQ(h.type, LeapHandType::kRight);
  EXPECT_NEAR(h.palm_position_m.y, 0.2f, 1e-7f);  // millimetres to metres
  const LeapFinger& thumb = h.fingers[0];
  ASSERT_TRUE(thumb.present);
  EXPECT_FALSE(thumb.has_carp);
  EXPECT_FALSE(thumb.has_bases);
  EXPECT_NEAR(thumb.joints_m[kLeapTip].x, -0.065f, 1e-7f);
  EXPECT_FALSE(h.fingers[1].present);
  EXPECT_TRUE(rec->frames[1].hands.empty());
}

nlohmann::json PlainFrame() {
  return nlohmann::json::parse(R"({"id": 7, "timestamp": 5000,
    "hands": [{"id": 3, "type": "left", "palmPosition": [1, 2, 3], "palmNormal": [0, -2, 0],
               "direction": [0, 0, -1]}],
    "pointables": [{"id": 31, "handId": 3, "type": 1, "mcpPosition": [0, 0, 0],
                    "pipPosition": [0, 0, -40], "dipPosition": [0, 0, -65],
                    "tipPosition": [0, 0, -90], "btipPosition": [0, 0, -85]},
                   {"id": 99, "handId": 3, "tool": true}]})");
}

TEST(LeapRecording, ParsesOneV6Frame) {
  auto f = ParseLeapFrameJson(PlainFrame(), "frame");
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  ASSERT_EQ(f->hands.size(), 1u);
  const LeapHand& h = f->hands[0];
  EXPECT_EQ(h.type, LeapHandType::kLeft);
  EXPECT_FLOAT_EQ(h.palm_normal.y, -1.0f);                         // normalised
  ASSERT_TRUE(h.fingers[1].present);                               // the tool is skipped
  EXPECT_NEAR(h.fingers[1].joints_m[kLeapTip].z, -0.085f, 1e-7f);  // btip wins over tip
}

TEST(LeapRecording, BadFieldsAreErrorsThatNameThem) {
  struct Case {
    const char* pointer;
    nlohmann::json value;
    const char* expect;
  };
  const Case cases[] = {
      {"/hands/0/palmNormal", {0, 0}, "hands[0].palmNormal"},
      {"/hands/0/palmNormal", {0, 0, 0}, "hands[0].palmNormal: expected a non-zero direction"},
      {"/hands/0/type", "middle", "hands[0].type"},
      {"/hands/0/palmPosition", "here", "hands[0].palmPosition"},
      {"/pointables/0/handId", 4, "pointables[0].handId: 4 names no hand"},
      {"/pointables/0/type", 7, "pointables[0].type"},
      {"/pointables/0/pipPosition", {1, 2, 1e300}, "pointables[0].pipPosition"},
      {"/timestamp", "soon", "frame.timestamp"},
  };
  for (const Case& c : cases) {
    nlohmann::json f = PlainFrame();
    f[nlohmann::json::json_pointer(c.pointer)] = c.value;
    auto r = ParseLeapFrameJson(f, "frame");
    ASSERT_FALSE(r.ok()) << c.pointer;
    EXPECT_NE(r.status().message().find(c.expect), std::string::npos) << r.status().message();
  }
  nlohmann::json f = PlainFrame();
  f["pointables"][0].erase("dipPosition");
  EXPECT_NE(ParseLeapFrameJson(f, "frame").status().message().find("dipPosition: missing"),
            std::string::npos);
}

TEST(LeapRecording, Format2UnpacksByTheKeyStructure) {
  const std::string text = R"({"metadata": {"formatVersion": 2, "frameRate": "1.1e+2"}, "frames": [
      ["id", "timestamp", {"hands": [["id", "type", "direction", "palmNormal", "palmPosition"]]},
       {"pointables": [["id", "handId", "mcpPosition", "pipPosition", "dipPosition", "tipPosition"]]},
       {"interactionBox": ["center", "size"]}],
      [1, 100, [[8, "right", [0, 0, -1], [0, -1, 0], [0, 150, 0]]],
       [[82, 8, [0, 0, 0], [0, 0, -40], [0, 0, -60], [0, 0, -80]]], [[0, 200, 0], [1, 1, 1]]],
      [2, 100, [], [], [[0, 200, 0], [1, 1, 1]]],
      [3, 200, [], [], [[0, 200, 0], [1, 1, 1]]]]})";
  auto rec = ParseLeapRecording(text, "packed.json");
  ASSERT_TRUE(rec.ok()) << rec.status().ToString();
  EXPECT_EQ(rec->format_version, "2");
  EXPECT_DOUBLE_EQ(rec->frame_rate_hz, 110.0);
  ASSERT_EQ(rec->frames.size(), 2u);  // the second frame repeats the timestamp: skipped
  EXPECT_EQ(rec->skipped_frames, 1);
  EXPECT_TRUE(rec->frames[0].hands[0].fingers[2].present);  // no "type": from the id 8 * 10 + 2

  auto bad = ParseLeapRecording(
      R"({"metadata": {"formatVersion": 2}, "frames": [["id", "timestamp"], [1]]})", "p.json");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("frames[1]: expected an array of 2 values"),
            std::string::npos)
      << bad.status().message();
  auto future = ParseLeapRecording(R"({"metadata": {"formatVersion": 3}, "frames": []})", "f.json");
  EXPECT_EQ(future.status().code(), StatusCode::kUnsupported);
  EXPECT_FALSE(
      ParseLeapRecording(R"({"metadata": {"formatVersion": 1}, "frames": []})", "e.json").ok());
  EXPECT_FALSE(ParseLeapRecording("not base64 at all!", "x.json.lz").ok());
}

TEST(LeapRecording, FingerTap) {
  auto rec = LoadLeapRecording(test::FingerTapPath());
  HANDCAST_REQUIRE_ASSET(rec.ok() || std::filesystem::exists(test::FingerTapPath()),
                         test::FingerTapPath() << " is missing (run scripts/setup.sh)");
  ASSERT_TRUE(rec.ok()) << rec.status().ToString();
  EXPECT_EQ(rec->format_version, "2");
  EXPECT_DOUBLE_EQ(rec->frame_rate_hz, 54.0);
  ASSERT_EQ(rec->frames.size(), 89u);
  EXPECT_EQ(rec->skipped_frames, 0);
  for (std::size_t i = 0; i < rec->frames.size(); ++i) {
    const LeapFrame& f = rec->frames[i];
    if (i > 0) {
      EXPECT_GT(f.t_s, rec->frames[i - 1].t_s);
    }
    ASSERT_EQ(f.hands.size(), 1u);
    const LeapHand& h = f.hands[0];
    EXPECT_EQ(h.type, LeapHandType::kRight);
    EXPECT_TRUE(h.wrist_m.has_value());
    for (const LeapFinger& finger : h.fingers) {
      EXPECT_TRUE(finger.present && finger.has_carp && finger.has_bases);
      // zBasis is minus the bone direction (README): check the proximal bone.
      const glm::vec3 bone = glm::normalize(finger.joints_m[kLeapPip] - finger.joints_m[kLeapMcp]);
      EXPECT_NEAR(glm::dot(bone, -finger.bases[1][2]), 1.0f, 1e-4f);
    }
    // The thumb's metacarpal has zero length.
    EXPECT_EQ(h.fingers[0].joints_m[kLeapCarp], h.fingers[0].joints_m[kLeapMcp]);
  }
  EXPECT_NEAR(rec->frames.back().t_s, 88.0 / 54.0, 0.2);  // about 54 frames a second
}

TEST(LeapRecording, SharedRecordingsMatchTheirReadme) {
  struct Expected {
    const char* file;
    std::size_t frames;
    const char* format;
    bool two_hands_somewhere;
    bool bases;
  };
  const Expected table[] = {
      {"grab.json.lz", 374, "0.1", false, false},
      {"pinch-57fps.json.lz", 133, "2", false, true},
      {"HandSplay-110fps.json.lz", 288, "1", false, false},
      {"Waiting-110fps.json.lz", 326, "1", false, false},
      {"confidence2-49fps.json.lz", 171, "0.1", true, false},
      {"three-claps.json.lz", 403, "0.1", true, false},
  };
  HANDCAST_OPTIONAL_SHARED_DATA(test::SharedRecording(""),
                                test::SharedRecording("")
                                    << " is absent (it is only on developers' machines)");
  for (const Expected& e : table) {
    auto rec = LoadLeapRecording(test::SharedRecording(e.file));
    ASSERT_TRUE(rec.ok()) << rec.status().ToString();
    EXPECT_EQ(rec->frames.size(), e.frames) << e.file;
    EXPECT_EQ(rec->format_version, e.format) << e.file;
    bool two = false;
    for (std::size_t i = 0; i < rec->frames.size(); ++i) {
      const LeapFrame& f = rec->frames[i];
      if (i > 0) {
        EXPECT_GT(f.t_s, rec->frames[i - 1].t_s) << e.file << " frame " << i;
      }
      two |= f.FindHand(LeapHandType::kLeft) && f.FindHand(LeapHandType::kRight);
      for (const LeapHand& h : f.hands) {
        EXPECT_TRUE(h.fingers[0].present && h.fingers[4].present) << e.file;
        EXPECT_EQ(h.fingers[1].has_bases, e.bases) << e.file;
      }
    }
    EXPECT_EQ(two, e.two_hands_somewhere) << e.file;
  }
}

}  // namespace
}  // namespace handcast
