#include "source/lz_string.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "core/file_io.h"
#include "support/assets.h"

namespace handcast {
namespace {

// Made with the npm package lz-string 1.5.0: LZString.compressToBase64(text).
struct Vector {
  const char* text;
  const char* base64;
};
const Vector kVectors[] = {
    {"", "Q==="},
    {"a", "IZA="},
    {"Hello, world!", "BIUwNmD2A0AEDukBOYAmBCIA"},
    {"abababababababababababababababab", "IYI17SOrdI=="},
    {"TOBEORNOTTOBEORTOBEORNOT#", "CoeQQgoiBKByLFJGSpwQYiA="},
    // "héllo ✓ 𝄞 café": 2- and 3-byte UTF-8, and a surrogate pair in UTF-16.
    {"h\xc3\xa9llo \xe2\x9c\x93 \xf0\x9d\x84\x9e caf\xc3\xa9", "BYS4NmD2AEjI5NgWDcHi70DGBDAZiIA="},
    {R"({"metadata":{"formatVersion":2},"frames":[[1,2,3],[4,5,6]]})",
     "N4IgtgpgLghgJjWIBcoBmB7ATmRA1CLAZwEsMA7FAJgF8AaENLGSIlAbXYEY6q6BmALp12AFjoBWOgDZBgmkA==="},
};

TEST(LzString, DecompressesVectorsMadeByTheJavaScriptLibrary) {
  for (const Vector& v : kVectors) {
    auto out = LzStringDecompressFromBase64(v.base64);
    ASSERT_TRUE(out.ok()) << v.base64 << ": " << out.status().ToString();
    EXPECT_EQ(*out, v.text);
  }
}

TEST(LzString, EveryTruncationIsAnErrorOrTheWholeText) {
  // A cut stream must never decode to a wrong partial text (lz-string itself can: it pads with
  // zero bits). A cut that only loses padding bits still gives the whole text.
  for (const Vector& v : kVectors) {
    const std::string full = v.base64;
    for (std::size_t k = 1; k < full.size(); ++k) {
      auto out = LzStringDecompressFromBase64(full.substr(0, k));
      if (out.ok()) {
        EXPECT_EQ(*out, v.text) << full.substr(0, k);
      } else {
        EXPECT_EQ(out.status().code(), StatusCode::kParseError);
      }
    }
  }
  auto cut = LzStringDecompressFromBase64("BIUwNmD2A0AEDukB");
  ASSERT_FALSE(cut.ok());
  EXPECT_NE(cut.status().message().find("truncated"), std::string::npos) << cut.status().message();
}

TEST(LzString, InvalidInputIsACleanError) {
  EXPECT_FALSE(LzStringDecompressFromBase64("").ok());
  auto bad = LzStringDecompressFromBase64("BIUw!NmD2A0AEDukBOYAmBCIA");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("offset 4"), std::string::npos) << bad.status().message();
  EXPECT_FALSE(LzStringDecompressFromBase64("BIUw=NmD2A").ok());  // data after padding
  EXPECT_FALSE(LzStringDecompressFromBase64("/////").ok());       // first token is not a literal
  EXPECT_FALSE(LzStringDecompressFromBase64("\xff\xfe").ok());    // not base64 at all
  // A token naming an entry that does not exist yet.
  auto no_entry = LzStringDecompressFromBase64("Ibg");  // literal a, then token 7 of 4
  ASSERT_FALSE(no_entry.ok());
  EXPECT_NE(no_entry.status().message().find("names no dictionary entry"), std::string::npos)
      << no_entry.status().message();
}

TEST(LzString, GarbageNeverCrashes) {
  // Deterministic pseudo-random base64 text: every input decodes or fails cleanly.
  const char* alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::uint32_t state = 12345;
  int decoded = 0;
  for (int n = 0; n < 2000; ++n) {
    std::string s;
    const int len = 1 + n % 40;
    for (int i = 0; i < len; ++i) {
      state = state * 1664525u + 1013904223u;
      s.push_back(alphabet[(state >> 24) % 64]);
    }
    auto out = LzStringDecompressFromBase64(s, 1 << 16);
    if (out.ok()) ++decoded;
  }
  EXPECT_LT(decoded, 2000);
}

TEST(LzString, WhitespaceIsSkipped) {
  auto out = LzStringDecompressFromBase64("BIUwNmD2\nA0AEDukB OYAmBCIA\r\n");
  ASSERT_TRUE(out.ok()) << out.status().ToString();
  EXPECT_EQ(*out, "Hello, world!");
}

TEST(LzString, OutputLimitIsEnforced) {
  auto out = LzStringDecompressFromBase64("IYI17SOrdI==", 16);  // 32 units
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.status().message().find("limit"), std::string::npos);
  EXPECT_TRUE(LzStringDecompressFromBase64("IYI17SOrdI==", 32).ok());
}

TEST(LzString, FingerTapRecordingDecompressesToJsonWith89Frames) {
  const std::string path = std::string(HANDCAST_SOURCE_DIR) +
                           "/node_modules/leapjs-plugins/main/transform/finger-tap-54fps.json.lz";
  auto bytes = ReadFileToString(path);
  HANDCAST_REQUIRE_ASSET(bytes.ok(), path << " is missing (run scripts/setup.sh)");
  auto text = LzStringDecompressFromBase64(*bytes);
  ASSERT_TRUE(text.ok()) << text.status().ToString();
  EXPECT_EQ(text->size(), 320315u);  // the length lz-string's decompressFromBase64 gives
  const auto doc = nlohmann::json::parse(*text);
  EXPECT_EQ(doc["metadata"]["formatVersion"], 2);
  EXPECT_EQ(doc["metadata"]["frames"], 89);
  EXPECT_EQ(doc["frames"].size(), 90u);  // the key structure, then 89 frames
}

}  // namespace
}  // namespace handcast
