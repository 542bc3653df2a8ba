#include "wrinkle/kd_tree.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <glm/geometric.hpp>
#include <random>

namespace handcast {
namespace {

TEST(KdTree, MatchesBruteForce) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-0.05f, 0.05f);
  std::vector<glm::vec3> pts(3000);
  for (auto& p : pts) p = {u(rng), u(rng), u(rng)};
  auto tree = KdTree::Build(pts);
  ASSERT_TRUE(tree.ok()) << tree.status().ToString();
  EXPECT_EQ(tree->size(), pts.size());
  std::vector<KdTree::Neighbor> found;
  for (int q = 0; q < 200; ++q) {
    const glm::vec3 query(u(rng), u(rng), u(rng));
    float best = 1e30f;
    for (const auto& p : pts) best = std::min(best, glm::distance(p, query));
    const KdTree::Neighbor n = tree->Nearest(query);
    EXPECT_NEAR(n.distance_m, best, 1e-7f);
    EXPECT_NEAR(glm::distance(pts[n.index], query), best, 1e-7f);

    const float radius = 0.01f;  // metres, not squared
    tree->WithinRadius(query, radius, &found);
    std::vector<std::uint32_t> expected, got;
    for (std::uint32_t i = 0; i < pts.size(); ++i)
      if (glm::distance(pts[i], query) < radius * (1 - 1e-5f)) expected.push_back(i);
    for (const auto& f : found) {
      EXPECT_LE(f.distance_m, radius * (1 + 1e-5f));
      got.push_back(f.index);
    }
    for (std::size_t k = 1; k < found.size(); ++k)
      EXPECT_LE(found[k - 1].distance_m, found[k].distance_m);
    std::sort(got.begin(), got.end());
    for (std::uint32_t e : expected)
      EXPECT_TRUE(std::binary_search(got.begin(), got.end(), e)) << e;
    EXPECT_LE(got.size(), expected.size() + 2);  // only points right at the radius may differ
  }
}

TEST(KdTree, RefusesEmptyAndNonFinite) {
  EXPECT_FALSE(KdTree::Build({}).ok());
  std::vector<glm::vec3> pts = {{0, 0, 0}, {1, std::nanf(""), 0}};
  EXPECT_FALSE(KdTree::Build(pts).ok());
}

TEST(KdTree, SurvivesMove) {
  std::vector<glm::vec3> pts = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  auto built = KdTree::Build(pts);
  ASSERT_TRUE(built.ok());
  KdTree tree = std::move(built).value();
  pts.clear();  // the tree owns its copy
  EXPECT_EQ(tree.Nearest({0.9f, 0.1f, 0}).index, 1u);
}

}  // namespace
}  // namespace handcast
