#include "wrinkle/wrinkle_curves.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <nlohmann/json.hpp>
#include <random>
#include <string>

namespace handcast {
namespace {

using nlohmann::json;

// The example of configs/wrinkles/README.md, plus a second curve that takes every value from
// the defaults.
json ValidDoc() {
  return json::parse(R"({
    "format": "handcast-wrinkle-curves",
    "version": 1,
    "rig": "finger",
    "units": "m",
    "defaults": {"width_m": 0.004, "max_height_m": 0.0012, "r_min_m": 0.0006, "side": "palmar"},
    "curves": [
      {
        "name": "pip-palmar-0",
        "side": "palmar",
        "joint": "index-finger-phalanx-intermediate",
        "points": [[-0.006, -0.007, -0.045], [0.0, -0.008, -0.045], [0.006, -0.007, -0.045]],
        "closed": false,
        "width_m": 0.003,
        "max_height_m": 0.001,
        "r_min_m": 0.0005
      },
      {"points": [[0.0, 0.008, -0.045], [0.004, 0.007, -0.045]], "side": "dorsal"}
    ]
  })");
}

Status ParseDoc(const json& doc) { return ParseWrinkleCurves(doc.dump(), "finger.json").status(); }

// The message of parsing `doc` after `edit`; expects a failure.
std::string ErrorAfter(const std::function<void(json&)>& edit) {
  json doc = ValidDoc();
  edit(doc);
  const Status s = ParseDoc(doc);
  EXPECT_FALSE(s.ok()) << doc.dump();
  return s.message();
}

TEST(WrinkleCurves, ValidFileLoads) {
  auto set = ParseWrinkleCurves(ValidDoc().dump(), "finger.json");
  ASSERT_TRUE(set.ok()) << set.status().ToString();
  EXPECT_EQ(set->rig, "finger");
  ASSERT_EQ(set->curves.size(), 2u);
  const WrinkleCurve& a = set->curves[0];
  EXPECT_EQ(a.name, "pip-palmar-0");
  EXPECT_EQ(a.joint, "index-finger-phalanx-intermediate");
  EXPECT_EQ(a.side, WrinkleSide::kPalmar);
  ASSERT_EQ(a.points_m.size(), 3u);
  EXPECT_FLOAT_EQ(a.points_m[1].y, -0.008f);
  EXPECT_FLOAT_EQ(a.points_m[2].x, 0.006f);
  EXPECT_FALSE(a.closed);
  EXPECT_FLOAT_EQ(a.width_m, 0.003f);  // own values win over defaults
  EXPECT_FLOAT_EQ(a.max_height_m, 0.001f);
  EXPECT_FLOAT_EQ(a.r_min_m, 0.0005f);
  const WrinkleCurve& b = set->curves[1];
  EXPECT_EQ(b.name, "");
  EXPECT_EQ(b.side, WrinkleSide::kDorsal);
  EXPECT_FLOAT_EQ(b.width_m, 0.004f);  // from defaults
  EXPECT_FLOAT_EQ(b.max_height_m, 0.0012f);
  EXPECT_FLOAT_EQ(b.r_min_m, 0.0006f);
}

TEST(WrinkleCurves, EachBadFieldIsNamed) {
  EXPECT_EQ(ErrorAfter([](json& d) { d["version"] = 2; }),
            "finger.json: version: 2 is not supported (expected 1)");
  EXPECT_EQ(ErrorAfter([](json& d) { d["version"] = "1"; }),
            "finger.json: version: expected the integer 1");
  EXPECT_EQ(ErrorAfter([](json& d) { d["format"] = "handcast-rig"; }),
            "finger.json: format: expected \"handcast-wrinkle-curves\"");
  EXPECT_EQ(ErrorAfter([](json& d) { d["units"] = "cm"; }),
            "finger.json: units: expected \"m\" (coordinates and lengths in metres)");
  EXPECT_EQ(ErrorAfter([](json& d) { d["curves"][1].erase("points"); }),
            "finger.json: curves[1].points: missing (expected [[x, y, z], ...])");
  EXPECT_EQ(ErrorAfter([](json& d) {
              d["curves"][0]["points"] = json::array({{0, 0, 0}});
            }),
            "finger.json: curves[0].points: expected at least 2 points, got 1");
  EXPECT_EQ(ErrorAfter([](json& d) {
              d["curves"][0]["closed"] = true;
              d["curves"][0]["points"] = json::array({{0, 0, 0}, {0, 0.01, 0}});
            }),
            "finger.json: curves[0].points: expected at least 3 points for a closed curve, got 2");
  const std::string point_error =
      "finger.json: curves[0].points[1]: expected [x, y, z] finite numbers (metres, within ±100)";
  EXPECT_EQ(ErrorAfter([](json& d) { d["curves"][0]["points"][1][2] = 1e300; }), point_error);
  EXPECT_EQ(ErrorAfter([](json& d) { d["curves"][0]["points"][1][0] = "x"; }), point_error);
  EXPECT_EQ(ErrorAfter([](json& d) {
              d["curves"][0]["points"][1] = json::array({0, 0});
            }),
            point_error);
  EXPECT_EQ(ErrorAfter([](json& d) { d["curves"][0]["points"][1] = nullptr; }), point_error);
  EXPECT_EQ(ErrorAfter([](json& d) { d["curves"][0]["points"][1][1] = 250.0; }), point_error);
  EXPECT_EQ(ErrorAfter([](json& d) { d["curves"][0]["side"] = "lateral"; }),
            "finger.json: curves[0].side: expected \"palmar\" or \"dorsal\"");
  EXPECT_EQ(ErrorAfter([](json& d) { d["curves"][0]["width_m"] = "4mm"; }),
            "finger.json: curves[0].width_m: expected a number (metres)");
  EXPECT_EQ(
      ErrorAfter([](json& d) { d["curves"][0]["width_m"] = -0.004; }),
      "finger.json: curves[0].width_m: expected a finite number in (0, 0.05] metres, got -0.004");
  EXPECT_EQ(
      ErrorAfter([](json& d) { d["curves"][0]["max_height_m"] = 1.0; }),
      "finger.json: curves[0].max_height_m: expected a finite number in [0, 0.02] metres, got 1");
  EXPECT_EQ(ErrorAfter([](json& d) { d["curves"][0]["closed"] = 1; }),
            "finger.json: curves[0].closed: expected true or false");
  EXPECT_EQ(ErrorAfter([](json& d) { d["curves"][0]["name"] = 7; }),
            "finger.json: curves[0].name: expected a string");
  EXPECT_EQ(ErrorAfter([](json& d) { d["curves"][0]["widht_m"] = 0.004; }),
            "finger.json: curves[0].widht_m: unknown field");
  EXPECT_EQ(ErrorAfter([](json& d) { d["defaults"]["side"] = 3; }),
            "finger.json: defaults.side: expected \"palmar\" or \"dorsal\"");
  EXPECT_EQ(ErrorAfter([](json& d) { d.erase("defaults"); }),
            "finger.json: curves[1].width_m: missing (and no defaults.width_m)");
  EXPECT_EQ(ErrorAfter([](json& d) {
              d["curves"][1]["points"] = json::array({{0, 0, 0}, {0, 0, 0}});
            }),
            "finger.json: curves[1].points: the polyline has zero length");
  EXPECT_EQ(ErrorAfter([](json& d) { d["curves"] = json::object(); }),
            "finger.json: curves: expected an array");
  EXPECT_EQ(ErrorAfter([](json& d) { d["curves"][0] = 3; }),
            "finger.json: curves[0]: expected an object");
}

TEST(WrinkleCurves, NonFiniteAndBrokenText) {
  // 1e999 is valid JSON syntax for a number that no float (or double) can hold.
  std::string text = ValidDoc().dump();
  const std::string needle = "-0.008";
  text.replace(text.find(needle), needle.size(), "1e999");
  const Status s = ParseWrinkleCurves(text, "finger.json").status();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("finger.json"), std::string::npos) << s.message();
  if (s.code() != StatusCode::kParseError) {  // nlohmann may also refuse the literal itself
    EXPECT_NE(s.message().find("curves[0].points[1]"), std::string::npos) << s.message();
  }

  const Status truncated =
      ParseWrinkleCurves(ValidDoc().dump().substr(0, 40), "finger.json").status();
  EXPECT_EQ(truncated.code(), StatusCode::kParseError);
  EXPECT_EQ(truncated.message().rfind("finger.json: ", 0), 0u) << truncated.message();
  EXPECT_FALSE(ParseWrinkleCurves("", "finger.json").ok());
  EXPECT_FALSE(ParseWrinkleCurves("[]", "finger.json").ok());
  EXPECT_FALSE(ParseWrinkleCurves("null", "finger.json").ok());
}

TEST(WrinkleCurves, MissingFileNamesThePath) {
  const Status s = LoadWrinkleCurves("/nonexistent/finger.json").status();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("/nonexistent/finger.json"), std::string::npos) << s.message();
}

// A poor man's fuzzer: random byte edits of a valid file must return (ok or an error), never
// crash or throw. The libFuzzer target does this properly.
TEST(WrinkleCurves, SurvivesRandomEdits) {
  const std::string base = ValidDoc().dump();
  std::mt19937 rng(12345);
  std::string alphabet = "{}[],:\"0123456789.-eE+ abcdefghijklmnopqrstuvwxyz\\";
  alphabet += '\0';
  alphabet += '\xff';
  int ok = 0;
  for (int i = 0; i < 3000; ++i) {
    std::string text = base;
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits; ++e) {
      const std::size_t at = rng() % text.size();
      switch (rng() % 3) {
        case 0:
          text[at] = alphabet[rng() % alphabet.size()];
          break;
        // (Rebuilt rather than erase()/insert(): GCC 12 warns falsely on those, -Wrestrict.)
        case 1:
          text = text.substr(0, at) + text.substr(std::min(text.size(), at + 1 + rng() % 8));
          break;
        default:
          text = text.substr(0, at) + alphabet[rng() % alphabet.size()] + text.substr(at);
          break;
      }
      if (text.empty()) text.push_back('{');
    }
    auto set = ParseWrinkleCurves(text, "fuzz.json");
    if (set.ok()) {
      ++ok;
      for (const WrinkleCurve& c : set->curves) {
        ASSERT_GE(c.points_m.size(), 2u);
        ASSERT_GT(c.width_m, 0.0f);
      }
    } else {
      ASSERT_EQ(set.status().message().rfind("fuzz.json: ", 0), 0u) << set.status().message();
    }
  }
  EXPECT_GT(ok, 0);  // some edits (inside names, digits) keep the file valid
}

}  // namespace
}  // namespace handcast
