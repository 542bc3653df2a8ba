#include "deform/deform_plan.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <glm/geometric.hpp>
#include <span>

#include "deform/rig_setup.h"
#include "rig/rig_config.h"
#include "support/allocation_counter.h"
#include "support/assets.h"

namespace handcast {
namespace {

struct Setup {
  LoadedRig loaded;
  RigStageConfig stages;
  SkinWeights weights;
};

std::unique_ptr<Setup> Load(const std::string& rig_json) {
  auto loaded = LoadRig(std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/" + rig_json);
  if (!loaded.ok()) return nullptr;
  auto s = std::make_unique<Setup>();
  s->loaded = std::move(loaded).value();
  auto stages = ReadRigStageConfig(s->loaded.config);
  EXPECT_TRUE(stages.ok()) << stages.status().ToString();
  if (!stages.ok()) return nullptr;
  s->stages = std::move(stages).value();
  auto w = ResolveSkinWeights(s->loaded.rig, s->loaded.rig.default_weights, s->stages.heat, "");
  EXPECT_TRUE(w.ok()) << w.status().ToString();
  if (!w.ok()) return nullptr;
  s->weights = std::move(w).value();
  return s;
}

std::unique_ptr<DeformPlan> Plan(const Setup& s, int level, bool wrinkles,
                                 bool stretch_map = false) {
  DeformOptions o;
  o.subdiv_level = level;
  o.wrinkles = wrinkles;
  o.stretch_map = stretch_map;
  o.wrinkle = s.stages.wrinkle;
  auto plan =
      DeformPlan::Create(s.loaded.rig, s.weights, s.stages.curves ? &*s.stages.curves : nullptr, o);
  EXPECT_TRUE(plan.ok()) << plan.status().ToString();
  return plan.ok() ? std::move(plan).value() : nullptr;
}

JointSample Flexed(const Rig& rig, const char* joint, float deg) {
  JointSample s = JointSample::Bind(rig.skeleton.joint_count());
  s.angles_rad[static_cast<std::size_t>(rig.skeleton.Find(joint))].x = glm::radians(deg);
  return s;
}

TEST(DeformPlan, LevelZeroWithoutWrinklesIsPlainSkinningInAssetOrder) {
  auto s = Load("webxr-right.json");
  HANDCAST_REQUIRE_ASSET(s, "WebXR hand not installed");
  auto plan = Plan(*s, 0, false);
  ASSERT_TRUE(plan);
  DeformFrame f = DeformFrame::For(*plan);
  const JointSample sample = Flexed(s->loaded.rig, "index-finger-phalanx-proximal", 70.0f);
  ASSERT_TRUE(RunDeform(*plan, sample, f).ok());
  ASSERT_EQ(f.out_positions_m.size(), 1360u);
  // Against the skinning job run directly.
  std::vector<glm::vec3> p(1360), n(1360);
  std::vector<float> scratch(SkinningJob::ScratchFloats(25));
  SkinningJob job;
  job.skin_transforms = f.skin_transforms;
  job.joint_scratch = scratch;
  job.joints = s->weights.joints;
  job.weights = s->weights.weights;
  job.in_positions = s->loaded.rig.mesh.positions_m;
  job.in_normals = s->loaded.rig.mesh.normals;
  job.out_positions = p;
  job.out_normals = n;
  ASSERT_TRUE(job.Validate().ok());
  job.Run();
  for (std::size_t v = 0; v < p.size(); ++v) {
    ASSERT_EQ(f.out_positions_m[v], p[v]) << v;
    ASSERT_EQ(f.out_normals[v], n[v]) << v;
  }
}

TEST(DeformPlan, BindPoseWithWrinklesIsTheRefinedRestSurfaceExactly) {
  auto s = Load("finger.json");
  ASSERT_TRUE(s);
  for (int level : {0, 1, 2}) {
    auto plan = Plan(*s, level, true, true);
    ASSERT_TRUE(plan);
    auto plain = Plan(*s, level, false);
    DeformFrame f = DeformFrame::For(*plan), g = DeformFrame::For(*plain);
    const JointSample bind = JointSample::Bind(s->loaded.rig.skeleton.joint_count());
    ASSERT_TRUE(RunDeform(*plan, bind, f).ok());
    ASSERT_TRUE(RunDeform(*plain, bind, g).ok());
    ASSERT_EQ(f.out_positions_m.size(), g.out_positions_m.size());
    for (std::size_t v = 0; v < f.out_positions_m.size(); ++v)
      ASSERT_LT(glm::distance(f.out_positions_m[v], g.out_positions_m[v]), 1e-6f)
          << "level " << level << " vertex " << v;
    for (float c : f.out_compression) ASSERT_LT(c, 1e-5f);
    for (float h : f.wrinkle.curve_height_m) ASSERT_EQ(h, 0.0f);
  }
}

TEST(DeformPlan, FlexedFingerWrinklesOnThePalmSideOnly) {
  auto s = Load("finger.json");
  ASSERT_TRUE(s);
  auto on = Plan(*s, 2, true, true);
  auto off = Plan(*s, 2, false);
  ASSERT_TRUE(on && off);
  DeformFrame a = DeformFrame::For(*on), b = DeformFrame::For(*off);
  const JointSample pip90 = Flexed(s->loaded.rig, "index-finger-phalanx-intermediate", 90.0f);
  ASSERT_TRUE(RunDeform(*on, pip90, a).ok());
  ASSERT_TRUE(RunDeform(*off, pip90, b).ok());
  const WrinkleBinding& binding = *on->binding();
  float palmar_pip = 0.0f, dorsal_pip = 0.0f;
  for (std::size_t c = 0; c < binding.curve_count(); ++c) {
    const auto& curve = binding.curves[c];
    if (curve.name.find("pip") == std::string::npos) continue;
    float& h = curve.side == WrinkleSide::kPalmar ? palmar_pip : dorsal_pip;
    h = std::max(h, a.wrinkle.curve_height_m[c]);
  }
  EXPECT_GT(palmar_pip, 0.2e-3f);  // a fold of a few tenths of a millimetre on a 18 mm finger
  EXPECT_LT(palmar_pip, 1.5e-3f);
  EXPECT_EQ(dorsal_pip, 0.0f);  // the back of a flexed joint is stretched, not wrinkled
  // Displacement: only where curves reach; the stretch map is red on the palm side of the PIP.
  float max_d = 0.0f;
  for (std::size_t v = 0; v < a.out_positions_m.size(); ++v)
    max_d = std::max(max_d, glm::distance(a.out_positions_m[v], b.out_positions_m[v]));
  EXPECT_GT(max_d, 0.2e-3f);
  EXPECT_LT(max_d, 1.5e-3f);
}

TEST(DeformPlan, RunDeformAllocatesNothing) {
  auto s = Load("finger.json");
  ASSERT_TRUE(s);
  auto plan = Plan(*s, 2, true, true);
  ASSERT_TRUE(plan);
  DeformFrame f = DeformFrame::For(*plan);
  const JointSample pip = Flexed(s->loaded.rig, "index-finger-phalanx-intermediate", 75.0f);
  ASSERT_TRUE(RunDeform(*plan, pip, f).ok());  // warm
  testing::CountAllocations counter;
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(RunDeform(*plan, pip, f).ok());
  EXPECT_EQ(counter.count(), 0);
}

TEST(DeformPlan, OneDegreeMovesEveryVertexOnlyALittle) {
  auto s = Load("webxr-right.json");
  HANDCAST_REQUIRE_ASSET(s, "WebXR hand not installed");
  auto plan = Plan(*s, 2, true);
  ASSERT_TRUE(plan);
  DeformFrame a = DeformFrame::For(*plan), b = DeformFrame::For(*plan);
  JointSample s60 = JointSample::Bind(25), s61 = JointSample::Bind(25);
  for (const char* f : {"index", "middle", "ring", "pinky"})
    for (const char* j : {"-finger-phalanx-proximal", "-finger-phalanx-intermediate"}) {
      const auto idx = static_cast<std::size_t>(s->loaded.rig.skeleton.Find(std::string(f) + j));
      s60.angles_rad[idx].x = glm::radians(60.0f);
      s61.angles_rad[idx].x = glm::radians(61.0f);
    }
  ASSERT_TRUE(RunDeform(*plan, s60, a).ok());
  ASSERT_TRUE(RunDeform(*plan, s61, b).ok());
  float max_move = 0.0f;
  for (std::size_t v = 0; v < a.out_positions_m.size(); ++v)
    max_move = std::max(max_move, glm::distance(a.out_positions_m[v], b.out_positions_m[v]));
  // Skinning alone moves a fingertip ~1.5 mm per degree at two joints; wrinkles must add no jump.
  EXPECT_LT(max_move, 3.5e-3f);
  float max_h = 0.0f;
  for (std::size_t c = 0; c < a.wrinkle.curve_height_m.size(); ++c)
    max_h = std::max(max_h, std::fabs(a.wrinkle.curve_height_m[c] - b.wrinkle.curve_height_m[c]));
  EXPECT_LT(max_h, 0.1e-3f);  // no fold changes by more than 0.1 mm for one degree
}

TEST(DeformPlan, RefusesWhatItCannotDo) {
  auto s = Load("finger.json");
  ASSERT_TRUE(s);
  DeformOptions o;
  o.subdiv_level = 7;
  EXPECT_FALSE(DeformPlan::Create(s->loaded.rig, s->weights, nullptr, o).ok());
  o.subdiv_level = 1;
  o.wrinkles = true;
  auto r = DeformPlan::Create(s->loaded.rig, s->weights, nullptr, o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("no wrinkle curves"), std::string::npos);
}

}  // namespace
}  // namespace handcast

namespace handcast {
namespace {

bool SameFloats(std::span<const glm::vec3> a, std::span<const glm::vec3> b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin());
}

// Per-subscription variants (issue 11): one RunDeform of a plan with wrinkles gives the wrinkled
// mesh and the mesh without them from one skin and subdivision; each is exactly what a plan of
// its own gives (the plain one: a plan configured without wrinkles), at every level, with and
// without the stretch map, and the wrinkle stage runs only for the wrinkled output.
TEST(DeformPlan, BothVariantsFromOneRunEqualTheirOwnPlans) {
  auto s = Load("finger.json");
  ASSERT_TRUE(s);
  ASSERT_TRUE(s->stages.curves.has_value());
  const JointSample pip = Flexed(s->loaded.rig, "index-finger-phalanx-intermediate", 75.0f);
  for (const int level : {0, 1, 2})
    for (const bool stretch : {false, true}) {
      SCOPED_TRACE("level " + std::to_string(level) + (stretch ? ", stretch map" : ""));
      auto wrinkled = Plan(*s, level, true, stretch), plain = Plan(*s, level, false, stretch);
      ASSERT_TRUE(wrinkled && plain);
      DeformFrame both = DeformFrame::For(*wrinkled), only_plain = DeformFrame::For(*wrinkled),
                  ref_w = DeformFrame::For(*wrinkled), ref_p = DeformFrame::For(*plain);
      ASSERT_TRUE(RunDeform(*wrinkled, pip, both, {.wrinkled = true, .plain = true}).ok());
      ASSERT_TRUE(RunDeform(*wrinkled, pip, only_plain, {.wrinkled = false, .plain = true}).ok());
      ASSERT_TRUE(RunDeform(*wrinkled, pip, ref_w).ok());
      ASSERT_TRUE(RunDeform(*plain, pip, ref_p).ok());
      EXPECT_TRUE(SameFloats(both.out_positions_m, ref_w.out_positions_m)) << "wrinkled";
      EXPECT_TRUE(SameFloats(both.out_normals, ref_w.out_normals));
      EXPECT_TRUE(SameFloats(both.plain_positions_m, ref_p.out_positions_m)) << "plain, both";
      EXPECT_TRUE(SameFloats(both.plain_normals, ref_p.out_normals));
      EXPECT_TRUE(SameFloats(only_plain.plain_positions_m, ref_p.out_positions_m)) << "plain only";
      EXPECT_TRUE(SameFloats(only_plain.out_positions_m, ref_p.out_positions_m));
      EXPECT_EQ(only_plain.timings.wrinkle_us, 0.0) << "no wrinkle stage for the plain output";
      EXPECT_EQ(both.out_compression, ref_p.out_compression) << "the same stretch map";
      EXPECT_EQ(only_plain.out_compression, ref_p.out_compression);
      // The variants differ where the fold is (the test can fail: wrinkles move vertices).
      EXPECT_FALSE(SameFloats(both.out_positions_m, both.plain_positions_m));
    }
}

TEST(DeformPlan, RunDeformOfBothVariantsAllocatesNothing) {
  auto s = Load("finger.json");
  ASSERT_TRUE(s);
  auto plan = Plan(*s, 2, true, true);
  ASSERT_TRUE(plan);
  DeformFrame f = DeformFrame::For(*plan);
  const JointSample pip = Flexed(s->loaded.rig, "index-finger-phalanx-intermediate", 75.0f);
  const DeformOutputs both{.wrinkled = true, .plain = true};
  ASSERT_TRUE(RunDeform(*plan, pip, f, both).ok());  // warm
  testing::CountAllocations counter;
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(RunDeform(*plan, pip, f, both).ok());
  EXPECT_EQ(counter.count(), 0);
}

}  // namespace
}  // namespace handcast
