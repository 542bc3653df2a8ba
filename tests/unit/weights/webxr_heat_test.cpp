// Heat weights on the WebXR generic hand (1360 vertices at 1159 positions, 25 joints, artist
// weights). Skipped when the asset is not installed (npm install); failed with
// HANDCAST_REQUIRE_ASSETS=1.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <vector>

#include "mesh/weld.h"
#include "rig/gltf_loader.h"
#include "support/assets.h"
#include "weights/bone_heat.h"

namespace handcast {
namespace {

const char kHandPath[] = HANDCAST_SOURCE_DIR
    "/node_modules/@webxr-input-profiles/assets/dist/profiles/generic-hand/right.glb";

std::vector<float> Dense(const SkinWeights& w, std::size_t vertex, int joints) {
  std::vector<float> out(static_cast<std::size_t>(joints), 0.0f);
  for (int k = 0; k < kMaxInfluences; ++k)
    out[w.joints[vertex * kMaxInfluences + k]] += w.weights[vertex * kMaxInfluences + k];
  return out;
}

class WebXrHandHeat : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!std::filesystem::exists(kHandPath)) return;
    auto rig = LoadGltfRig(kHandPath);
    ASSERT_TRUE(rig.ok()) << rig.status().ToString();
    rig_ = new Rig(std::move(rig).value());
    auto w = ComputeBoneHeatWeights(rig_->mesh, rig_->skeleton);
    ASSERT_TRUE(w.ok()) << w.status().ToString();
    heat_ = new SkinWeights(std::move(w).value());
  }
  static void TearDownTestSuite() {
    delete rig_;
    delete heat_;
    rig_ = nullptr;
    heat_ = nullptr;
  }
  void SetUp() override {
    HANDCAST_REQUIRE_ASSET(rig_ != nullptr, kHandPath << " is missing (run npm install)");
  }

  static Rig* rig_;
  static SkinWeights* heat_;
};
Rig* WebXrHandHeat::rig_ = nullptr;
SkinWeights* WebXrHandHeat::heat_ = nullptr;

TEST_F(WebXrHandHeat, IsValidForEveryAssetVertex) {
  ASSERT_EQ(rig_->mesh.vertex_count(), 1360u);
  EXPECT_TRUE(
      ValidateSkinWeights(*heat_, rig_->mesh.vertex_count(), rig_->skeleton.joint_count()).ok());
}

TEST_F(WebXrHandHeat, VerticesAtOnePositionGetIdenticalWeights) {
  const WeldedMesh welded = WeldByPosition(rig_->mesh);
  ASSERT_EQ(welded.mesh.vertex_count(), 1159u);
  std::size_t pairs = 0;
  for (std::size_t v = 0; v < rig_->mesh.vertex_count(); ++v) {
    const std::size_t first = welded.vertex_from_welded[welded.welded_from_vertex[v]];
    if (first == v) continue;
    ASSERT_EQ(rig_->mesh.positions_m[v], rig_->mesh.positions_m[first]);
    for (int k = 0; k < kMaxInfluences; ++k) {
      EXPECT_EQ(heat_->joints[v * kMaxInfluences + k], heat_->joints[first * kMaxInfluences + k]);
      EXPECT_EQ(heat_->weights[v * kMaxInfluences + k], heat_->weights[first * kMaxInfluences + k]);
    }
    ++pairs;
  }
  EXPECT_EQ(pairs, 1360u - 1159u);
}

TEST_F(WebXrHandHeat, AgreesWithTheArtistWeights) {
  ASSERT_TRUE(rig_->artist_weights.has_value());
  const SkinWeights& artist = *rig_->artist_weights;
  const int joints = rig_->skeleton.joint_count();
  const std::size_t n = rig_->mesh.vertex_count();
  std::size_t same_dominant = 0;
  double l1_sum = 0.0;
  std::map<std::string, std::pair<int, int>> per_joint;  // artist-dominant joint: (same, total)
  for (std::size_t v = 0; v < n; ++v) {
    const std::vector<float> h = Dense(*heat_, v, joints), a = Dense(artist, v, joints);
    const int hd = static_cast<int>(std::max_element(h.begin(), h.end()) - h.begin());
    const int ad = static_cast<int>(std::max_element(a.begin(), a.end()) - a.begin());
    same_dominant += hd == ad;
    auto& [same, total] = per_joint[rig_->skeleton.names[static_cast<std::size_t>(ad)]];
    same += hd == ad;
    ++total;
    for (int j = 0; j < joints; ++j) l1_sum += std::fabs(h[j] - a[j]);
  }
  const double agreement = static_cast<double>(same_dominant) / static_cast<double>(n);
  const double mean_l1 = l1_sum / static_cast<double>(n);
  std::printf("WebXR hand, heat vs artist weights over %zu vertices:\n", n);
  std::printf("  dominant joint agrees: %.1f %%\n", 100.0 * agreement);
  std::printf(
      "  mean over vertices of sum_j |w_heat - w_artist|: %.3f (0 same, 2 disjoint);"
      " per joint %.4f\n",
      mean_l1, mean_l1 / joints);
  for (const auto& [name, counts] : per_joint)
    std::printf("    %-34s %4d / %4d\n", name.c_str(), counts.first, counts.second);
  // Measured 86.9 % and 0.253 (c = 1, visibility on; the misses are mostly metacarpal vertices
  // near the palm that the artist gave to the wrist or a neighbour). Asserted with a margin.
  EXPECT_GE(agreement, 0.80);
  EXPECT_LE(mean_l1, 0.35);
}

}  // namespace
}  // namespace handcast
