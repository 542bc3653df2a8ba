#include "skin/skinning_job.h"

#include <gtest/gtest.h>

#include <glm/gtx/dual_quaternion.hpp>
#include <glm/gtx/norm.hpp>  // before dual_quaternion.hpp, which uses length2 without including it
#include <random>

#include "pose/forward_kinematics.h"
#include "support/test_meshes.h"

namespace handcast {
namespace {

using testing::CylinderRig;
using testing::MakeCylinderRig;

struct Skinned {
  std::vector<glm::vec3> p, n;
};

Skinned Skin(const CylinderRig& c, std::span<const glm::mat4> skin, SkinningMethod method,
             const SkinWeights* weights = nullptr) {
  const SkinWeights& w = weights ? *weights : c.weights;
  Skinned out;
  out.p.resize(c.rig.mesh.vertex_count());
  out.n.resize(c.rig.mesh.vertex_count());
  std::vector<float> scratch(SkinningJob::ScratchFloats(skin.size()));
  SkinningJob job;
  job.method = method;
  job.skin_transforms = skin;
  job.joint_scratch = scratch;
  job.joints = w.joints;
  job.weights = w.weights;
  job.in_positions = c.rig.mesh.positions_m;
  job.in_normals = c.rig.mesh.normals;
  job.out_positions = out.p;
  job.out_normals = out.n;
  EXPECT_TRUE(job.ValidateWeights().ok()) << job.ValidateWeights().ToString();
  job.Run();
  return out;
}

std::vector<glm::mat4> Pose(const CylinderRig& c, const std::vector<glm::vec3>& angles_rad) {
  JointSample s = JointSample::Bind(c.rig.skeleton.joint_count());
  s.angles_rad = angles_rad;
  std::vector<glm::mat4> posed(3), skin(3);
  PoseJob job{&c.rig.skeleton, c.rig.joint_axes, &s, posed, skin};
  EXPECT_TRUE(job.Validate().ok());
  job.Run();
  return skin;
}

std::vector<glm::vec3> Ring(const CylinderRig& c, const std::vector<glm::vec3>& p, int r) {
  std::vector<glm::vec3> ring;
  for (int s = 0; s < c.segments; ++s) ring.push_back(p[c.Vertex(r, s)]);
  return ring;
}

TEST(SkinningJob, BindPoseReproducesRestMeshExactly) {
  const CylinderRig c = MakeCylinderRig();
  const auto skin = Pose(c, {glm::vec3(0), glm::vec3(0), glm::vec3(0)});
  for (auto method : {SkinningMethod::kDualQuaternion, SkinningMethod::kLinear}) {
    const Skinned out = Skin(c, skin, method);
    for (std::size_t v = 0; v < out.p.size(); ++v) {
      ASSERT_EQ(out.p[v], c.rig.mesh.positions_m[v]) << "vertex " << v;
      ASSERT_NEAR(glm::distance(out.n[v], c.rig.mesh.normals[v]), 0.0f, 1e-6f);
    }
  }
}

TEST(SkinningJob, SingleRigidJointMovesVerticesRigidly) {
  CylinderRig c = MakeCylinderRig();
  for (std::size_t i = 0; i < c.weights.weights.size(); i += 4) {  // everything on "upper"
    c.weights.joints[i] = 0;
    c.weights.weights[i] = 1.0f;
    for (int k = 1; k < 4; ++k) {
      c.weights.joints[i + k] = 0;
      c.weights.weights[i + k] = 0.0f;
    }
  }
  const glm::mat4 m = RigidTransform(
      glm::angleAxis(1.1f, glm::normalize(glm::vec3(0.3f, -0.5f, 0.8f))), {0.02f, -0.01f, 0.05f});
  const std::vector<glm::mat4> skin = {m, m, m};
  for (auto method : {SkinningMethod::kDualQuaternion, SkinningMethod::kLinear}) {
    const Skinned out = Skin(c, skin, method);
    const auto& rest = c.rig.mesh.positions_m;
    for (std::size_t v = 0; v < rest.size(); ++v) {
      ASSERT_NEAR(glm::distance(out.p[v], glm::vec3(m * glm::vec4(rest[v], 1.0f))), 0.0f, 1e-6f);
      // Pairwise distances preserved (against a few fixed vertices).
      for (std::size_t u : {std::size_t{0}, rest.size() / 2, rest.size() - 1})
        ASSERT_NEAR(glm::distance(out.p[v], out.p[u]), glm::distance(rest[v], rest[u]), 1e-6f);
      ASSERT_NEAR(glm::distance(out.n[v], glm::mat3(m) * c.rig.mesh.normals[v]), 0.0f, 1e-5f);
    }
  }
}

// A 90° bend at the joint: DQS keeps the cross-section at the joint and the volume; LBS
// collapses (the elbow artefact). Tolerances: DQS within 10% of rest, LBS loses > 25%.
TEST(SkinningJob, NinetyDegreeBendKeepsVolumeUnderDqsNotLbs) {
  const CylinderRig c = MakeCylinderRig();
  const auto skin = Pose(c, {glm::vec3(0), glm::vec3(glm::radians(90.0f), 0, 0), glm::vec3(0)});
  const Skinned dqs = Skin(c, skin, SkinningMethod::kDualQuaternion);
  const Skinned lbs = Skin(c, skin, SkinningMethod::kLinear);
  const int joint_ring = (c.rings - 1) / 2;
  const double rest_area = testing::LoopArea(Ring(c, c.rig.mesh.positions_m, joint_ring));
  const double dqs_area = testing::LoopArea(Ring(c, dqs.p, joint_ring));
  const double lbs_area = testing::LoopArea(Ring(c, lbs.p, joint_ring));
  EXPECT_NEAR(dqs_area / rest_area, 1.0, 0.10);
  EXPECT_LT(lbs_area / rest_area, 0.75);
  const double rest_vol = testing::MeshVolume(c.rig.mesh.positions_m, c.rig.mesh.indices);
  const double dqs_vol = testing::MeshVolume(dqs.p, c.rig.mesh.indices);
  const double lbs_vol = testing::MeshVolume(lbs.p, c.rig.mesh.indices);
  EXPECT_NEAR(dqs_vol / rest_vol, 1.0, 0.05);
  EXPECT_LT(lbs_vol / rest_vol, dqs_vol / rest_vol - 0.02);
}

// Twist by 120° about the bone: LBS pinches the joint ring (candy wrapper), DQS does not.
TEST(SkinningJob, TwistDoesNotCandyWrapUnderDqs) {
  const CylinderRig c = MakeCylinderRig();
  const auto skin = Pose(c, {glm::vec3(0), glm::vec3(0, 0, glm::radians(120.0f)), glm::vec3(0)});
  const Skinned dqs = Skin(c, skin, SkinningMethod::kDualQuaternion);
  const Skinned lbs = Skin(c, skin, SkinningMethod::kLinear);
  const int joint_ring = (c.rings - 1) / 2;
  const double rest_area = testing::LoopArea(Ring(c, c.rig.mesh.positions_m, joint_ring));
  EXPECT_NEAR(testing::LoopArea(Ring(c, dqs.p, joint_ring)) / rest_area, 1.0, 0.02);
  EXPECT_LT(testing::LoopArea(Ring(c, lbs.p, joint_ring)) / rest_area, 0.35);  // cos²(60°) = 0.25
}

// Independent reference: glm's dual quaternions, the largest weight as the pivot, both parts
// divided by ‖b0‖, applied through glm's 3x4 matrix conversion.
glm::vec3 ReferenceDqs(std::span<const glm::mat4> skin, const std::uint16_t* j, const float* w,
                       glm::vec3 p) {
  int pivot = 0;
  for (int k = 1; k < 4; ++k)
    if (w[k] > w[pivot]) pivot = k;
  auto to_dq = [](const glm::mat4& m) {
    return glm::dualquat(glm::normalize(glm::quat_cast(glm::mat3(m))), glm::vec3(m[3]));
  };
  const glm::dualquat q_pivot = to_dq(skin[j[pivot]]);
  glm::quat real(0, 0, 0, 0), dual(0, 0, 0, 0);
  for (int k = 0; k < 4; ++k) {
    glm::dualquat q = to_dq(skin[j[k]]);
    const float s = glm::dot(q.real, q_pivot.real) < 0.0f ? -1.0f : 1.0f;
    real = real + q.real * (s * w[k]);
    dual = dual + q.dual * (s * w[k]);
  }
  const float len = glm::length(real);
  const glm::dualquat c(real / len, dual / len);
  const glm::mat3x4 m = glm::mat3x4_cast(c);
  return glm::vec3(glm::vec4(p, 1.0f) * m);
}

TEST(SkinningJob, DqsMatchesIndependentReferenceOnRandomPoses) {
  std::mt19937 rng(1234);
  std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
  const int joints = 6;
  const std::size_t n = 2003;  // not a multiple of 8: the SIMD body and the scalar tail both run
  std::vector<glm::vec3> rest(n), out(n);
  std::vector<std::uint16_t> ji(4 * n);
  std::vector<float> wi(4 * n);
  for (std::size_t v = 0; v < n; ++v) {
    rest[v] = 0.05f * glm::vec3(unit(rng), unit(rng), unit(rng));
    std::vector<std::pair<int, float>> cand;
    for (int k = 0; k < 4; ++k)
      cand.emplace_back((v * 7 + static_cast<std::size_t>(k) * 3) % joints,
                        0.05f + std::fabs(unit(rng)));
    PackInfluences(cand, 0.0f, &ji[4 * v], &wi[4 * v]);
  }
  std::vector<float> scratch(SkinningJob::ScratchFloats(joints));
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<glm::mat4> skin;
    for (int j = 0; j < joints; ++j) {
      const glm::vec3 axis =
          glm::normalize(glm::vec3(unit(rng), unit(rng), unit(rng)) + glm::vec3(0, 0, 1e-3f));
      skin.push_back(RigidTransform(glm::angleAxis(1.5f * unit(rng), axis),
                                    0.03f * glm::vec3(unit(rng), unit(rng), unit(rng))));
    }
    SkinningJob job;
    job.skin_transforms = skin;
    job.joint_scratch = scratch;
    job.joints = ji;
    job.weights = wi;
    job.in_positions = rest;
    job.out_positions = out;
    ASSERT_TRUE(job.ValidateWeights().ok());
    job.Run();
    for (std::size_t v = 0; v < n; ++v)
      ASSERT_NEAR(glm::distance(out[v], ReferenceDqs(skin, &ji[4 * v], &wi[4 * v], rest[v])), 0.0f,
                  1e-6f)
          << "trial " << trial << " vertex " << v;
  }
}

TEST(SkinningJob, AntipodalDualQuaternionsGiveIdenticalOutput) {
  const CylinderRig c = MakeCylinderRig();
  const auto skin = Pose(
      c, {glm::vec3(0.2f, 0.1f, 0.3f), glm::vec3(glm::radians(100.0f), 0.2f, -0.4f), glm::vec3(0)});
  std::vector<DualQuat> dq, flipped;
  for (const auto& m : skin) dq.push_back(DualQuat::FromRigid(m));
  flipped = dq;
  flipped[1].real = -flipped[1].real;  // -q̂: the same rigid motion
  flipped[1].dual = -flipped[1].dual;
  std::vector<float> scratch(SkinningJob::ScratchFloats(3));
  auto run = [&](std::span<const DualQuat> joints) {
    std::vector<glm::vec3> p(c.rig.mesh.vertex_count()), n(p.size());
    SkinningJob job;
    job.joint_dual_quats = joints;
    job.joint_scratch = scratch;
    job.joints = c.weights.joints;
    job.weights = c.weights.weights;
    job.in_positions = c.rig.mesh.positions_m;
    job.in_normals = c.rig.mesh.normals;
    job.out_positions = p;
    job.out_normals = n;
    EXPECT_TRUE(job.Validate().ok());
    job.Run();
    return std::make_pair(p, n);
  };
  const auto a = run(dq), b = run(flipped);
  for (std::size_t v = 0; v < a.first.size(); ++v) {
    ASSERT_NEAR(glm::distance(a.first[v], b.first[v]), 0.0f, 1e-7f) << v;
    ASSERT_NEAR(glm::distance(a.second[v], b.second[v]), 0.0f, 1e-6f) << v;
  }
}

// The seed's step 3 (bε / ‖bε‖) would give every translation length 2; a two-bone blend of
// pure translations must give the weighted translation exactly.
TEST(SkinningJob, NormalisationKeepsTranslationExact) {
  const std::vector<glm::mat4> skin = {RigidTransform(glm::quat(1, 0, 0, 0), {0.01f, 0, 0}),
                                       RigidTransform(glm::quat(1, 0, 0, 0), {0, 0.03f, 0})};
  const std::vector<glm::vec3> rest = {glm::vec3(0.001f, 0.002f, 0.003f)};
  std::vector<glm::vec3> out(1);
  const std::vector<std::uint16_t> ji = {1, 0, 0, 0};
  const std::vector<float> wi = {0.75f, 0.25f, 0, 0};
  std::vector<float> scratch(SkinningJob::ScratchFloats(2));
  SkinningJob job;
  job.skin_transforms = skin;
  job.joint_scratch = scratch;
  job.joints = ji;
  job.weights = wi;
  job.in_positions = rest;
  job.out_positions = out;
  ASSERT_TRUE(job.Validate().ok());
  job.Run();
  EXPECT_NEAR(glm::distance(out[0], rest[0] + glm::vec3(0.0025f, 0.0225f, 0.0f)), 0.0f, 1e-7f);
}

TEST(SkinningJob, ValidateRefusesBadSpans) {
  const CylinderRig c = MakeCylinderRig();
  const auto skin = Pose(c, {glm::vec3(0), glm::vec3(0), glm::vec3(0)});
  std::vector<glm::vec3> out(c.rig.mesh.vertex_count() - 1);
  std::vector<float> scratch(SkinningJob::ScratchFloats(3));
  SkinningJob job;
  job.skin_transforms = skin;
  job.joint_scratch = scratch;
  job.joints = c.weights.joints;
  job.weights = c.weights.weights;
  job.in_positions = c.rig.mesh.positions_m;
  job.out_positions = out;
  EXPECT_FALSE(job.Validate().ok());
  std::vector<float> small(4);
  job.joint_scratch = small;
  EXPECT_FALSE(job.Validate().ok());
  std::vector<glm::vec3> ok_out(c.rig.mesh.vertex_count());
  job.joint_scratch = scratch;
  job.out_positions = ok_out;
  EXPECT_TRUE(job.Validate().ok());
  SkinWeights bad = c.weights;
  bad.joints[0] = 7;
  bad.weights[0] = 1.0f;
  job.joints = bad.joints;
  EXPECT_FALSE(job.ValidateWeights().ok());
}

}  // namespace
}  // namespace handcast
