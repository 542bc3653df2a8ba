// VertexNormalPlan (the per-frame gather) against the formula it replaced: area-weighted face
// normals scattered to their corners, then normalised. The reference stays here, in the test.
#include <gtest/gtest.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>
#include <glm/vec3.hpp>

#include "deform/deform_plan.h"
#include "deform/rig_setup.h"
#include "mesh/vertex_normal_plan.h"
#include "rig/rig_config.h"
#include "support/assets.h"
#include "support/scatter_normals.h"

namespace handcast {
namespace {

// The scatter formula the pipeline used before the gather (support/scatter_normals.h).
std::vector<glm::vec3> ReferenceNormals(std::span<const glm::vec3> positions,
                                        std::span<const std::uint32_t> indices) {
  std::vector<glm::vec3> normals(positions.size());
  reference::ScatterNormals(positions, indices, normals);
  return normals;
}

std::vector<glm::vec3> PlanNormals(std::span<const glm::vec3> positions,
                                   std::span<const std::uint32_t> indices) {
  auto plan = VertexNormalPlan::Create(positions.size(), indices);
  EXPECT_TRUE(plan.ok()) << plan.status().ToString();
  if (!plan.ok()) return {};
  std::vector<glm::vec4> faces(plan->face_scratch_size());
  std::vector<glm::vec3> normals(positions.size());
  plan->Compute(positions, faces, normals);
  return normals;
}

// In double, as atan2(|a × b|, a · b): acos of a float dot product cannot resolve less than
// about 0.02°.
double AngleDeg(const glm::vec3& a, const glm::vec3& b) {
  const glm::dvec3 x(a), y(b);
  return glm::degrees(std::atan2(glm::length(glm::cross(x, y)), glm::dot(x, y)));
}

TEST(VertexNormalPlan, WebXrHandLevel2WithinHalfADegreeOfTheScatter) {
  auto loaded = LoadRig(std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-right.json");
  HANDCAST_REQUIRE_ASSET(loaded.ok(), "WebXR hand not installed: " << loaded.status().ToString());
  auto stages = ReadRigStageConfig(loaded->config);
  ASSERT_TRUE(stages.ok()) << stages.status().ToString();
  auto weights = ResolveSkinWeights(loaded->rig, loaded->rig.default_weights, stages->heat, "");
  ASSERT_TRUE(weights.ok()) << weights.status().ToString();
  ASSERT_TRUE(stages->curves.has_value());
  DeformOptions o;
  o.subdiv_level = 2;
  o.wrinkles = true;
  o.wrinkle = stages->wrinkle;
  auto plan = DeformPlan::Create(loaded->rig, *weights, &*stages->curves, o);
  ASSERT_TRUE(plan.ok()) << plan.status().ToString();
  DeformFrame f = DeformFrame::For(**plan);
  ASSERT_EQ(f.out_positions_m.size(), 18514u);  // the figure docs/performance.md quotes
  // Every phalanx curled 70°: the wrinkles displace the surface, so the normals the pipeline
  // writes are those of a wrinkled, deformed hand.
  const Skeleton& sk = loaded->rig.skeleton;
  JointSample s = JointSample::Bind(sk.joint_count());
  for (int j = 0; j < sk.joint_count(); ++j)
    if (sk.names[static_cast<std::size_t>(j)].find("phalanx") != std::string::npos)
      s.angles_rad[static_cast<std::size_t>(j)].x = glm::radians(70.0f);
  ASSERT_TRUE(RunDeform(**plan, s, f).ok());

  const std::vector<glm::vec3> ref = ReferenceNormals(f.out_positions_m, (*plan)->output_indices());
  double worst = 0.0;
  std::size_t unit = 0, same = 0;
  for (std::size_t v = 0; v < ref.size(); ++v) {
    ASSERT_GT(glm::length(ref[v]), 0.5f) << "vertex " << v << " has no reference normal";
    const double a = AngleDeg(f.out_normals[v], ref[v]);
    EXPECT_LE(a, 0.5) << "vertex " << v;
    worst = std::max(worst, a);
    if (std::abs(glm::length(f.out_normals[v]) - 1.0f) < 1e-5f) ++unit;
    if (f.out_normals[v] == ref[v]) ++same;
  }
  EXPECT_EQ(unit, ref.size());
  RecordProperty("identical_normals", std::to_string(same));
  // Same triangles, same order of summation: in practice the same floats.
  RecordProperty("worst_angle_deg", std::to_string(worst));
  EXPECT_LT(worst, 1e-3);
}

TEST(VertexNormalPlan, DegenerateTrianglesAndUnusedVerticesAsTheScatter) {
  // 0..3: a quad (two triangles); 4: on no triangle; 5, 6, 7: a zero-area sliver along a line
  // (5 and 6 on nothing else); 2 also on a triangle naming it twice; 8: on nothing.
  const std::vector<glm::vec3> p = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {5, 5, 5},
                                    {2, 0, 0}, {3, 0, 0}, {4, 0, 0}, {9, 9, 9}};
  const std::vector<std::uint32_t> idx = {0, 1, 2, 1, 3, 2, 5, 6, 7, 2, 2, 3};
  const std::vector<glm::vec3> got = PlanNormals(p, idx);
  const std::vector<glm::vec3> ref = ReferenceNormals(p, idx);
  ASSERT_EQ(got.size(), p.size());
  for (std::size_t v = 0; v < p.size(); ++v) EXPECT_EQ(got[v], ref[v]) << "vertex " << v;
  for (std::size_t v : {0u, 1u, 2u, 3u}) EXPECT_EQ(got[v], glm::vec3(0, 0, 1)) << "vertex " << v;
  for (std::size_t v : {4u, 5u, 6u, 7u, 8u}) EXPECT_EQ(got[v], glm::vec3(0.0f)) << "vertex " << v;
}

TEST(VertexNormalPlan, AFanAboutTheLastVertexAsTheScatter) {
  // Nine triangles about the last vertex, a bumpy cone: the centre is on more triangles than
  // most vertices (the plan's overflow), and it is the last vertex (read apart in the face pass).
  std::vector<glm::vec3> p;
  std::vector<std::uint32_t> idx;
  for (int k = 0; k < 9; ++k) {
    const float a = 2.0f * 3.14159265f * static_cast<float>(k) / 9.0f;
    p.emplace_back(std::cos(a), std::sin(a), 0.1f * static_cast<float>(k % 3));
  }
  p.emplace_back(0.0f, 0.0f, 0.5f);
  for (std::uint32_t k = 0; k < 9; ++k) idx.insert(idx.end(), {k, (k + 1) % 9, 9u});
  const std::vector<glm::vec3> got = PlanNormals(p, idx);
  const std::vector<glm::vec3> ref = ReferenceNormals(p, idx);
  ASSERT_EQ(got.size(), p.size());
  for (std::size_t v = 0; v < p.size(); ++v) EXPECT_EQ(got[v], ref[v]) << "vertex " << v;
  EXPECT_GT(got[9].z, 0.99f);
}

TEST(VertexNormalPlan, RecomputeARegionIsAWholePassOfTheNewPositions) {
  // A 6 x 6 grid of vertices, two triangles a cell; two inner vertices move off the plane.
  std::vector<glm::vec3> p;
  std::vector<std::uint32_t> idx;
  const std::uint32_t n = 6;
  for (std::uint32_t y = 0; y < n; ++y)
    for (std::uint32_t x = 0; x < n; ++x)
      p.emplace_back(static_cast<float>(x), static_cast<float>(y),
                     0.01f * static_cast<float>(x * y));
  for (std::uint32_t y = 0; y + 1 < n; ++y)
    for (std::uint32_t x = 0; x + 1 < n; ++x) {
      const std::uint32_t a = y * n + x, b = a + 1, c = a + n, d = c + 1;
      idx.insert(idx.end(), {a, b, c, b, d, c});
    }
  auto plan = VertexNormalPlan::Create(p.size(), idx);
  ASSERT_TRUE(plan.ok()) << plan.status().ToString();
  const std::vector<std::uint32_t> moved = {8, 27};
  auto region = plan->RegionOf(moved);
  ASSERT_TRUE(region.ok()) << region.status().ToString();
  EXPECT_EQ(region->triangles.size(), 12u);  // six triangles about each inner vertex
  EXPECT_EQ(region->vertices.size(), 14u);   // each and its six neighbours
  std::vector<glm::vec4> faces(plan->face_scratch_size());
  std::vector<glm::vec3> normals(p.size());
  plan->Compute(p, faces, normals);
  p[8].z += 0.4f;
  p[27] += glm::vec3(0.1f, -0.2f, -0.3f);
  plan->Recompute(*region, p, faces, normals);
  const std::vector<glm::vec3> ref = ReferenceNormals(p, idx);
  for (std::size_t v = 0; v < p.size(); ++v) EXPECT_EQ(normals[v], ref[v]) << "vertex " << v;
  EXPECT_FALSE(plan->RegionOf(std::vector<std::uint32_t>{36}).ok());
}

// n values of T that end exactly where an inaccessible page begins: a read or write past the
// end (the 16-byte loads and stores of the SSE path) faults.
template <typename T>
class EndsAtAGuardPage {
 public:
  explicit EndsAtAGuardPage(std::size_t n) : n_(n) {
    const auto page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
    const std::size_t pages = (n * sizeof(T) + page - 1) / page;
    total_ = (pages + 1) * page;
    base_ = mmap(nullptr, total_, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (base_ == MAP_FAILED) return;
    char* guard = static_cast<char*>(base_) + pages * page;
    if (mprotect(guard, page, PROT_NONE) != 0) return;
    data_ = reinterpret_cast<T*>(guard - n * sizeof(T));
    std::fill(data_, data_ + n, T(0.0f));
  }
  ~EndsAtAGuardPage() {
    if (base_ != MAP_FAILED) munmap(base_, total_);
  }
  EndsAtAGuardPage(const EndsAtAGuardPage&) = delete;
  EndsAtAGuardPage& operator=(const EndsAtAGuardPage&) = delete;
  bool ok() const { return data_ != nullptr; }
  std::span<T> span() { return {data_, n_}; }

 private:
  std::size_t n_, total_ = 0;
  void* base_ = MAP_FAILED;
  T* data_ = nullptr;
};

TEST(VertexNormalPlan, TouchesNothingPastItsSpans) {
  // The fan of the test above (its last vertex on nine triangles), 1 to 10 vertices of it, each
  // array ending at a guard page.
  for (std::uint32_t rim = 0; rim <= 9; ++rim) {
    SCOPED_TRACE("rim " + std::to_string(rim));
    std::vector<glm::vec3> p;
    std::vector<std::uint32_t> idx;
    for (std::uint32_t k = 0; k < rim; ++k) {
      const float a = 2.0f * 3.14159265f * static_cast<float>(k) / static_cast<float>(rim);
      p.emplace_back(std::cos(a), std::sin(a), 0.1f * static_cast<float>(k % 3));
    }
    p.emplace_back(0.0f, 0.0f, 0.5f);
    for (std::uint32_t k = 0; rim >= 2 && k < rim; ++k)
      idx.insert(idx.end(), {k, (k + 1) % rim, rim});
    auto plan = VertexNormalPlan::Create(p.size(), idx);
    ASSERT_TRUE(plan.ok()) << plan.status().ToString();
    EndsAtAGuardPage<glm::vec3> positions(p.size()), normals(p.size());
    EndsAtAGuardPage<glm::vec4> faces(plan->face_scratch_size());
    ASSERT_TRUE(positions.ok() && normals.ok() && faces.ok());
    std::copy(p.begin(), p.end(), positions.span().begin());
    plan->Compute(positions.span(), faces.span(), normals.span());
    const std::vector<glm::vec3> ref = ReferenceNormals(p, idx);
    for (std::size_t v = 0; v < p.size(); ++v) EXPECT_EQ(normals.span()[v], ref[v]) << v;
  }
}

TEST(VertexNormalPlan, OneVertexAndNoneAtAll) {
  const std::vector<glm::vec3> one = {{1, 2, 3}};
  const std::vector<std::uint32_t> idx = {0, 0, 0};  // a triangle on one point: no area
  const std::vector<glm::vec3> got = PlanNormals(one, idx);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0], glm::vec3(0.0f));
  EXPECT_TRUE(PlanNormals({}, {}).empty());
}

TEST(VertexNormalPlan, NoTrianglesGivesZeroNormals) {
  const std::vector<glm::vec3> p = {{0, 0, 0}, {1, 0, 0}};
  const std::vector<glm::vec3> got = PlanNormals(p, {});
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0], glm::vec3(0.0f));
  EXPECT_EQ(got[1], glm::vec3(0.0f));
}

TEST(VertexNormalPlan, RefusesIndicesItCannotUse) {
  const std::vector<std::uint32_t> out_of_range = {0, 1, 3};
  auto a = VertexNormalPlan::Create(3, out_of_range);
  ASSERT_FALSE(a.ok());
  EXPECT_EQ(a.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(a.status().message().find("triangle 0 has vertex 3, expected < 3"), std::string::npos)
      << a.status().ToString();
  const std::vector<std::uint32_t> ragged = {0, 1, 2, 0};
  auto b = VertexNormalPlan::Create(3, ragged);
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.status().message().find("not a multiple of 3"), std::string::npos)
      << b.status().ToString();
}

}  // namespace
}  // namespace handcast
