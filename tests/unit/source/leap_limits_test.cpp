// The joint limits of the WebXR hand rigs against real Leap Motion hands: what the recordings
// need (converted with every limit open) and what the rigs' limits clamp (counted), per
// recording. finger-tap (npm leapjs-plugins) always; the recordings of
// ../shared/data/leap-recordings where that folder exists (skipped otherwise). The figures are
// printed; docs/algorithms.md ("Joint limits") gives the choice they support.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <glm/trigonometric.hpp>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>
#include <string>
#include <vector>

#include "rig/rig_config.h"
#include "source/leap_to_angles.h"
#include "support/assets.h"
#include "unit/source/test_paths.h"

namespace handcast {
namespace {

struct LimitsFigures {
  int samples = 0;
  int clamped_angles = 0;            // with the rig's limits
  int clamped_samples = 0;           // samples with at least one clamped angle
  std::vector<glm::ivec3> at_limit;  // per rig joint and axis: samples at the rig's limit
  // Per rig joint and axis, |angle| in degrees needed with the limits open, over all samples.
  std::vector<std::vector<double>> abs_deg[3];
};

double P(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

// The rig with its limits open, except the abduction of its hinges (PIP, DIP: a span of at most
// 20 degrees), which the conversion reads to know a hinge (leap_to_angles.cpp): there the figure
// is capped at the rig's limit, and `at_limit` tells how often it sits there.
Rig Opened(const Rig& rig) {
  Rig open = rig;
  for (JointLimitsDeg& l : open.limits) {
    const bool hinge = l.max.y - l.min.y <= 20.0f;
    const glm::vec2 abd(l.min.y, l.max.y);
    l = JointLimitsDeg{};
    if (hinge) l.min.y = abd.x, l.max.y = abd.y;
  }
  return open;
}

void Survey(const Rig& rig, const std::string& path, LimitsFigures* f) {
  const Rig open = Opened(rig);
  auto limited = LeapToAngles::Create(rig);
  auto unlimited = LeapToAngles::Create(open);
  ASSERT_TRUE(limited.ok() && unlimited.ok());
  auto rec = LoadLeapRecording(path);
  ASSERT_TRUE(rec.ok()) << rec.status().ToString();
  const auto n = static_cast<std::size_t>(rig.skeleton.joint_count());
  for (auto& axis : f->abs_deg) axis.resize(n);
  f->at_limit.assign(n, glm::ivec3(0));
  for (const LeapFrame& frame : rec->frames) {
    const LeapHand* hand = frame.FindHand(limited->hand_type());
    if (!hand) continue;
    int clamped = 0;
    auto s = limited->Convert(*hand, frame.t_s, &clamped);
    auto u = unlimited->Convert(*hand, frame.t_s);
    ASSERT_TRUE(s.ok() && u.ok());
    ++f->samples;
    f->clamped_angles += clamped;
    f->clamped_samples += clamped > 0 ? 1 : 0;
    for (std::size_t j = 0; j < n; ++j)
      for (int k = 0; k < 3; ++k) {
        f->abs_deg[k][j].push_back(std::fabs(glm::degrees(u->angles_rad[j][k])));
        const double deg = glm::degrees(static_cast<double>(s->angles_rad[j][k]));
        if (std::fabs(deg - rig.limits[j].min[k]) < 2e-5 ||
            std::fabs(deg - rig.limits[j].max[k]) < 2e-5)
          ++f->at_limit[j][k];
      }
  }
}

void Print(const Rig& rig, const std::string& label, const LimitsFigures& f) {
  std::printf("[ limits ] %-26s %s: %d samples, %d with a clamped angle (%d angles clamped)\n",
              label.c_str(), rig.name.c_str(), f.samples, f.clamped_samples, f.clamped_angles);
  std::printf(
      "[ limits ]   needed |abduction| / |twist|, p95 and max, degrees (limits open; hinges' "
      "abduction at most the rig's); samples at the rig's limit (flex/abd/twist):\n");
  for (std::size_t j = 0; j < f.abs_deg[1].size(); ++j) {
    const std::string& name = rig.skeleton.names[j];
    if (name.find("phalanx") == std::string::npos && name.find("metacarpal") == std::string::npos)
      continue;
    std::printf(
        "[ limits ]   %-34s abd %5.1f %5.1f  twist %5.1f %5.1f  (rig: +-%.0f, +-%.0f)  at limit "
        "%d/%d/%d\n",
        name.c_str(), P(f.abs_deg[1][j], 0.95), P(f.abs_deg[1][j], 1.0), P(f.abs_deg[2][j], 0.95),
        P(f.abs_deg[2][j], 1.0), rig.limits[j].max.y, rig.limits[j].max.z, f.at_limit[j].x,
        f.at_limit[j].y, f.at_limit[j].z);
  }
}

int AtLimit(const LimitsFigures& f) {
  int n = 0;
  for (const glm::ivec3& a : f.at_limit) n += a.x + a.y + a.z;
  return n;
}

TEST(LeapLimits, FingerTapClampsAreAllCounted) {
  auto loaded = LoadRig(test::RigPath("webxr-right.json"));
  HANDCAST_REQUIRE_ASSET(loaded.ok() && std::filesystem::exists(test::FingerTapPath()),
                         "WebXR hand or finger-tap not installed (run scripts/setup.sh)");
  LimitsFigures f;
  Survey(loaded->rig, test::FingerTapPath(), &f);
  Print(loaded->rig, "finger-tap-54fps", f);
  EXPECT_EQ(f.samples, 89);
  // Zero silent clamps: every angle on a limit was counted, and every count is one. (What is
  // still clamped is the roll of a hinge's parent, which moves no bone: leap_to_angles.h.)
  EXPECT_EQ(f.clamped_angles, AtLimit(f));
}

TEST(LeapLimits, SharedRecordingsClampsWithTheRigsLimits) {
  HANDCAST_OPTIONAL_SHARED_DATA(test::SharedRecording(""),
                                test::SharedRecording("")
                                    << " is absent (it is only on developers' machines)");
  auto right = LoadRig(test::RigPath("webxr-right.json"));
  auto left = LoadRig(test::RigPath("webxr-left.json"));
  HANDCAST_REQUIRE_ASSET(right.ok() && left.ok(), "WebXR hands not installed (scripts/setup.sh)");
  struct Case {
    const char* file;
    const Rig* rig;
  };
  const Case cases[] = {
      {"grab.json.lz", &right->rig},
      {"pinch-57fps.json.lz", &right->rig},
      {"HandSplay-110fps.json.lz", &right->rig},
      {"Waiting-110fps.json.lz", &right->rig},
      {"three-claps.json.lz", &right->rig},
      {"three-claps.json.lz", &left->rig},
      {"confidence2-49fps.json.lz", &right->rig},
      {"confidence2-49fps.json.lz", &left->rig},
  };
  for (const Case& c : cases) {
    LimitsFigures f;
    Survey(*c.rig, test::SharedRecording(c.file), &f);
    Print(*c.rig, std::string(c.file).substr(0, std::string(c.file).find('.')), f);
    EXPECT_GT(f.samples, 0) << c.file;
    EXPECT_EQ(f.clamped_angles, AtLimit(f)) << c.file;
  }
}

}  // namespace
}  // namespace handcast
