// Leap frames and joint poses drive a rig without finger metacarpals (issue 13: most production
// hand rigs have none), retargeted by bone directions: the WebXR right hand with its four finger
// metacarpals removed (tests/support/gltf_rewrite.h: children re-parented to the wrist, weights
// moved to it), with the WebXR rig's limits given by role.
//
//   fidelity     the FK-posed bones of the output against the input's bones (the Leap
//                recording of npm leapjs-plugins, the shared ones where present, npm iwer's
//                headset poses), per bone kind: median and p95, printed, beside the same
//                figures for the full WebXR rig;
//   flexion      a hand closing step by step (the full WebXR rig's own poses, as Leap hands and
//                as joint poses) moves every fingertip of the rig toward the palm;
//   names        a Mixamo-named rig, with or without role-less carpal joints, gives the same
//                samples by role as the WebXR-named one.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <glm/geometric.hpp>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "pose/forward_kinematics.h"
#include "pose/joint_poses.h"
#include "rig/gltf_loader.h"
#include "rig/rig_config.h"
#include "source/leap_to_angles.h"
#include "support/assets.h"
#include "support/gltf_rewrite.h"
#include "support/iwer_hand_poses.h"
#include "unit/source/leap_hands.h"
#include "unit/source/test_paths.h"

namespace handcast {
namespace {

using test::Pose;
using test::Position;

const char* const kFingers[4] = {"index-finger", "middle-finger", "ring-finger", "pinky-finger"};
const char* const kMixamoFingers[4] = {"Index", "Middle", "Ring", "Pinky"};

std::vector<std::string> FingerMetacarpals() {
  std::vector<std::string> out;
  for (const char* f : kFingers) out.push_back(std::string(f) + "-metacarpal");
  return out;
}

// WebXR names to Mixamo's; `carpals`: the finger metacarpals named so that they play no role
// (mixamorig:RightPalmCarpal0..3), else left out.
std::map<std::string, std::string> Mixamo(bool carpals) {
  std::map<std::string, std::string> m = {{"wrist", "mixamorig:RightHand"}};
  for (int i = 0; i < 4; ++i) {
    const std::string w = std::string(kFingers[i]) + "-";
    const std::string r = std::string("mixamorig:RightHand") + kMixamoFingers[i];
    if (carpals) m[w + "metacarpal"] = "mixamorig:RightPalmCarpal" + std::to_string(i);
    m[w + "phalanx-proximal"] = r + "1";
    m[w + "phalanx-intermediate"] = r + "2";
    m[w + "phalanx-distal"] = r + "3";
    m[w + "tip"] = r + "4";
  }
  m["thumb-metacarpal"] = "mixamorig:RightHandThumb1";
  m["thumb-phalanx-proximal"] = "mixamorig:RightHandThumb2";
  m["thumb-phalanx-distal"] = "mixamorig:RightHandThumb3";
  m["thumb-tip"] = "mixamorig:RightHandThumb4";
  return m;
}

// The joint's WebXR role (its name for a WebXR-named rig), or "".
std::string RoleOf(const Skeleton& sk, int j) {
  const auto ju = static_cast<std::size_t>(j);
  if (ju < sk.roles.size() && !sk.roles[ju].empty()) return sk.roles[ju];
  return IsWebXrJointName(sk.names[ju]) ? sk.names[ju] : "";
}

const Rig* Reference() {
  static const StatusOr<LoadedRig> rig = LoadRig(test::RigPath("webxr-right.json"));
  return rig.ok() ? &rig->rig : nullptr;
}

// The WebXR right hand rewritten (its joints chained, `remove` removed, renamed by `rename`),
// with the limits and axes of configs/rigs/webxr-right.json given by role.
std::unique_ptr<Rig> RewrittenRig(const std::vector<std::string>& remove,
                                  const std::map<std::string, std::string>& rename,
                                  const std::string& label) {
  const Rig* reference = Reference();
  tinygltf::Model model;
  if (!reference || !test::LoadGltfModel(test::kWebXrRightGlb, &model)) return nullptr;
  test::ChainWebXrJoints(model);
  test::RemoveJoints(model, remove);
  auto rig = LoadGltfRigFromMemory(
      test::Rewritten(model, 1.0, glm::dvec3(0.0), glm::dquat(1, 0, 0, 0), 1.0, rename), label,
      {JointNaming::kNodes});
  EXPECT_TRUE(rig.ok()) << rig.status().ToString();
  if (!rig.ok()) return nullptr;
  auto out = std::make_unique<Rig>(std::move(rig).value());
  out->SetAxesForEveryJoint(reference->axes);
  const Skeleton& sk = out->skeleton;
  for (int j = 0; j < sk.joint_count(); ++j) {
    const int r = reference->skeleton.Find(RoleOf(sk, j));
    if (r >= 0)
      out->limits[static_cast<std::size_t>(j)] = reference->limits[static_cast<std::size_t>(r)];
  }
  return out;
}

const Rig* NoMetacarpals() {
  static const std::unique_ptr<Rig> rig =
      RewrittenRig(FingerMetacarpals(), {}, "no-metacarpals.glb");
  return rig.get();
}

#define REQUIRE_RIGS()                                                                     \
  HANDCAST_REQUIRE_ASSET(Reference() && NoMetacarpals(),                                   \
                         test::kWebXrRightGlb << " or webxr-right.json not loadable (run " \
                                                 "scripts/setup.sh)")

double AngleDeg(const glm::dvec3& a, const glm::dvec3& b) {
  return glm::degrees(
      std::acos(std::clamp(glm::dot(glm::normalize(a), glm::normalize(b)), -1.0, 1.0)));
}

// The bone kind a joint's role is measured under ("" for none).
std::string KindOf(const std::string& role) {
  if (role == "thumb-metacarpal") return "thumb metacarpal";
  for (const char* k : {"proximal", "intermediate", "distal"})
    if (role.ends_with(std::string("phalanx-") + k)) return k;
  return "";
}

struct KindStats {
  std::map<std::string, std::vector<double>> errors;  // per kind, degrees

  void Add(const std::string& kind, double deg) {
    if (!kind.empty()) errors[kind].push_back(deg);
  }
  static double Percentile(std::vector<double> v, double q) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
  }
  // Prints median and p95 per kind and checks them.
  void Report(const char* label, double median_max, double p95_max) const {
    for (const auto& [kind, v] : errors) {
      const double med = Percentile(v, 0.5), p95 = Percentile(v, 0.95);
      std::printf("[ fidelity ] %-34s %-16s %5zu bones: median %.3f, p95 %.3f, max %.3f deg\n",
                  label, kind.c_str(), v.size(), med, p95, Percentile(v, 1.0));
      EXPECT_LT(med, median_max) << label << " " << kind;
      EXPECT_LT(p95, p95_max) << label << " " << kind;
    }
  }
};

// The child of `j` in the skeleton (finger joints have one).
int ChildOf(const Skeleton& sk, int j) {
  for (int c = 0; c < sk.joint_count(); ++c)
    if (sk.parents[static_cast<std::size_t>(c)] == j) return c;
  return -1;
}

// The angle between each FK-posed bone of `s` and its Leap bone, per kind.
void AddLeapErrors(const Rig& rig, const LeapToAngles& conv, const LeapHand& hand,
                   const JointSample& s, KindStats* stats) {
  const Skeleton& sk = rig.skeleton;
  const auto posed = Pose(rig, s);
  for (int j = 0; j < sk.joint_count(); ++j) {
    const auto leap = conv.LeapBoneDirection(hand, j);
    if (!leap) continue;
    const glm::dvec3 bone(Position(posed, ChildOf(sk, j)) - Position(posed, j));
    stats->Add(KindOf(RoleOf(sk, j)), AngleDeg(bone, glm::dvec3(*leap)));
  }
}

// A fingertip's distance to the palm centre (the middle of the middle finger's metacarpal bone
// for the full rig; two thirds from the wrist to that finger's knuckle without it; both at the
// same place in the WebXR hand).
double TipToPalmM(const Rig& rig, const std::vector<glm::mat4>& posed, const std::string& tip) {
  const Skeleton& sk = rig.skeleton;
  const glm::dvec3 wrist(Position(posed, sk.Find("wrist")));
  const glm::dvec3 knuckle(Position(posed, sk.Find("middle-finger-phalanx-proximal")));
  const glm::dvec3 palm = wrist + (2.0 / 3.0) * (knuckle - wrist);
  return glm::distance(glm::dvec3(Position(posed, sk.Find(tip))), palm);
}

// The full rig closing its hand: every finger joint (the metacarpals too, a little) flexed by
// `step` of the way toward a fist.
JointSample Closing(const Rig& rig, double step) {
  JointSample s = JointSample::Bind(rig.skeleton.joint_count());
  for (int j = 0; j < rig.skeleton.joint_count(); ++j) {
    const std::string& n = rig.skeleton.names[static_cast<std::size_t>(j)];
    double flex = 0.0;
    if (n.ends_with("finger-metacarpal")) flex = 10.0;
    if (n.ends_with("phalanx-proximal")) flex = n.starts_with("thumb") ? 30.0 : 70.0;
    if (n.ends_with("phalanx-intermediate")) flex = 80.0;
    if (n.ends_with("phalanx-distal")) flex = 40.0;
    if (n == "thumb-metacarpal") flex = 20.0;
    s.angles_rad[static_cast<std::size_t>(j)].x = static_cast<float>(glm::radians(flex * step));
  }
  s.root_rotation = glm::angleAxis(0.6f, glm::normalize(glm::vec3(0.3f, 1.0f, -0.2f)));
  s.root_position_m = {0.05f, 0.1f, -0.3f};
  return s;
}

const char* const kTips[5] = {"thumb-tip", "index-finger-tip", "middle-finger-tip",
                              "ring-finger-tip", "pinky-finger-tip"};

TEST(Retarget, LeapToARigWithoutMetacarpalsFollowsTheLeapBones) {
  REQUIRE_RIGS();
  HANDCAST_REQUIRE_ASSET(test::FingerTapPath(), "finger-tap not installed (scripts/setup.sh)");
  const Rig& rig = *NoMetacarpals();
  for (const std::string& m : FingerMetacarpals()) ASSERT_LT(rig.skeleton.Find(m), 0) << m;
  auto conv = LeapToAngles::Create(rig);
  ASSERT_TRUE(conv.ok()) << conv.status().ToString();
  auto full = LeapToAngles::Create(*Reference());
  ASSERT_TRUE(full.ok());
  auto rec = LoadLeapRecording(test::FingerTapPath());
  ASSERT_TRUE(rec.ok()) << rec.status().ToString();
  LeapConversionReport report, full_report;
  auto samples = ConvertLeapFrames(*rec, *conv, &report);
  ASSERT_TRUE(ConvertLeapFrames(*rec, *full, &full_report).ok());
  ASSERT_TRUE(samples.ok()) << samples.status().ToString();
  EXPECT_EQ(report.converted, 89);
  KindStats stats, full_stats;
  std::size_t next = 0;
  const Skeleton& sk = rig.skeleton;
  // Per fingertip and frame, its distance to the palm: Leap's (to palmPosition) and the rig's.
  std::map<std::string, std::vector<std::pair<double, double>>> reach;
  const DeviceToRig d2r;
  for (const LeapFrame& f : rec->frames) {
    const LeapHand* hand = f.FindHand(conv->hand_type());
    if (!hand) continue;
    const JointSample& s = (*samples)[next++];
    const auto posed = Pose(rig, s);
    for (int k = 0; k < 5; ++k) {
      const LeapFinger& finger = hand->fingers[static_cast<std::size_t>(k)];
      if (!finger.present) continue;
      reach[kTips[k]].emplace_back(
          glm::distance(d2r.Point(finger.joints_m[kLeapTip]), d2r.Point(hand->palm_position_m)),
          TipToPalmM(rig, posed, kTips[k]));
    }
    AddLeapErrors(rig, *conv, *hand, s, &stats);
    // The same measure on the full WebXR rig, for comparison.
    auto fs = full->Convert(*hand, f.t_s);
    ASSERT_TRUE(fs.ok());
    AddLeapErrors(*Reference(), *full, *hand, *fs, &full_stats);
  }
  std::printf("[ fidelity ] finger-tap, %d samples, %d angles clamped (WebXR rig: %d)\n",
              report.converted, report.clamped, full_report.clamped);
  stats.Report("Leap -> no finger metacarpals", 1.0, 3.0);
  full_stats.Report("Leap -> WebXR rig (all joints)", 1.0, 3.0);
  ASSERT_EQ(stats.errors.size(), 4u);  // thumb metacarpal, proximal, intermediate, distal
  // Where the recording's fingers flex (a fingertip's reach to the palm changes by 5 mm or
  // more), the rig's fingertip comes toward the palm with it: nearer by 4 mm or more in the frame
  // where Leap's is nearest than where it is farthest, and correlated frame by frame.
  int flexing = 0;
  for (const auto& [tip, v] : reach) {
    const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
    std::printf("  %-17s reach to the palm: Leap %.1f..%.1f mm, rig %.1f..%.1f mm\n", tip.c_str(),
                1e3 * lo->first, 1e3 * hi->first, 1e3 * lo->second, 1e3 * hi->second);
    // The thumb swings about a base far from the palm centre: its reach depends on the hand's
    // proportions (Leap's and the rig's differ) more than on its flexion; its bones are exact
    // above, and it closes toward the palm in the closing-hand test below.
    if (hi->first - lo->first < 0.005 || tip == "thumb-tip") continue;
    ++flexing;
    EXPECT_LT(lo->second, hi->second - 0.004) << tip;
    // And frame by frame they move together (correlation of the two reaches).
    double ml = 0.0, mr = 0.0;
    for (const auto& [leap, own] : v)
      ml += leap / static_cast<double>(v.size()), mr += own / static_cast<double>(v.size());
    double sll = 0.0, srr = 0.0, slr = 0.0;
    for (const auto& [leap, own] : v) {
      sll += (leap - ml) * (leap - ml);
      srr += (own - mr) * (own - mr);
      slr += (leap - ml) * (own - mr);
    }
    const double r = slr / std::sqrt(sll * srr);
    std::printf("  %-17s correlation of the reaches %.3f\n", tip.c_str(), r);
    EXPECT_GT(r, 0.9) << tip;
  }
  EXPECT_GE(flexing, 3) << "finger-tap flexes its fingers";

  // The root puts the rig's palm centre (two thirds from the wrist to the middle knuckle) on
  // palmPosition, and the wrist frame is Leap's palm frame.
  const LeapHand& hand = rec->frames[40].hands[0];
  JointSample root_only = JointSample::Bind(sk.joint_count());
  root_only.root_position_m = (*samples)[40].root_position_m;
  root_only.root_rotation = (*samples)[40].root_rotation;
  const auto moved = Pose(rig, root_only);
  const glm::vec3 wrist = Position(moved, sk.Find("wrist")),
                  knuckle = Position(moved, sk.Find("middle-finger-phalanx-proximal"));
  EXPECT_LT(
      glm::distance(wrist + (2.0f / 3.0f) * (knuckle - wrist), d2r.Point(hand.palm_position_m)),
      1e-5f);
  // The full rig's palm centre is there too, within a few millimetres.
  auto fs = full->Convert(hand, 0.0);
  ASSERT_TRUE(fs.ok());
  EXPECT_LT(glm::distance(fs->root_position_m, (*samples)[40].root_position_m), 0.005f);
}

TEST(Retarget, AClosingLeapHandMovesEveryFingertipOfARigWithoutMetacarpalsTowardThePalm) {
  REQUIRE_RIGS();
  const Rig& full = *Reference();
  const Rig& rig = *NoMetacarpals();
  auto conv = LeapToAngles::Create(rig);
  ASSERT_TRUE(conv.ok()) << conv.status().ToString();
  std::map<std::string, double> last, open;
  KindStats stats;
  for (int i = 0; i <= 10; ++i) {
    const JointSample truth = Closing(full, i / 10.0);
    const auto input = Pose(full, truth);
    const LeapHand hand = test::HandFromRig(full, input, LeapHandType::kRight);
    int clamped = 0;
    auto s = conv->Convert(hand, 0.0, &clamped);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    const auto posed = Pose(rig, *s);
    AddLeapErrors(rig, *conv, hand, *s, &stats);
    for (const char* tip : kTips) {
      const double d = TipToPalmM(rig, posed, tip);
      if (i == 0) open[tip] = d;
      if (i > 0) {
        EXPECT_LT(d, last[tip] - 1e-4) << tip << " at step " << i;
      }
      if (i == 10)
        std::printf("  %-17s to the palm: %.1f mm open, %.1f mm closed (input %.1f mm)\n", tip,
                    1e3 * open[tip], 1e3 * d, 1e3 * TipToPalmM(full, input, tip));
      last[tip] = d;
    }
  }
  stats.Report("Leap closing hand -> no metacarpals", 0.5, 2.0);
}

TEST(Retarget, SharedRecordingsOnARigWithoutMetacarpals) {
  REQUIRE_RIGS();
  HANDCAST_OPTIONAL_SHARED_DATA(test::SharedRecording(""),
                                test::SharedRecording("")
                                    << " is absent (it is only on developers' machines)");
  auto conv = LeapToAngles::Create(*NoMetacarpals());
  auto full = LeapToAngles::Create(*Reference());
  ASSERT_TRUE(conv.ok() && full.ok());
  for (const char* file :
       {"grab.json.lz", "pinch-57fps.json.lz", "HandSplay-110fps.json.lz", "Waiting-110fps.json.lz",
        "three-claps.json.lz", "confidence2-49fps.json.lz"}) {
    SCOPED_TRACE(file);
    auto rec = LoadLeapRecording(test::SharedRecording(file));
    ASSERT_TRUE(rec.ok()) << rec.status().ToString();
    KindStats stats, full_stats;
    for (const LeapFrame& f : rec->frames) {
      const LeapHand* hand = f.FindHand(LeapHandType::kRight);
      if (!hand) continue;
      auto s = conv->Convert(*hand, f.t_s);
      auto fs = full->Convert(*hand, f.t_s);
      ASSERT_TRUE(s.ok() && fs.ok());
      AddLeapErrors(*NoMetacarpals(), *conv, *hand, *s, &stats);
      AddLeapErrors(*Reference(), *full, *hand, *fs, &full_stats);
    }
    const std::string name = std::string(file).substr(0, std::string(file).find('.'));
    stats.Report((name + " -> no metacarpals").c_str(), 1.0, 3.0);
    full_stats.Report((name + " -> WebXR rig").c_str(), 1.0, 3.0);
  }
}

// The bone of each rig joint that plays a WebXR joint with a child, against the input's bone
// (child position - joint position), per kind.
void AddJointPoseErrors(const Rig& rig, const std::vector<JointPoseInput>& in, const JointSample& s,
                        KindStats* stats) {
  const Skeleton& sk = rig.skeleton;
  const auto posed = Pose(rig, s);
  std::vector<glm::dvec3> at(25);
  for (const JointPoseInput& p : in) at[static_cast<std::size_t>(p.index)] = p.position_m;
  const auto names = WebXrJointNames();
  for (int i = 0; i < 25; ++i) {
    const std::string name(names[static_cast<std::size_t>(i)]);
    const std::string kind = KindOf(name);
    if (kind.empty()) continue;  // (a kind's joint has a child: the next joint)
    const int j = sk.Find(name), c = sk.Find(names[static_cast<std::size_t>(i + 1)]);
    if (j < 0 || c < 0) continue;
    stats->Add(kind,
               AngleDeg(glm::dvec3(Position(posed, c) - Position(posed, j)),
                        at[static_cast<std::size_t>(i + 1)] - at[static_cast<std::size_t>(i)]));
  }
}

TEST(Retarget, JointPosesToARigWithoutMetacarpalsFollowTheInputsBones) {
  REQUIRE_RIGS();
  HANDCAST_REQUIRE_ASSET(test::IwerHandPosePath("pinch"),
                         "npm iwer not installed (scripts/setup.sh)");
  const Rig& rig = *NoMetacarpals();
  auto conv = JointPoseConverter::Create(rig);
  ASSERT_TRUE(conv.ok()) << conv.status().ToString();
  JointPoseChecks no_contacts;
  no_contacts.close_contacts = false;
  auto bones_only = JointPoseConverter::Create(rig, no_contacts);
  ASSERT_TRUE(bones_only.ok());
  auto full = JointPoseConverter::Create(*Reference());
  ASSERT_TRUE(full.ok());
  KindStats stats, stats_bones_only, full_stats;
  int clamped = 0, full_clamped = 0;
  const glm::vec3 places[] = {{0.15f, 1.25f, -0.35f}, {2.0f, 1.5f, -3.0f}, {-1.0f, 0.8f, 0.5f}};
  for (const char* name : test::kIwerPoseNames) {
    auto pose = test::IwerHandPose(name, true);
    ASSERT_TRUE(pose.has_value()) << test::IwerHandPosePath(name);
    for (int p = 0; p < 3; ++p) {
      const auto in = test::Placed(
          *pose, places[p], glm::angleAxis(0.7f * p, glm::normalize(glm::vec3(0.2f, 1.0f, 0.1f))));
      JointSample s, b, f;
      ASSERT_TRUE(conv->Convert(in, &s, &clamped).ok()) << name;
      ASSERT_TRUE(bones_only->Convert(in, &b).ok()) << name;
      ASSERT_TRUE(full->Convert(in, &f, &full_clamped).ok()) << name;
      AddJointPoseErrors(rig, in, s, &stats);
      AddJointPoseErrors(rig, in, b, &stats_bones_only);
      AddJointPoseErrors(*Reference(), in, f, &full_stats);
    }
  }
  std::printf(
      "[ fidelity ] iwer pinch, point, relaxed at 3 places: %d angles clamped (WebXR rig: %d)\n",
      clamped, full_clamped);
  // Bone directions alone (no contact step): what the retargeting itself reproduces.
  stats_bones_only.Report("joint poses -> no metacarpals, bones", 1.0, 3.0);
  // The contact step then bends the thumb and index off their bones until the rig's pinch
  // closes as the input's (by design: tips, not bones, are what a pinch needs), as on the full
  // rig.
  stats.Report("joint poses -> no metacarpals", 1.0, 15.0);
  full_stats.Report("joint poses -> WebXR rig (all joints)", 1.0, 15.0);
  ASSERT_EQ(stats.errors.size(), 4u);
}

TEST(Retarget, ClosingJointPosesMoveEveryFingertipOfARigWithoutMetacarpalsTowardThePalm) {
  REQUIRE_RIGS();
  const Rig& full = *Reference();
  const Rig& rig = *NoMetacarpals();
  auto conv = JointPoseConverter::Create(rig);
  ASSERT_TRUE(conv.ok()) << conv.status().ToString();
  std::map<std::string, double> last;
  KindStats stats;
  for (int i = 0; i <= 10; ++i) {
    auto in = WebXrJointPosesOf(full, Closing(full, i / 10.0));
    ASSERT_TRUE(in.ok());
    JointSample s;
    const Status st = conv->Convert(*in, &s);
    ASSERT_TRUE(st.ok()) << st.ToString();
    AddJointPoseErrors(rig, *in, s, &stats);
    const auto posed = Pose(rig, s);
    for (const char* tip : kTips) {
      const double d = TipToPalmM(rig, posed, tip);
      if (i > 0) {
        EXPECT_LT(d, last[tip] - 1e-4) << tip << " at step " << i;
      }
      last[tip] = d;
    }
  }
  stats.Report("joint poses closing -> no metacarpals", 0.5, 2.0);
}

TEST(Retarget, TheHandednessCheckWorksWithoutMetacarpals) {
  REQUIRE_RIGS();
  HANDCAST_REQUIRE_ASSET(test::IwerHandPosePath("pinch"),
                         "npm iwer not installed (scripts/setup.sh)");
  auto conv = JointPoseConverter::Create(*NoMetacarpals());
  ASSERT_TRUE(conv.ok());
  auto left = test::IwerHandPose("relaxed", false);
  ASSERT_TRUE(left.has_value());
  JointSample s;
  const Status st = conv->Convert(*left, &s);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("a left hand"), std::string::npos) << st.message();
}

TEST(Retarget, MixamoNamesGiveTheSameLeapSamplesAsWebXrNames) {
  REQUIRE_RIGS();
  HANDCAST_REQUIRE_ASSET(test::FingerTapPath(), "finger-tap not installed (scripts/setup.sh)");
  const Rig& webxr = *NoMetacarpals();
  // A Mixamo hand (no metacarpals), and one with role-less carpal joints between the wrist and
  // the fingers (kept at rest).
  const auto mixamo = RewrittenRig(FingerMetacarpals(), Mixamo(false), "mixamo.glb");
  const auto carpals = RewrittenRig({}, Mixamo(true), "mixamo-carpals.glb");
  ASSERT_TRUE(mixamo && carpals);
  auto rec = LoadLeapRecording(test::FingerTapPath());
  ASSERT_TRUE(rec.ok());
  auto want = ConvertLeapFrames(*rec, *LeapToAngles::Create(webxr));
  ASSERT_TRUE(want.ok());
  for (const Rig* rig : {mixamo.get(), carpals.get()}) {
    SCOPED_TRACE(rig->source);
    const Skeleton& sk = rig->skeleton;
    EXPECT_LT(sk.Find("index-finger-metacarpal"), 0);
    auto conv = LeapToAngles::Create(*rig);
    ASSERT_TRUE(conv.ok()) << conv.status().ToString();
    auto got = ConvertLeapFrames(*rec, *conv);
    ASSERT_TRUE(got.ok()) << got.status().ToString();
    ASSERT_EQ(got->size(), want->size());
    double worst = 0.0;
    for (std::size_t k = 0; k < got->size(); ++k) {
      const JointSample &g = (*got)[k], &w = (*want)[k];
      EXPECT_LT(glm::distance(g.root_position_m, w.root_position_m), 1e-6f);
      EXPECT_GT(std::fabs(glm::dot(g.root_rotation, w.root_rotation)), 1.0f - 1e-6f);
      for (int j = 0; j < sk.joint_count(); ++j) {
        const std::string role = RoleOf(sk, j);
        const int wj = role.empty() ? -1 : webxr.skeleton.Find(role);
        const glm::vec3 a = g.angles_rad[static_cast<std::size_t>(j)];
        const glm::vec3 b =
            wj >= 0 ? w.angles_rad[static_cast<std::size_t>(wj)] : glm::vec3(0.0f);  // at rest
        worst = std::max(worst, static_cast<double>(glm::length(a - b)));
      }
    }
    EXPECT_LT(glm::degrees(worst), 1e-3) << "the same angles by role";
  }
}

}  // namespace
}  // namespace handcast
