#include "wrinkle/stretch_field.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>
#include <vector>

namespace handcast {
namespace {

// A scalene rest triangle whose first edge is not along an axis, so the triangle's own frame
// differs from world axes and the test sees the frame handling.
const std::vector<glm::vec3> kRest = {
    {0.001f, 0.002f, 0.0f}, {0.011f, 0.005f, 0.0f}, {0.004f, 0.012f, 0.0f}};
const std::vector<std::uint32_t> kTri = {0, 1, 2};

struct Result {
  SymmetricTensor2 c;
  PrincipalStretches s;
  glm::vec3 compression_dir;  // rest-space 3D
  std::vector<float> vertex_compression;
};

Result Measure(const std::vector<glm::vec3>& rest,
               const std::function<glm::vec3(glm::vec3)>& deform) {
  auto field = StretchField::Create(rest, kTri);
  EXPECT_TRUE(field.ok()) << field.status().ToString();
  std::vector<glm::vec3> deformed;
  for (const glm::vec3& p : rest) deformed.push_back(deform(p));
  Result r;
  r.vertex_compression.resize(rest.size());
  std::vector<SymmetricTensor2> c(1);
  std::vector<PrincipalStretches> s(1);
  std::vector<glm::vec3> dir(1);
  std::vector<float> tri_comp(1);
  StretchFieldJob job{&*field, deformed, c, s, dir, r.vertex_compression, {}, tri_comp};
  EXPECT_TRUE(job.Validate().ok()) << job.Validate().ToString();
  job.Run();
  r.c = c[0];
  r.s = s[0];
  r.compression_dir = dir[0];
  return r;
}

// |cos| of the angle between two directions (eigenvectors have no sign).
float Alignment(const glm::vec3& a, const glm::vec3& b) {
  return std::abs(glm::dot(glm::normalize(a), glm::normalize(b)));
}

TEST(StretchField, PureStretchAlongX) {
  const Result r = Measure(kRest, [](glm::vec3 p) { return glm::vec3(1.2f * p.x, p.y, p.z); });
  EXPECT_NEAR(r.s.lambda_min, 1.0f, 1e-5f);
  EXPECT_NEAR(r.s.lambda_max, 1.2f, 1e-5f);
  auto field = StretchField::Create(kRest, kTri);
  EXPECT_GT(Alignment(field->RestDirection(0, r.s.dir_max), {1, 0, 0}), 0.99999f);
  EXPECT_GT(Alignment(r.compression_dir, {0, 1, 0}), 0.9999f);
  for (float c : r.vertex_compression) EXPECT_LT(c, 1e-5f);  // stretched: no compression
}

TEST(StretchField, PureCompressionAlongY) {
  const Result r = Measure(kRest, [](glm::vec3 p) { return glm::vec3(p.x, 0.8f * p.y, p.z); });
  EXPECT_NEAR(r.s.lambda_min, 0.8f, 1e-5f);
  EXPECT_NEAR(r.s.lambda_max, 1.0f, 1e-5f);
  EXPECT_GT(Alignment(r.compression_dir, {0, 1, 0}), 0.99999f);
  for (float c : r.vertex_compression) EXPECT_NEAR(c, 0.2f, 1e-5f);
  // The ratio along a given rest direction: sqrt(dᵀCd).
  auto field = StretchField::Create(kRest, kTri);
  const glm::vec3 e1 = field->RestDirection(0, {1, 0}), e2 = field->RestDirection(0, {0, 1});
  auto along = [&](glm::vec3 d) {
    d = glm::normalize(d);
    return StretchAlong(r.c, {glm::dot(d, e1), glm::dot(d, e2)});
  };
  EXPECT_NEAR(along({0, 1, 0}), 0.8f, 1e-5f);
  EXPECT_NEAR(along({1, 0, 0}), 1.0f, 1e-5f);
  EXPECT_NEAR(along({1, 1, 0}), std::sqrt(0.5f * 1.0f + 0.5f * 0.64f), 1e-5f);
}

TEST(StretchField, RigidMotionIsNoStretch) {
  const glm::quat q = glm::angleAxis(2.1f, glm::normalize(glm::vec3(0.3f, -0.8f, 0.5f)));
  const Result r =
      Measure(kRest, [&](glm::vec3 p) { return q * p + glm::vec3(0.3f, -0.1f, 0.05f); });
  EXPECT_NEAR(r.s.lambda_min, 1.0f, 1e-4f);
  EXPECT_NEAR(r.s.lambda_max, 1.0f, 1e-4f);
  for (float c : r.vertex_compression) EXPECT_LT(c, 1e-4f);
}

TEST(StretchField, RotationWithCompressionAtAnAngle) {
  // Compress by 0.7 along u = (cos 30°, sin 30°, 0), keep the in-plane perpendicular, then
  // rotate the whole triangle rigidly: λ = (0.7, 1) and λ1's rest direction is u.
  const glm::vec3 u(std::cos(0.5236f), std::sin(0.5236f), 0.0f);
  const glm::quat q = glm::angleAxis(-0.9f, glm::normalize(glm::vec3(1.0f, 0.4f, 0.2f)));
  const Result r = Measure(kRest, [&](glm::vec3 p) { return q * (p - 0.3f * glm::dot(p, u) * u); });
  EXPECT_NEAR(r.s.lambda_min, 0.7f, 1e-4f);
  EXPECT_NEAR(r.s.lambda_max, 1.0f, 1e-4f);
  EXPECT_GT(Alignment(r.compression_dir, u), 0.9999f);
}

TEST(StretchField, TiltedRestTriangle) {
  // A rest triangle out of every axis plane, compressed by 0.6 along its own in-plane
  // direction w: the field works in each triangle's frame, not in world xy.
  const glm::quat tilt = glm::angleAxis(0.7f, glm::normalize(glm::vec3(0.2f, 1.0f, -0.4f)));
  std::vector<glm::vec3> rest;
  for (const glm::vec3& p : kRest) rest.push_back(tilt * p);
  const glm::vec3 w = tilt * glm::normalize(glm::vec3(1.0f, -2.0f, 0.0f));
  const Result r = Measure(rest, [&](glm::vec3 p) { return p - 0.4f * glm::dot(p, w) * w; });
  EXPECT_NEAR(r.s.lambda_min, 0.6f, 1e-4f);
  EXPECT_NEAR(r.s.lambda_max, 1.0f, 1e-4f);
  EXPECT_GT(Alignment(r.compression_dir, w), 0.9999f);
}

TEST(StretchField, DecomposeHandlesIsotropicAndOffDiagonal) {
  const PrincipalStretches iso = DecomposeStretch({0.81f, 0.0f, 0.81f});
  EXPECT_NEAR(iso.lambda_min, 0.9f, 1e-6f);
  EXPECT_NEAR(iso.lambda_max, 0.9f, 1e-6f);
  EXPECT_NEAR(glm::length(iso.dir_min), 1.0f, 1e-6f);
  // [[1, 0.5], [0.5, 1]]: eigenvalues 0.5 and 1.5 along (1, −1) and (1, 1).
  const PrincipalStretches s = DecomposeStretch({1.0f, 0.5f, 1.0f});
  EXPECT_NEAR(s.lambda_min, std::sqrt(0.5f), 1e-6f);
  EXPECT_NEAR(s.lambda_max, std::sqrt(1.5f), 1e-6f);
  EXPECT_NEAR(std::abs(s.dir_min.x - s.dir_min.y), std::sqrt(2.0f), 1e-5f);
  EXPECT_NEAR(std::abs(glm::dot(s.dir_min, s.dir_max)), 0.0f, 1e-6f);
  // Negative eigenvalues cannot come from FᵀF, but must not produce NaN.
  const PrincipalStretches neg = DecomposeStretch({-1.0f, 0.0f, 1.0f});
  EXPECT_EQ(neg.lambda_min, 0.0f);
}

TEST(StretchField, BindPoseAndDegenerateTriangles) {
  // Two triangles sharing an edge, plus a degenerate one (collinear): identity everywhere.
  const std::vector<glm::vec3> rest = {
      {0, 0, 0}, {0.01f, 0, 0}, {0, 0.01f, 0}, {0.01f, 0.01f, 0.002f}, {0.02f, 0, 0}};
  const std::vector<std::uint32_t> idx = {0, 1, 2, 1, 3, 2, 0, 1, 4};
  auto field = StretchField::Create(rest, idx);
  ASSERT_TRUE(field.ok());
  EXPECT_EQ(field->triangle_areas_m2()[2], 0.0f);
  std::vector<SymmetricTensor2> c(3);
  std::vector<float> comp(rest.size()), tri_comp(3);
  StretchFieldJob job{&*field, rest, c, {}, {}, comp, {}, {}};
  EXPECT_FALSE(job.Validate().ok());  // the vertex map needs the per-triangle scratch
  job.triangle_compression = tri_comp;
  ASSERT_TRUE(job.Validate().ok());
  job.Run();
  for (const SymmetricTensor2& t : c) {
    EXPECT_NEAR(t.xx, 1.0f, 1e-6f);
    EXPECT_NEAR(t.xy, 0.0f, 1e-6f);
    EXPECT_NEAR(t.yy, 1.0f, 1e-6f);
  }
  for (float v : comp) EXPECT_LT(v, 1e-6f);
  EXPECT_EQ(comp[4], 0.0f);  // only on the degenerate triangle: weight 0
  EXPECT_EQ(tri_comp[2], 0.0f);
}

TEST(StretchField, SubsetComputesOnlyThoseTriangles) {
  const std::vector<glm::vec3> rest = {
      {0, 0, 0}, {0.01f, 0, 0}, {0, 0.01f, 0}, {0.01f, 0.01f, 0.002f}};
  const std::vector<std::uint32_t> idx = {0, 1, 2, 1, 3, 2};
  auto field = StretchField::Create(rest, idx);
  ASSERT_TRUE(field.ok());
  std::vector<glm::vec3> p = rest;
  for (glm::vec3& q : p) q.y *= 0.7f;
  std::vector<SymmetricTensor2> all(2), some(2, SymmetricTensor2{7.0f, 7.0f, 7.0f});
  StretchFieldJob full{&*field, p, all, {}, {}, {}, {}, {}};
  full.Run();
  const std::vector<std::uint32_t> subset = {1};
  StretchFieldJob part{&*field, p, some, {}, {}, {}, subset, {}};
  ASSERT_TRUE(part.Validate().ok()) << part.Validate().ToString();
  part.Run();
  EXPECT_EQ(some[0].xx, 7.0f);  // untouched
  EXPECT_EQ(some[1].xx, all[1].xx);
  EXPECT_EQ(some[1].xy, all[1].xy);
  EXPECT_EQ(some[1].yy, all[1].yy);
  std::vector<float> comp(4), tri_comp(2);
  StretchFieldJob bad{&*field, p, some, {}, {}, comp, subset, tri_comp};
  EXPECT_FALSE(bad.Validate().ok());  // the map needs every triangle
  const std::vector<std::uint32_t> out_of_range = {2};
  StretchFieldJob bad2{&*field, p, some, {}, {}, {}, out_of_range, {}};
  EXPECT_FALSE(bad2.Validate().ok());
}

TEST(StretchField, RefusesBadInputAndSizes) {
  EXPECT_FALSE(StretchField::Create(kRest, std::vector<std::uint32_t>{0, 1}).ok());
  EXPECT_FALSE(StretchField::Create(kRest, std::vector<std::uint32_t>{0, 1, 3}).ok());
  std::vector<glm::vec3> bad = kRest;
  bad[1].y = std::nanf("");
  EXPECT_FALSE(StretchField::Create(bad, kTri).ok());
  auto field = StretchField::Create(kRest, kTri);
  std::vector<SymmetricTensor2> c(1), c2(2);
  std::vector<glm::vec3> short_positions(2);
  std::vector<float> short_compression(2);
  auto job = [&](const StretchField* f, std::span<const glm::vec3> p,
                 std::span<SymmetricTensor2> t) {
    StretchFieldJob j;
    j.field = f;
    j.positions_m = p;
    j.triangle_tensor = t;
    return j;
  };
  EXPECT_FALSE(job(&*field, short_positions, c).Validate().ok());
  EXPECT_FALSE(job(&*field, kRest, c2).Validate().ok());
  EXPECT_FALSE(job(nullptr, kRest, c).Validate().ok());
  EXPECT_TRUE(job(&*field, kRest, c).Validate().ok());
  StretchFieldJob with_vertex = job(&*field, kRest, c);
  with_vertex.vertex_compression = short_compression;
  EXPECT_FALSE(with_vertex.Validate().ok());
}

}  // namespace
}  // namespace handcast
