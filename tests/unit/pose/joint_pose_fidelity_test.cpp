// Fidelity of joint-pose retargeting (issue 15) on poses like a headset's: the rig's own poses
// (flat, relaxed, fist, point, pinch and random ones, both hands, room-scale places), with each
// bone 0.9..1.1 times the rig's and the metacarpal frames turned 14..21 degrees away from their
// bones (what real headsets report), other frames by up to 3 degrees. Measured, per pose:
//   fingertips  |rig tip - the input's tip after the rig's bone lengths| (the input's bone
//               directions walked with the rig's lengths from the wrist): median and p95;
//   knuckles    the angle between the rig's and the input's metacarpal and proximal bones: p95;
//   pinch       the thumb-index tip gap, rig against input (same proportions: the frames alone).
// Printed with and without retargeting by positions; the goals are asserted with it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <glm/geometric.hpp>
#include <random>
#include <string>
#include <vector>

#include "pose/forward_kinematics.h"
#include "pose/joint_poses.h"
#include "rig/rig_config.h"
#include "support/assets.h"
#include "unit/source/test_paths.h"

namespace handcast {
namespace {

constexpr int kTips[5] = {4, 9, 14, 19, 24};
int Parent(int i) {
  if (i == 0) return -1;
  if (i == 1 || i == 5 || i == 10 || i == 15 || i == 20) return 0;
  return i - 1;
}

std::vector<glm::vec3> Positions(const std::vector<JointPoseInput>& p) {
  std::vector<glm::vec3> out(25, glm::vec3(0.0f));
  for (const auto& j : p) out[static_cast<std::size_t>(j.index)] = j.position_m;
  return out;
}

double Percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

struct Figures {
  std::vector<double> tip_mm, knuckle_deg, pinch_error_mm;
  double input_pinch_mm = 0.0, rig_pinch_mm = 0.0;
};

JointSample Gesture(const Rig& rig, int g, std::mt19937& rng) {
  JointSample s = JointSample::Bind(rig.skeleton.joint_count());
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int j = 0; j < rig.skeleton.joint_count(); ++j) {
    const std::string& n = rig.skeleton.names[static_cast<std::size_t>(j)];
    if (n == "wrist" || n.find("metacarpal") != std::string::npos) continue;
    const JointLimitsDeg& l = rig.limits[static_cast<std::size_t>(j)];
    float flex = 0.0f, abd = 0.0f;
    switch (g) {
      case 0:
        flex = 0.0f;
        break;  // flat
      case 1:
        flex = 15.0f + 10.0f * u(rng);
        break;  // relaxed
      case 2:
        flex = 80.0f;
        break;  // fist
      case 3:
        flex = n.find("index") != std::string::npos ? 0.0f : 80.0f;
        break;  // point
      default:
        flex = l.min.x + (l.max.x - l.min.x) * u(rng);
        abd = l.min.y + (l.max.y - l.min.y) * u(rng);
    }
    s.angles_rad[static_cast<std::size_t>(j)] = {glm::radians(std::clamp(flex, l.min.x, l.max.x)),
                                                 glm::radians(std::clamp(abd, l.min.y, l.max.y)),
                                                 0.0f};
  }
  return s;
}

// A pinch: the index and thumb flexed until their tips are within 2 mm (a grid search).
JointSample Pinch(const Rig& rig) {
  JointSample best = JointSample::Bind(rig.skeleton.joint_count());
  double best_gap = 1e9;
  const int ip = rig.skeleton.Find("index-finger-phalanx-proximal"),
            ii = rig.skeleton.Find("index-finger-phalanx-intermediate"),
            id = rig.skeleton.Find("index-finger-phalanx-distal"),
            tm = rig.skeleton.Find("thumb-metacarpal"),
            tp = rig.skeleton.Find("thumb-phalanx-proximal");
  for (float a = 0; a <= 80; a += 4)
    for (float b = 0; b <= 90; b += 5)
      for (float c = -40; c <= 60; c += 5)
        for (float d = -40; d <= 40; d += 5) {
          JointSample s = JointSample::Bind(rig.skeleton.joint_count());
          s.angles_rad[static_cast<std::size_t>(ip)].x = glm::radians(a);
          s.angles_rad[static_cast<std::size_t>(ii)].x = glm::radians(b);
          s.angles_rad[static_cast<std::size_t>(id)].x = glm::radians(b * 0.6f);
          s.angles_rad[static_cast<std::size_t>(tm)] = {glm::radians(c), glm::radians(d), 0.0f};
          s.angles_rad[static_cast<std::size_t>(tp)].x = glm::radians(20.0f);
          auto p = WebXrJointPosesOf(rig, s);
          const auto pos = Positions(*p);
          const double gap = glm::distance(pos[4], pos[9]);
          if (std::fabs(gap - 0.002) < std::fabs(best_gap - 0.002)) {
            best_gap = gap;
            best = s;
          }
        }
  return best;
}

// The headset's view of a pose: bones scaled, metacarpal frames off their bones.
std::vector<JointPoseInput> Headset(const Rig& rig, const JointSample& truth, std::mt19937& rng,
                                    bool scale_bones) {
  auto poses = WebXrJointPosesOf(rig, truth);
  std::vector<JointPoseInput> p = *poses;
  std::uniform_real_distribution<float> s(0.9f, 1.1f), off(14.0f, 21.0f), small(-3.0f, 3.0f),
      sign(-1.0f, 1.0f);
  const auto fk = Positions(p);
  std::vector<glm::vec3> out = fk;
  for (int i = 1; i < 25; ++i) {  // parents first in the WebXR order
    const int pa = Parent(i);
    const float k = scale_bones ? s(rng) : 1.0f;
    out[static_cast<std::size_t>(i)] =
        out[static_cast<std::size_t>(pa)] +
        k * (fk[static_cast<std::size_t>(i)] - fk[static_cast<std::size_t>(pa)]);
  }
  for (auto& j : p) {
    j.position_m = out[static_cast<std::size_t>(j.index)];
    const bool metacarpal = j.index == 5 || j.index == 10 || j.index == 15 || j.index == 20;
    const float deg = metacarpal ? off(rng) * (sign(rng) < 0 ? -1.0f : 1.0f) : small(rng);
    const glm::vec3 axis = glm::normalize(glm::vec3(sign(rng), sign(rng), 0.0f) + 1e-3f);
    j.orientation = glm::normalize(j.orientation * glm::angleAxis(glm::radians(deg), axis));
  }
  return p;
}

void Measure(const Rig& rig, const JointPoseConverter& conv, const std::vector<JointPoseInput>& in,
             Figures* f, bool pinch) {
  JointSample out;
  const Status st = conv.Convert(in, &out);
  ASSERT_TRUE(st.ok()) << st.ToString();
  const auto got = Positions(*WebXrJointPosesOf(rig, out));
  const auto want = Positions(in);
  const auto bind =
      Positions(*WebXrJointPosesOf(rig, JointSample::Bind(rig.skeleton.joint_count())));
  // The input's directions walked with the rig's bone lengths.
  std::vector<glm::vec3> walked(25);
  walked[0] = want[0];
  for (int i = 1; i < 25; ++i) {
    const int pa = Parent(i);
    const float len =
        glm::distance(bind[static_cast<std::size_t>(i)], bind[static_cast<std::size_t>(pa)]);
    const glm::vec3 d =
        glm::normalize(want[static_cast<std::size_t>(i)] - want[static_cast<std::size_t>(pa)]);
    walked[static_cast<std::size_t>(i)] =
        (pa == 0 ? got[0] + (got[static_cast<std::size_t>(i)] - got[0])
                 : walked[static_cast<std::size_t>(pa)] + len * d);
  }
  for (int t : kTips)
    f->tip_mm.push_back(
        1e3 * glm::distance(got[static_cast<std::size_t>(t)], walked[static_cast<std::size_t>(t)]));
  for (int b : {6, 11, 16, 21, 7, 12, 17, 22}) {  // metacarpal and proximal bones (to b)
    const int pa = Parent(b);
    const glm::vec3 g =
        glm::normalize(got[static_cast<std::size_t>(b)] - got[static_cast<std::size_t>(pa)]);
    const glm::vec3 w =
        glm::normalize(want[static_cast<std::size_t>(b)] - want[static_cast<std::size_t>(pa)]);
    f->knuckle_deg.push_back(glm::degrees(std::acos(std::clamp(glm::dot(g, w), -1.0f, 1.0f))));
  }
  if (pinch) {
    f->input_pinch_mm = 1e3 * glm::distance(want[4], want[9]);
    f->rig_pinch_mm = 1e3 * glm::distance(got[4], got[9]);
    f->pinch_error_mm.push_back(std::fabs(f->rig_pinch_mm - f->input_pinch_mm));
  }
}

TEST(JointPoseFidelity, HeadsetLikePosesRetargetedByPositions) {
  for (const char* side : {"right", "left"}) {
    auto loaded = LoadRig(test::RigPath(std::string("webxr-") + side + ".json"));
    HANDCAST_REQUIRE_ASSET(loaded.ok(), "WebXR hand not installed (scripts/setup.sh)");
    const Rig& rig = loaded->rig;
    for (bool by_positions : {false, true}) {
      JointPoseChecks o;
      o.bone_directions_from_positions = by_positions;
      auto conv = JointPoseConverter::Create(rig, o);
      ASSERT_TRUE(conv.ok());
      std::mt19937 rng(15);
      Figures f;
      for (int g = 0; g < 20; ++g) {
        JointSample truth = Gesture(rig, g < 4 ? g : 4, rng);
        truth.root_position_m = {0.1f * g - 1.0f, 1.2f, -0.5f};
        truth.root_rotation = glm::angleAxis(0.3f * g, glm::normalize(glm::vec3(0.2f, 1.0f, 0.1f)));
        Measure(rig, *conv, Headset(rig, truth, rng, true), &f, false);
      }
      const JointSample pinch = Pinch(rig);
      Figures pf;
      Measure(rig, *conv, Headset(rig, pinch, rng, false), &pf, true);
      const double med = Percentile(f.tip_mm, 0.5), p95 = Percentile(f.tip_mm, 0.95),
                   k95 = Percentile(f.knuckle_deg, 0.95);
      std::printf(
          "%s hand, %s: fingertips median %.1f mm, p95 %.1f mm; knuckle bones p95 %.1f deg; "
          "pinch: input %.1f mm, rig %.1f mm\n",
          side, by_positions ? "orientations and positions" : "orientations only", med, p95, k95,
          pf.input_pinch_mm, pf.rig_pinch_mm);
      if (by_positions) {
        EXPECT_LE(med, 10.0);
        EXPECT_LE(p95, 15.0);
        EXPECT_LE(k95, 5.0);
        EXPECT_LE(pf.pinch_error_mm.front(), 5.0) << "the pinch closes";
      }
    }
  }
}

}  // namespace
}  // namespace handcast
