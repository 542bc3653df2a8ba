// Fidelity of joint-pose retargeting (issue 15) on poses like a headset's: the rig's own poses
// (flat, relaxed, fist, point, pinch and random ones, both hands, room-scale places), with each
// bone 0.9..1.1 times the rig's and the metacarpal frames turned 14..21 degrees away from their
// bones (what real headsets report), other frames by up to 3 degrees. Measured, per pose:
//   fingertips  |rig tip - the input's tip after the rig's bone lengths| (the input's bone
//               directions walked with the rig's lengths from the wrist): median and p95;
//   knuckles    the angle between the rig's and the input's metacarpal and proximal bones: p95;
//   pinch       the thumb-index tip gap, rig against input (same proportions: the frames alone).
// Printed with and without retargeting by positions; the goals are asserted with it.
// RealHeadsetPosesAnywhereInTheRoom does the same with real headset poses (npm iwer's), counts
// the clamps and prints the angles the poses need (docs/algorithms.md, Joint limits and
// Fidelity on real poses).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <glm/geometric.hpp>
#include <random>
#include <string>
#include <vector>

#include "pose/forward_kinematics.h"
#include "pose/joint_poses.h"
#include "rig/rig_config.h"
#include "support/assets.h"
#include "support/iwer_hand_poses.h"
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
  double walked_pinch_mm = 0.0;  // the input's directions with the rig's bone lengths
  int clamped = 0;               // angles the conversions clamped (counted)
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

// The thumb's and index's last bones (distal joint to tip) scaled by `tip_scale` about their
// distal joints: a hand with longer fingertips than the rig's (npm iwer's: 25 and 22 mm, the
// rig's 15 and 12).
void LongerTips(std::vector<JointPoseInput>* p, float tip_scale) {
  if (tip_scale == 1.0f) return;
  std::vector<glm::vec3> at(25, glm::vec3(0.0f));
  for (const auto& j : *p) at[static_cast<std::size_t>(j.index)] = j.position_m;
  for (auto& j : *p)
    if (j.index == 4 || j.index == 9)
      j.position_m = at[static_cast<std::size_t>(j.index - 1)] +
                     tip_scale * (j.position_m - at[static_cast<std::size_t>(j.index - 1)]);
}

// A pinch: the index and thumb flexed until their tips are within `gap_m` (a grid search),
// measured after LongerTips(tip_scale).
JointSample Pinch(const Rig& rig, double gap_m = 0.002, float tip_scale = 1.0f) {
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
          LongerTips(&*p, tip_scale);
          const auto pos = Positions(*p);
          const double gap = glm::distance(pos[4], pos[9]);
          if (std::fabs(gap - gap_m) < std::fabs(best_gap - gap_m)) {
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
             Figures* f, bool pinch, JointSample* converted = nullptr) {
  JointSample out;
  const Status st = conv.Convert(in, &out, &f->clamped);
  ASSERT_TRUE(st.ok()) << st.ToString();
  if (converted) *converted = out;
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
    f->walked_pinch_mm = 1e3 * glm::distance(walked[4], walked[9]);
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

// A composed pinch by a hand whose thumb and index fingertips are 1.7 times the rig's (as npm
// iwer's recorded hand): the input's bone directions walked with the rig's bones leave the pinch
// open; the contact step closes it to the input's gap, at a cost of a few millimetres at those
// two tips and little at the knuckles.
TEST(JointPoseFidelity, ComposedPinchWithLongerFingertipsCloses) {
  for (const char* side : {"right", "left"}) {
    auto loaded = LoadRig(test::RigPath(std::string("webxr-") + side + ".json"));
    HANDCAST_REQUIRE_ASSET(loaded.ok(), "WebXR hand not installed (scripts/setup.sh)");
    const Rig& rig = loaded->rig;
    auto conv = JointPoseConverter::Create(rig);
    JointPoseChecks no_contacts;
    no_contacts.close_contacts = false;
    auto open_conv = JointPoseConverter::Create(rig, no_contacts);
    ASSERT_TRUE(conv.ok() && open_conv.ok());
    JointSample pinch = Pinch(rig, 0.002, 1.7f);
    pinch.root_position_m = {0.3f, 1.1f, -0.4f};
    pinch.root_rotation = glm::angleAxis(0.7f, glm::normalize(glm::vec3(0.2f, 1.0f, 0.3f)));
    auto in = *WebXrJointPosesOf(rig, pinch);
    LongerTips(&in, 1.7f);
    Figures f, without;
    Measure(rig, *conv, in, &f, true);
    Measure(rig, *open_conv, in, &without, true);
    std::printf(
        "composed pinch, fingertips 1.7x, %s hand: input %.1f mm, rig %.1f mm (without the "
        "contact step %.1f mm); fingertips median %.1f mm, max %.1f mm; knuckle bones max %.1f "
        "deg; clamped %d\n",
        side, f.input_pinch_mm, f.rig_pinch_mm, without.rig_pinch_mm, Percentile(f.tip_mm, 0.5),
        Percentile(f.tip_mm, 1.0), Percentile(f.knuckle_deg, 1.0), f.clamped);
    EXPECT_LE(f.pinch_error_mm.front(), 5.0) << side << ": the pinch closes";
    EXPECT_GT(without.pinch_error_mm.front(), 5.0) << side << ": the test needs the contact step";
    EXPECT_LE(Percentile(f.tip_mm, 0.5), 10.0);
    EXPECT_LE(Percentile(f.tip_mm, 1.0), 15.0);
    EXPECT_LE(Percentile(f.knuckle_deg, 1.0), 5.0);
  }
}

// A pinch closing: the composed pinch above (fingertips 1.7x) reached from the flat hand, the
// angles interpolated, sampled where the input's thumb-index gap is 30, 29.5, ... mm down to
// the closest the pinch gets (1.5 mm; bisection on the interpolation). Between two samples 0.5 mm
// apart no rig tip moves more than 1 mm: the contact fades in with the gap, it does not snap.
TEST(JointPoseFidelity, ClosingPinchMovesTheTipsSmoothly) {
  for (const char* side : {"right", "left"}) {
    auto loaded = LoadRig(test::RigPath(std::string("webxr-") + side + ".json"));
    HANDCAST_REQUIRE_ASSET(loaded.ok(), "WebXR hand not installed (scripts/setup.sh)");
    const Rig& rig = loaded->rig;
    auto conv = JointPoseConverter::Create(rig);
    ASSERT_TRUE(conv.ok());
    const JointSample pinch = Pinch(rig, 0.0, 1.7f);
    auto input_at = [&](double t) {
      JointSample s = JointSample::Bind(rig.skeleton.joint_count());
      for (std::size_t j = 0; j < s.angles_rad.size(); ++j)
        s.angles_rad[j] = static_cast<float>(t) * pinch.angles_rad[j];
      s.root_position_m = {-0.2f, 1.3f, -0.45f};
      s.root_rotation = glm::angleAxis(-0.5f, glm::normalize(glm::vec3(0.1f, 1.0f, -0.2f)));
      auto in = *WebXrJointPosesOf(rig, s);
      LongerTips(&in, 1.7f);
      return in;
    };
    auto gap_at = [&](double t) {
      const auto p = Positions(input_at(t));
      return glm::distance(p[4], p[9]);
    };
    ASSERT_GT(gap_at(0.0), 0.030f);
    const double closest = gap_at(1.0);
    ASSERT_LT(closest, 0.002);
    std::vector<glm::vec3> last;
    double worst_mm = 0.0, worst_at_mm = 0.0, last_gap_out = 0.0;
    int samples = 0;
    for (double want = 0.030; want >= closest; want -= 0.0005) {
      double lo = 0.0, hi = 1.0;  // the gap falls along the interpolation
      for (int i = 0; i < 40; ++i) ((gap_at(0.5 * (lo + hi)) > want) ? lo : hi) = 0.5 * (lo + hi);
      JointSample out;
      const Status st = conv->Convert(input_at(hi), &out);
      ASSERT_TRUE(st.ok()) << st.ToString();
      const auto got = Positions(*WebXrJointPosesOf(rig, out));
      if (!last.empty())
        for (int t : kTips) {
          const double d = 1e3 * glm::distance(got[static_cast<std::size_t>(t)],
                                               last[static_cast<std::size_t>(t)]);
          if (d > worst_mm) {
            worst_mm = d;
            worst_at_mm = 1e3 * want;
          }
        }
      last = got;
      last_gap_out = 1e3 * glm::distance(got[4], got[9]);
      ++samples;
    }
    std::printf(
        "closing pinch, %s hand: %d samples 0.5 mm apart, 30 mm to %.1f mm; largest tip move "
        "between samples %.2f mm (at an input gap of %.1f mm); last rig gap %.1f mm\n",
        side, samples, 1e3 * closest, worst_mm, worst_at_mm, last_gap_out);
    EXPECT_GE(samples, 55);
    EXPECT_LE(worst_mm, 1.0) << side;
    EXPECT_LE(last_gap_out, 1e3 * closest + 5.0) << side << ": the pinch closes";
  }
}

// Real headset poses: npm iwer's Meta-recorded pinch, point and relaxed hands (a left hand; the
// right one is iwer's own mirror, support/iwer_hand_poses.h), each at four places of a
// room-sized local-floor space, through JointPoseConverter (what the server runs for every
// `joint_poses` sample, sample_source.h). The bone-length difference (iwer's hand is not the
// rig's: its index tip bone is 22 mm, the rig's 12) is removed as in Measure: the input's bone
// directions are walked with the rig's bone lengths from the rig's knuckles, and the fingertips
// are compared with that; the knuckle bones are compared by direction. The pinch gap: the rig's
// thumb-index tip gap against the input's (as given, and walked with the rig's lengths).
struct Place {
  glm::vec3 at;
  glm::quat turn;
};
std::vector<Place> RoomPlaces() {
  return {
      {{0.15f, 1.25f, -0.35f}, glm::quat(1.0f, 0.0f, 0.0f, 0.0f)},
      {{-0.4f, 1.0f, -0.6f}, glm::angleAxis(0.9f, glm::normalize(glm::vec3(0.3f, 1.0f, 0.2f)))},
      {{2.0f, 1.5f, 3.0f}, glm::angleAxis(2.6f, glm::vec3(0.0f, 1.0f, 0.0f))},
      {{-1.2f, 0.8f, 1.5f}, glm::angleAxis(-1.2f, glm::normalize(glm::vec3(1.0f, 0.4f, -0.3f)))}};
}

// The rig with every limit open: the angles a pose needs.
Rig Unlimited(const Rig& rig) {
  Rig r = rig;
  for (JointLimitsDeg& l : r.limits) l = JointLimitsDeg{};
  return r;
}

struct Needed {  // per rig joint and axis, the range of angles the poses need (degrees)
  std::vector<glm::vec3> lo, hi;
  void Add(const JointSample& s) {
    if (lo.empty()) {
      lo.assign(s.angles_rad.size(), glm::vec3(1e9f));
      hi.assign(s.angles_rad.size(), glm::vec3(-1e9f));
    }
    for (std::size_t j = 0; j < s.angles_rad.size(); ++j) {
      lo[j] = glm::min(lo[j], glm::degrees(s.angles_rad[j]));
      hi[j] = glm::max(hi[j], glm::degrees(s.angles_rad[j]));
    }
  }
};

TEST(JointPoseFidelity, RealHeadsetPosesAnywhereInTheRoom) {
  for (const char* side : {"right", "left"}) {
    auto loaded = LoadRig(test::RigPath(std::string("webxr-") + side + ".json"));
    HANDCAST_REQUIRE_ASSET(loaded.ok(), "WebXR hand not installed (scripts/setup.sh)");
    HANDCAST_REQUIRE_ASSET(test::IwerHandPosePath("pinch"),
                           "npm iwer not installed (scripts/setup.sh)");
    const Rig& rig = loaded->rig;
    const Rig open = Unlimited(rig);
    auto conv = JointPoseConverter::Create(rig);
    auto open_conv = JointPoseConverter::Create(open);
    ASSERT_TRUE(conv.ok() && open_conv.ok());
    Needed needed;
    Figures all;
    for (const char* name : test::kIwerPoseNames) {
      auto pose = test::IwerHandPose(name, std::string(side) == "right");
      ASSERT_TRUE(pose.has_value()) << test::IwerHandPosePath(name);
      ASSERT_EQ(pose->size(), 25u);
      Figures f;
      double worst_silent_deg = 0.0;
      int at_limit = 0;  // angles of the rig's samples that sit on a limit
      for (const Place& place : RoomPlaces()) {
        const auto in = test::Placed(*pose, place.at, place.turn);
        JointSample got, unlimited;
        const int before = f.clamped;
        Measure(rig, *conv, in, &f, true, &got);
        Figures ignored;
        Measure(open, *open_conv, in, &ignored, false, &unlimited);
        EXPECT_EQ(ignored.clamped, 0);
        needed.Add(unlimited);
        for (std::size_t j = 0; j < got.angles_rad.size(); ++j)
          for (int k = 0; k < 3; ++k) {
            const double deg = glm::degrees(static_cast<double>(got.angles_rad[j][k]));
            if (std::fabs(deg - rig.limits[j].min[k]) < 2e-5 ||
                std::fabs(deg - rig.limits[j].max[k]) < 2e-5)
              ++at_limit;
          }
        // Without a counted clamp, the rig's angles are the ones the pose needs.
        if (f.clamped == before)
          for (std::size_t j = 0; j < got.angles_rad.size(); ++j) {
            const glm::vec3 d = glm::abs(got.angles_rad[j] - unlimited.angles_rad[j]);
            worst_silent_deg = std::max(
                worst_silent_deg, static_cast<double>(glm::degrees(std::max({d.x, d.y, d.z}))));
          }
      }
      const double med = Percentile(f.tip_mm, 0.5), p95 = Percentile(f.tip_mm, 0.95),
                   k95 = Percentile(f.knuckle_deg, 0.95);
      std::printf(
          "iwer %-7s %-5s hand (4 places): fingertips median %.1f mm, p95 %.1f mm; knuckle bones "
          "p95 %.1f deg; thumb-index gap: input %.1f mm, input with the rig's bones %.1f mm, rig "
          "%.1f mm; clamped %d (%d per sample)\n",
          name, side, med, p95, k95, f.input_pinch_mm, f.walked_pinch_mm, f.rig_pinch_mm, f.clamped,
          f.clamped / 4);
      EXPECT_LE(med, 10.0) << name << " " << side;
      EXPECT_LE(p95, 15.0) << name << " " << side;
      EXPECT_LE(k95, 5.0) << name << " " << side;
      if (std::string(name) == "pinch") {
        // Why the rig's pinch stays open: its thumb and index bones are not the input's.
        const auto want = Positions(*pose);
        const auto bind =
            Positions(*WebXrJointPosesOf(rig, JointSample::Bind(rig.skeleton.joint_count())));
        std::printf("  thumb and index bones, input / rig, mm:");
        for (int b : {2, 3, 4, 6, 7, 8, 9})
          std::printf(" %.0f/%.0f",
                      1e3 * glm::distance(want[static_cast<std::size_t>(b)],
                                          want[static_cast<std::size_t>(Parent(b))]),
                      1e3 * glm::distance(bind[static_cast<std::size_t>(b)],
                                          bind[static_cast<std::size_t>(Parent(b))]));
        std::printf("\n");
        // The contact step closes it: within 5 mm of the input's gap at every place.
        ASSERT_EQ(f.pinch_error_mm.size(), RoomPlaces().size());
        for (double e : f.pinch_error_mm)
          EXPECT_LE(e, 5.0) << side << ": the pinch closes (input " << f.input_pinch_mm
                            << " mm, rig " << f.rig_pinch_mm << " mm)";
        // Without it the rig's bones leave it open (what the contact step is for).
        JointPoseChecks no_contacts;
        no_contacts.close_contacts = false;
        auto open_pinch = JointPoseConverter::Create(rig, no_contacts);
        ASSERT_TRUE(open_pinch.ok());
        Figures without;
        Measure(rig, *open_pinch, test::Placed(*pose, RoomPlaces()[0].at, RoomPlaces()[0].turn),
                &without, true);
        std::printf("  without the contact step: rig %.1f mm\n", without.rig_pinch_mm);
        EXPECT_GT(without.pinch_error_mm.front(), 5.0);
      }
      // Zero silent clamps: every angle on a limit was counted, and every count is one.
      EXPECT_EQ(f.clamped, at_limit) << name << " " << side;
      EXPECT_LT(worst_silent_deg, 1e-3) << name << " " << side << ": a silent clamp";
      all.tip_mm.insert(all.tip_mm.end(), f.tip_mm.begin(), f.tip_mm.end());
      all.knuckle_deg.insert(all.knuckle_deg.end(), f.knuckle_deg.begin(), f.knuckle_deg.end());
    }
    std::printf(
        "iwer, all poses, %s hand: fingertips median %.1f mm, p95 %.1f mm; knuckle p95 %.1f deg\n",
        side, Percentile(all.tip_mm, 0.5), Percentile(all.tip_mm, 0.95),
        Percentile(all.knuckle_deg, 0.95));
    std::printf("angles the iwer poses need (%s rig, limits open), degrees [min, max]:\n", side);
    for (std::size_t j = 0; j < needed.lo.size(); ++j)
      std::printf("  %-34s flex [%6.1f, %6.1f]  abduction [%6.1f, %6.1f]  twist [%6.1f, %6.1f]\n",
                  rig.skeleton.names[j].c_str(), needed.lo[j].x, needed.hi[j].x, needed.lo[j].y,
                  needed.hi[j].y, needed.lo[j].z, needed.hi[j].z);
  }
}

}  // namespace
}  // namespace handcast
