#include "weights/bone_heat.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "rig/builtin_finger.h"

namespace handcast {
namespace {

float WeightOf(const SkinWeights& w, std::size_t vertex, int joint) {
  float sum = 0.0f;
  for (int k = 0; k < kMaxInfluences; ++k)
    if (w.joints[vertex * kMaxInfluences + k] == joint &&
        w.weights[vertex * kMaxInfluences + k] > 0)
      sum += w.weights[vertex * kMaxInfluences + k];
  return sum;
}

class FingerHeat : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    rig_ = new Rig(MakeBuiltinFinger());
    auto w = ComputeBoneHeatWeights(rig_->mesh, rig_->skeleton);
    ASSERT_TRUE(w.ok()) << w.status().ToString();
    weights_ = new SkinWeights(std::move(w).value());
  }
  static void TearDownTestSuite() {
    delete rig_;
    delete weights_;
  }
  static int Joint(const char* name) { return rig_->skeleton.Find(name); }

  static Rig* rig_;
  static SkinWeights* weights_;
};
Rig* FingerHeat::rig_ = nullptr;
SkinWeights* FingerHeat::weights_ = nullptr;

TEST_F(FingerHeat, EveryVertexSumsToOneWithTheLargestFirst) {
  const SkinWeights& w = *weights_;
  ASSERT_TRUE(ValidateSkinWeights(w, rig_->mesh.vertex_count(), rig_->skeleton.joint_count()).ok());
  for (std::size_t v = 0; v < w.vertex_count(); ++v) {
    float sum = 0.0f;
    for (int k = 0; k < kMaxInfluences; ++k) {
      const float x = w.weights[v * kMaxInfluences + k];
      EXPECT_GE(x, 0.0f);
      EXPECT_LE(x, 1.0f);
      if (k > 0) {
        EXPECT_LE(x, w.weights[v * kMaxInfluences + k - 1]) << "vertex " << v;
      }
      if (x > 0.0f) {
        EXPECT_GT(x, 0.01f) << "vertex " << v << ": below min_weight";
      }
      sum += x;
    }
    EXPECT_NEAR(sum, 1.0f, 1e-5f) << "vertex " << v;
  }
}

TEST_F(FingerHeat, MiddleOfProximalPhalanxBelongsToProximalJoint) {
  const int proximal = Joint("index-finger-phalanx-proximal");
  ASSERT_GE(proximal, 0);
  int checked = 0;
  for (std::size_t v = 0; v < rig_->mesh.vertex_count(); ++v) {
    const float z = rig_->mesh.positions_m[v].z;
    if (std::fabs(z + 0.0225f) > 0.003f) continue;  // the MCP is z = 0, the PIP z = -0.045
    EXPECT_GT(WeightOf(*weights_, v, proximal), 0.9f) << "vertex " << v << " z " << z;
    EXPECT_EQ(weights_->joints[v * kMaxInfluences], proximal);
    ++checked;
  }
  EXPECT_GE(checked, 48);  // at least two rings of 24
}

TEST_F(FingerHeat, JointsWithoutAVisibleBoneGetNothing) {
  // The tip has no child; the wrist's bone (z 0.075 -> 0.070) lies outside the mesh, which
  // starts at z = 0.02.
  const int wrist = Joint("wrist"), tip = Joint("index-finger-tip");
  for (std::size_t v = 0; v < rig_->mesh.vertex_count(); ++v) {
    EXPECT_EQ(WeightOf(*weights_, v, wrist), 0.0f) << "vertex " << v;
    EXPECT_EQ(WeightOf(*weights_, v, tip), 0.0f) << "vertex " << v;
  }
}

TEST_F(FingerHeat, IntermediateWeightRisesSmoothlyAcrossThePip) {
  const int intermediate = Joint("index-finger-phalanx-intermediate");
  const std::size_t segments = 24;  // BuiltinFingerOptions default: vertex 1 + r*24 + s
  // Lines of vertices along the finger (every third angle around it) from 12 mm before the PIP
  // (z = -0.045) to 12 mm after it. Measured on the s = 0 line: 0.05 at -12 mm, 0.50 at the
  // PIP, 0.92 at +12 mm, steps of at most 0.16 per 2 mm ring.
  for (std::size_t s = 0; s < segments; s += 3) {
    std::vector<std::pair<float, float>> line;  // (distance past the PIP, weight)
    for (std::size_t v = 1 + s; v + 1 < rig_->mesh.vertex_count(); v += segments) {
      const float past_pip = -0.045f - rig_->mesh.positions_m[v].z;
      if (std::fabs(past_pip) <= 0.012f)
        line.emplace_back(past_pip, WeightOf(*weights_, v, intermediate));
    }
    ASSERT_GE(line.size(), 11u);
    std::sort(line.begin(), line.end());
    EXPECT_LT(line.front().second, 0.15f) << "angle " << s;
    EXPECT_GT(line.back().second, 0.85f) << "angle " << s;
    float crossing = 1.0f;
    for (std::size_t i = 1; i < line.size(); ++i) {
      const float step = line[i].second - line[i - 1].second;
      EXPECT_GE(step, -0.02f) << "angle " << s << ": weight falls at " << line[i].first;
      EXPECT_LE(step, 0.25f) << "angle " << s << ": jump at " << line[i].first;
      if (line[i - 1].second < 0.5f && line[i].second >= 0.5f)  // interpolated
        crossing = line[i - 1].first +
                   (0.5f - line[i - 1].second) / step * (line[i].first - line[i - 1].first);
    }
    EXPECT_LT(std::fabs(crossing), 0.001f) << "angle " << s << ": 0.5 is crossed off the PIP";
  }
}

TEST(BoneHeat, SeamInTheAssetDoesNotCutTheHeatFlow) {
  // Split the finger along one line of vertices (as glTF splits a UV seam): triangles on one
  // side use copies. Welding must restore the surface, so weights match the unsplit mesh.
  const Rig rig = MakeBuiltinFinger();
  TriangleMesh split = rig.mesh;
  const std::size_t n = rig.mesh.vertex_count();
  std::vector<std::uint32_t> copy_of(n, 0);
  for (std::size_t v = 1; v + 1 < n; v += 24) {
    copy_of[v] = static_cast<std::uint32_t>(split.positions_m.size());
    split.positions_m.push_back(split.positions_m[v]);
    split.normals.push_back(split.normals[v]);
  }
  std::size_t rewired = 0;
  for (std::size_t t = 0; t < split.triangle_count(); ++t) {
    // Triangles touching the seam from the side of angle index 23 (x > 0, y < 0).
    bool other_side = false;
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t v = split.indices[3 * t + k];
      if (v >= 1 && v + 1 < n && (v - 1) % 24 == 23) other_side = true;
    }
    if (!other_side) continue;
    for (int k = 0; k < 3; ++k) {
      std::uint32_t& v = split.indices[3 * t + k];
      if (v < n && copy_of[v] != 0) {
        v = copy_of[v];
        ++rewired;
      }
    }
  }
  ASSERT_GT(rewired, 50u);
  auto whole = ComputeBoneHeatWeights(rig.mesh, rig.skeleton);
  auto seamed = ComputeBoneHeatWeights(split, rig.skeleton);
  ASSERT_TRUE(whole.ok() && seamed.ok());
  for (std::size_t v = 0; v < n; ++v)
    for (int j = 0; j < rig.skeleton.joint_count(); ++j) {
      EXPECT_NEAR(WeightOf(*seamed, v, j), WeightOf(*whole, v, j), 1e-4f) << "vertex " << v;
      if (copy_of[v] != 0) {
        EXPECT_EQ(WeightOf(*seamed, copy_of[v], j), WeightOf(*seamed, v, j)) << "vertex " << v;
      }
    }
}

TEST(BoneHeat, WithoutVisibilityStillValidAndClose) {
  const Rig rig = MakeBuiltinFinger();
  BoneHeatOptions options;
  options.visibility = false;
  auto blind = ComputeBoneHeatWeights(rig.mesh, rig.skeleton, options);
  auto seeing = ComputeBoneHeatWeights(rig.mesh, rig.skeleton);
  ASSERT_TRUE(blind.ok() && seeing.ok());
  ASSERT_TRUE(ValidateSkinWeights(*blind, rig.mesh.vertex_count(), 6).ok());
  // On a straight finger only the base cap sees a different nearest bone (the wrist bone just
  // outside it): most vertices keep their dominant joint.
  std::size_t same = 0;
  for (std::size_t v = 0; v < rig.mesh.vertex_count(); ++v)
    same += blind->joints[v * kMaxInfluences] == seeing->joints[v * kMaxInfluences];
  EXPECT_GT(static_cast<double>(same) / static_cast<double>(rig.mesh.vertex_count()), 0.9);
}

TEST(BoneHeat, SkeletonOutsideTheMeshFallsBackToNearestBone) {
  Rig rig = MakeBuiltinFinger();
  for (glm::mat4& m : rig.skeleton.bind_world) m[3].x += 0.5f;  // half a metre to the side
  rig.skeleton.inverse_bind.clear();
  ASSERT_TRUE(rig.skeleton.Finalize().ok());
  auto w = ComputeBoneHeatWeights(rig.mesh, rig.skeleton);
  ASSERT_TRUE(w.ok()) << w.status().ToString();
  EXPECT_TRUE(ValidateSkinWeights(*w, rig.mesh.vertex_count(), 6).ok());
}

TEST(BoneHeat, ReportsStagesInOrder) {
  const Rig rig = MakeBuiltinFinger();
  std::vector<std::string> stages;
  std::map<std::string, double> last;
  bool fractions_ok = true;
  auto w =
      ComputeBoneHeatWeights(rig.mesh, rig.skeleton, {}, [&](std::string_view stage, double f) {
        if (stages.empty() || stages.back() != stage) stages.emplace_back(stage);
        if (f < 0.0 || f > 1.0) fractions_ok = false;
        last[std::string(stage)] = f;
      });
  ASSERT_TRUE(w.ok());
  EXPECT_EQ(stages, (std::vector<std::string>{"visibility", "factor", "solve"}));
  EXPECT_TRUE(fractions_ok);
  EXPECT_EQ(last["visibility"], 1.0);
  EXPECT_EQ(last["factor"], 1.0);
  EXPECT_EQ(last["solve"], 1.0);
}

TEST(BoneHeat, RefusesBadInputWithAMessage) {
  const Rig rig = MakeBuiltinFinger();
  auto empty = ComputeBoneHeatWeights(TriangleMesh{}, rig.skeleton);
  ASSERT_FALSE(empty.ok());
  EXPECT_EQ(empty.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(empty.status().message().find("empty"), std::string::npos);

  Skeleton lone;
  lone.names = {"root"};
  lone.parents = {-1};
  lone.bind_world = {glm::mat4(1.0f)};
  ASSERT_TRUE(lone.Finalize().ok());
  auto no_bones = ComputeBoneHeatWeights(rig.mesh, lone);
  ASSERT_FALSE(no_bones.ok());
  EXPECT_NE(no_bones.status().message().find("no bones"), std::string::npos);

  TriangleMesh bad_index = rig.mesh;
  bad_index.indices[7] = static_cast<std::uint32_t>(bad_index.vertex_count());
  auto out_of_range = ComputeBoneHeatWeights(bad_index, rig.skeleton);
  ASSERT_FALSE(out_of_range.ok());
  EXPECT_NE(out_of_range.status().message().find("triangle 2"), std::string::npos);

  TriangleMesh nan = rig.mesh;
  nan.positions_m[5].y = std::nanf("");
  EXPECT_FALSE(ComputeBoneHeatWeights(nan, rig.skeleton).ok());

  BoneHeatOptions bad_c;
  bad_c.heat_c = 0.0;
  EXPECT_FALSE(ComputeBoneHeatWeights(rig.mesh, rig.skeleton, bad_c).ok());
}

}  // namespace
}  // namespace handcast
