// Binding and the wrinkle job on the test cylinder (r = 10 mm, rings every 2.5 mm, 32 segments,
// joint ring 20 at z = −50 mm), where every expected value is known in closed form.
#include "wrinkle/wrinkle_binding.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <glm/geometric.hpp>
#include <numbers>
#include <set>

#include "support/test_meshes.h"
#include "wrinkle/stretch_field.h"
#include "wrinkle/wrinkle_job.h"

namespace handcast {
namespace {

using testing::CylinderRig;
using testing::MakeCylinderRig;

WrinkleCurve Ring(float z, float radius = 0.01f, float width = 0.004f, float max_height = 0.01f) {
  WrinkleCurve c;
  c.name = "ring";
  c.closed = true;
  for (int i = 0; i < 16; ++i) {
    const float phi = 2 * std::numbers::pi_v<float> * static_cast<float>(i) / 16;
    c.points_m.emplace_back(radius * std::cos(phi), radius * std::sin(phi), z);
  }
  c.width_m = width;
  c.max_height_m = max_height;
  c.r_min_m = 0.0006f;
  return c;
}

struct Frame {
  std::vector<glm::vec3> positions, normals, out;
  std::vector<SymmetricTensor2> tensors;
  std::vector<float> heights;
};

// Stretch field + wrinkle job on deformed positions `p`.
Frame RunFrame(const StretchField& field, const WrinkleBinding& binding, WrinkleContext& context,
               std::span<const std::uint32_t> indices, std::vector<glm::vec3> p) {
  Frame f;
  f.positions = std::move(p);
  f.normals.resize(f.positions.size());
  ComputeVertexNormals(f.positions, indices, f.normals);
  f.tensors.resize(field.triangle_count());
  StretchFieldJob stretch{&field, f.positions, f.tensors, {}, {}, {}, {}, {}};
  EXPECT_TRUE(stretch.Validate().ok());
  stretch.Run();
  f.out.resize(f.positions.size());
  f.heights.resize(f.positions.size());
  WrinkleJob job;
  job.binding = &binding;
  job.triangle_tensor = f.tensors;
  job.in_positions_m = f.positions;
  job.in_normals = f.normals;
  job.out_positions_m = f.out;
  job.out_heights_m = f.heights;
  job.context = &context;
  EXPECT_TRUE(job.Validate().ok()) << job.Validate().ToString();
  job.Run();
  return f;
}

TEST(WrinkleBinding, RingAroundCylinderBindsTheNearRings) {
  const CylinderRig c = MakeCylinderRig();
  const TriangleMesh& m = c.rig.mesh;
  auto b = BindWrinkleCurves(m.positions_m, m.indices, WrinkleCurveSet{"", {Ring(c.joint_z)}});
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  ASSERT_EQ(b->curve_count(), 1u);
  // Rings 19, 20, 21 (|Δz| = 0, 2.5 mm < 4 mm), not 18 or 22 (5 mm).
  std::set<std::uint32_t> expected;
  for (int r : {19, 20, 21})
    for (int s = 0; s < c.segments; ++s) expected.insert(c.Vertex(r, s));
  EXPECT_EQ(std::set<std::uint32_t>(b->bound_vertices.begin(), b->bound_vertices.end()), expected);
  EXPECT_EQ(b->curves[0].bound_vertex_count, expected.size());
  for (std::size_t i = 0; i < b->bound_vertices.size(); ++i) {
    const std::uint32_t v = b->bound_vertices[i];
    ASSERT_EQ(b->bound_offsets[i + 1] - b->bound_offsets[i], 1u);
    const float dz = std::abs(m.positions_m[v].z - c.joint_z);
    // Distance to the snapped polyline: |Δz|, up to the facets' sagitta r(1 − cos(π/32)) = 0.05 mm.
    EXPECT_NEAR(b->entry_distances_m[b->bound_offsets[i]], dz, 6e-5f) << v;
    EXPECT_NEAR(b->entry_profiles[b->bound_offsets[i]], WrinkleProfile(dz, 0.004f), 0.02f);
  }
  // Samples every ≤ 1 mm (a quarter of the width) on the surface; across is ±z.
  const std::uint32_t ns = b->sample_offsets[1];
  EXPECT_GE(ns, static_cast<std::uint32_t>(2 * std::numbers::pi * 0.01 / 0.001));
  for (std::uint32_t k = 0; k < ns; ++k) {
    EXPECT_GT(std::abs(b->sample_across[k].z), 0.999f);
    const glm::vec3 p = b->sample_positions_m[k];
    EXPECT_NEAR(std::hypot(p.x, p.y), 0.01f, 6e-5f);
  }
  // Measurement: the two triangle bands on either side of ring 20, weights summing to 1.
  EXPECT_EQ(b->curves[0].measure_triangle_count, 4u * static_cast<std::uint32_t>(c.segments));
  double sum = 0.0;
  for (float w : b->measure_weights) sum += w;
  EXPECT_NEAR(sum, 1.0, 1e-6);
}

TEST(WrinkleBinding, ProfileIsArcLikeAndSmooth) {
  EXPECT_EQ(WrinkleProfile(0.0f, 0.004f), 1.0f);
  EXPECT_EQ(WrinkleProfile(0.004f, 0.004f), 0.0f);
  EXPECT_EQ(WrinkleProfile(0.005f, 0.004f), 0.0f);
  EXPECT_NEAR(WrinkleProfile(0.002f, 0.004f), 0.5f, 1e-6f);
  // Zero slope at the rim: the last 1% of the width changes the profile by < 0.03%.
  EXPECT_LT(WrinkleProfile(0.00396f, 0.004f), 3e-4f);
}

TEST(WrinkleBinding, DoesNotReachAcrossAGapOntoAnotherSurface) {
  // Two cylinders 1 mm apart (x offset 21 mm): a ring on the first must not bind the second,
  // though its vertices lie well within the 4 mm width of the curve.
  const CylinderRig c = MakeCylinderRig();
  TriangleMesh m = c.rig.mesh;
  const std::uint32_t n = static_cast<std::uint32_t>(m.positions_m.size());
  for (std::uint32_t v = 0; v < n; ++v)
    m.positions_m.push_back(m.positions_m[v] + glm::vec3(0.021f, 0, 0));
  for (std::size_t i = 0, e = m.indices.size(); i < e; ++i) m.indices.push_back(m.indices[i] + n);
  auto b = BindWrinkleCurves(m.positions_m, m.indices, WrinkleCurveSet{"", {Ring(c.joint_z)}});
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_EQ(b->bound_vertices.size(), 3u * static_cast<std::size_t>(c.segments));
  for (std::uint32_t v : b->bound_vertices) EXPECT_LT(v, n);
}

TEST(WrinkleBinding, RefusesCurvesOffTheSurface) {
  const CylinderRig c = MakeCylinderRig();
  const TriangleMesh& m = c.rig.mesh;
  WrinkleCurve far = Ring(0.05f);  // 5 cm above the cylinder's top cap
  far.name = "far";
  auto b = BindWrinkleCurves(m.positions_m, m.indices, WrinkleCurveSet{"", {Ring(c.joint_z), far}});
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.status().message().find("curves[1] 'far'"), std::string::npos)
      << b.status().message();
  EXPECT_NE(b.status().message().find("from the rest surface"), std::string::npos)
      << b.status().message();
  // The same ring exported in Blender's Z-up space (x, −z, y): caught the same way.
  WrinkleCurve blender = Ring(c.joint_z);
  for (glm::vec3& p : blender.points_m) p = glm::vec3(p.x, -p.z, p.y);
  EXPECT_FALSE(BindWrinkleCurves(m.positions_m, m.indices, WrinkleCurveSet{"", {blender}}).ok());
  // Too many samples for the limit.
  WrinkleBindOptions tight;
  tight.max_samples = 10;
  EXPECT_FALSE(
      BindWrinkleCurves(m.positions_m, m.indices, WrinkleCurveSet{"", {Ring(c.joint_z)}}, tight)
          .ok());
}

TEST(WrinkleJob, UniformCompressionGivesTheArcHeight) {
  const CylinderRig c = MakeCylinderRig();
  const TriangleMesh& m = c.rig.mesh;
  auto field = StretchField::Create(m.positions_m, m.indices);
  ASSERT_TRUE(field.ok());
  auto b = BindWrinkleCurves(m.positions_m, m.indices, WrinkleCurveSet{"", {Ring(c.joint_z)}});
  ASSERT_TRUE(b.ok());
  WrinkleContext context;
  context.Prepare(*b);

  // Bind pose: bit-for-bit unchanged, zero heights.
  const Frame rest = RunFrame(*field, *b, context, m.indices, m.positions_m);
  EXPECT_EQ(
      std::memcmp(rest.out.data(), rest.positions.data(), rest.out.size() * sizeof(glm::vec3)), 0);
  EXPECT_EQ(context.curve_height_m[0], 0.0f);
  for (float h : rest.heights) EXPECT_EQ(h, 0.0f);

  // Compress the whole cylinder along z by 0.8 about the joint: λ across the ring = 0.8.
  std::vector<glm::vec3> p = m.positions_m;
  for (glm::vec3& q : p) q.z = c.joint_z + 0.8f * (q.z - c.joint_z);
  const Frame f = RunFrame(*field, *b, context, m.indices, p);
  EXPECT_NEAR(context.curve_stretch[0], 0.8f, 1e-5f);
  const double h = FoldHeight(SoftenStretch(0.8, WrinkleParams{}.compression_onset), 0.008,
                              FoldParams{0.0006, 0.01});
  EXPECT_NEAR(context.curve_height_m[0], h, 1e-6);
  EXPECT_GT(h, 0.0015);  // ≈ 1.9 mm: a real fold, not a rounding error
  for (std::uint32_t v = 0; v < p.size(); ++v) {
    const glm::vec3 d = f.out[v] - f.positions[v];
    const float dz = std::abs(m.positions_m[v].z - c.joint_z);
    if (dz > 0.004f) {
      EXPECT_EQ(d, glm::vec3(0.0f)) << v;
      continue;
    }
    // Along the (radial) normal, by h · profile.
    const float expected = static_cast<float>(h) * WrinkleProfile(dz, 0.004f);
    EXPECT_NEAR(glm::length(d), expected, 0.02f * static_cast<float>(h)) << v;
    EXPECT_NEAR(glm::dot(d, f.normals[v]), glm::length(d), 1e-7f);
    EXPECT_NEAR(f.heights[v], glm::length(d), 1e-7f);
  }

  // Stretching instead (×1.3): exactly no wrinkle.
  p = m.positions_m;
  for (glm::vec3& q : p) q.z = c.joint_z + 1.3f * (q.z - c.joint_z);
  const Frame s = RunFrame(*field, *b, context, m.indices, p);
  EXPECT_GT(context.curve_stretch[0], 1.29f);
  EXPECT_EQ(std::memcmp(s.out.data(), s.positions.data(), s.out.size() * sizeof(glm::vec3)), 0);
}

// A hand-made binding: one triangle, one vertex reached by two curves, so the Wires blend is
// checked against the formula directly.
struct TwoCurves {
  WrinkleBinding b;
  TwoCurves(float profile0, float profile1) {
    b.vertex_count = 3;
    b.triangle_count = 1;
    for (int i = 0; i < 2; ++i) {
      WrinkleBinding::Curve c;
      c.width_m = 0.004f;
      c.rest_length_m = 0.008f;
      c.fold = FoldParams{0.0, 0.01};
      b.curves.push_back(c);
    }
    b.measure_offsets = {0, 1, 2};
    b.measure_triangles = {0, 0};
    b.measure_weights = {1.0f, 1.0f};
    b.measure_directions = {{1, 0}, {0, 1}};  // curve 0 measures along x, curve 1 along y
    b.bound_vertices = {1};
    b.bound_offsets = {0, 2};
    b.entry_curves = {0, 1};
    b.entry_samples = {0, 0};
    b.entry_distances_m = {0, 0};
    b.entry_profiles = {profile0, profile1};
  }
};

float RunTwoCurves(const TwoCurves& t, SymmetricTensor2 c, float m) {
  const std::vector<SymmetricTensor2> tensors = {c};
  std::vector<glm::vec3> p = {{0, 0, 0}, {0.01f, 0, 0}, {0, 0.01f, 0}};
  const std::vector<glm::vec3> n(3, glm::vec3(0, 0, 1));
  WrinkleContext context;
  context.Prepare(t.b);
  WrinkleJob job;
  job.binding = &t.b;
  job.params.wires_exponent = m;
  job.triangle_tensor = tensors;
  job.in_positions_m = p;
  job.in_normals = n;
  job.out_positions_m = p;  // in place
  job.context = &context;
  EXPECT_TRUE(job.Validate().ok()) << job.Validate().ToString();
  job.Run();
  EXPECT_EQ(p[0], glm::vec3(0.0f));
  EXPECT_EQ(p[2], glm::vec3(0, 0.01f, 0));
  return p[1].z;
}

TEST(WrinkleJob, WiresBlendOfTwoCurves) {
  const TwoCurves t(1.0f, 0.5f);
  const SymmetricTensor2 c{0.81f, 0.0f, 0.64f};  // λ = 0.9 along x, 0.8 along y
  const double onset = WrinkleParams{}.compression_onset;
  const double h0 = FoldHeight(SoftenStretch(0.9, onset), 0.008, FoldParams{0.0, 0.01});
  const double h1 = FoldHeight(SoftenStretch(0.8, onset), 0.008, FoldParams{0.0, 0.01});
  const double a0 = h0 * 1.0, a1 = h1 * 0.5;
  for (float m : {0.0f, 1.0f, 2.0f, 4.0f, 2.5f}) {
    const double expected =
        (std::pow(a0, m + 1) + std::pow(a1, m + 1)) / (std::pow(a0, m) + std::pow(a1, m));
    EXPECT_NEAR(RunTwoCurves(t, c, m), expected, 1e-6 * expected) << "m = " << m;
  }
  // m = 0 is the mean; large m tends to the max.
  EXPECT_NEAR(RunTwoCurves(t, c, 0.0f), 0.5 * (a0 + a1), 1e-8);
  EXPECT_NEAR(RunTwoCurves(t, c, 60.0f), std::max(a0, a1), 1e-3 * std::max(a0, a1));
  // One curve compressed, one stretched: the blend weighs the zero in (m = 1: a0² / a0 = a0).
  EXPECT_NEAR(RunTwoCurves(t, {0.81f, 0.0f, 1.2f}, 1.0f), a0, 1e-8);
  // Neither compressed: the 0/0 of the formula gives exactly 0.
  EXPECT_EQ(RunTwoCurves(t, {1.0f, 0.0f, 1.3f}, 2.0f), 0.0f);
}

TEST(WrinkleJob, ValidateChecksSpans) {
  const TwoCurves t(1.0f, 1.0f);
  const std::vector<SymmetricTensor2> tensors(1);
  std::vector<glm::vec3> p(3), n(3), out(3), small(2), overlap(4);
  WrinkleContext context;
  WrinkleJob job;
  EXPECT_FALSE(job.Validate().ok());  // no binding
  job.binding = &t.b;
  job.triangle_tensor = tensors;
  job.in_positions_m = p;
  job.in_normals = n;
  job.out_positions_m = out;
  job.context = &context;
  EXPECT_FALSE(job.Validate().ok());  // context not prepared
  context.Prepare(t.b);
  EXPECT_TRUE(job.Validate().ok());
  job.out_positions_m = small;
  EXPECT_FALSE(job.Validate().ok());
  job.out_positions_m = std::span<glm::vec3>(overlap).subspan(1);
  job.in_positions_m = std::span<const glm::vec3>(overlap).first(3);
  EXPECT_FALSE(job.Validate().ok());  // partial overlap
  job.in_positions_m = p;
  job.out_positions_m = out;
  job.params.wires_exponent = -1.0f;
  EXPECT_FALSE(job.Validate().ok());
  job.params.wires_exponent = 2.0f;
  job.params.compression_onset = std::nanf("");
  EXPECT_FALSE(job.Validate().ok());
  job.params.compression_onset = 0.01f;
  std::vector<float> heights(2);
  job.out_heights_m = heights;
  EXPECT_FALSE(job.Validate().ok());
  std::vector<SymmetricTensor2> two(2);
  job.out_heights_m = {};
  job.triangle_tensor = two;
  EXPECT_FALSE(job.Validate().ok());
}

}  // namespace
}  // namespace handcast
