#include "skin/skinning_job.h"

#include <cmath>

#include <glm/gtc/quaternion.hpp>

namespace handcast {
namespace {

constexpr int kInfluences = 4;

// Joint table for DQS: 8 floats per joint (q0.w, q0.x, q0.y, q0.z, qε.w, qε.x, qε.y, qε.z),
// padded to kScratchFloatsPerJoint.
void PrepareDualQuaternions(std::span<const glm::mat4> m, float* out) {
  for (std::size_t j = 0; j < m.size(); ++j) {
    const glm::quat r = glm::normalize(glm::quat_cast(glm::mat3(m[j])));
    const glm::vec3 t(m[j][3]);
    // qε = ½ (0, t) q0
    const float dw = -0.5f * (t.x * r.x + t.y * r.y + t.z * r.z);
    const float dx = 0.5f * (t.x * r.w + t.y * r.z - t.z * r.y);
    const float dy = 0.5f * (-t.x * r.z + t.y * r.w + t.z * r.x);
    const float dz = 0.5f * (t.x * r.y - t.y * r.x + t.z * r.w);
    float* o = out + j * SkinningJob::kScratchFloatsPerJoint;
    o[0] = r.w; o[1] = r.x; o[2] = r.y; o[3] = r.z;
    o[4] = dw;  o[5] = dx;  o[6] = dy;  o[7] = dz;
  }
}

void CopyDualQuaternions(std::span<const DualQuat> dq, float* out) {
  for (std::size_t j = 0; j < dq.size(); ++j) {
    float* o = out + j * SkinningJob::kScratchFloatsPerJoint;
    const glm::quat& r = dq[j].real;
    const glm::quat& d = dq[j].dual;
    o[0] = r.w; o[1] = r.x; o[2] = r.y; o[3] = r.z;
    o[4] = d.w; o[5] = d.x; o[6] = d.y; o[7] = d.z;
  }
}

// Joint table for LBS: the top 3 rows of each matrix, row-major (12 floats per joint).
void PrepareMatrices(std::span<const glm::mat4> m, float* out) {
  for (std::size_t j = 0; j < m.size(); ++j) {
    float* o = out + j * SkinningJob::kScratchFloatsPerJoint;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) o[r * 4 + c] = m[j][c][r];
  }
}

#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__) && !defined(__SANITIZE_ADDRESS__)
#define HANDCAST_MULTIVERSION __attribute__((target_clones("avx2,fma", "default")))
#else
#define HANDCAST_MULTIVERSION
#endif

HANDCAST_MULTIVERSION
void SkinDqs(const float* __restrict table, const std::uint16_t* __restrict joints,
             const float* __restrict weights, const float* __restrict in_p,
             const float* __restrict in_n, float* __restrict out_p, float* __restrict out_n,
             std::size_t count) {
  for (std::size_t v = 0; v < count; ++v) {
    const std::uint16_t* jv = joints + v * kInfluences;
    const float* wv = weights + v * kInfluences;
    // Blend (Kavan eq. 4): b̂ = Σ ±w_i q̂_i, each flipped into the hemisphere of the running sum.
    const float* q = table + std::size_t{jv[0]} * SkinningJob::kScratchFloatsPerJoint;
    float b0w = wv[0] * q[0], b0x = wv[0] * q[1], b0y = wv[0] * q[2], b0z = wv[0] * q[3];
    float bew = wv[0] * q[4], bex = wv[0] * q[5], bey = wv[0] * q[6], bez = wv[0] * q[7];
    for (int k = 1; k < kInfluences; ++k) {
      q = table + std::size_t{jv[k]} * SkinningJob::kScratchFloatsPerJoint;
      const float dot = b0w * q[0] + b0x * q[1] + b0y * q[2] + b0z * q[3];
      const float w = dot < 0.0f ? -wv[k] : wv[k];
      b0w += w * q[0]; b0x += w * q[1]; b0y += w * q[2]; b0z += w * q[3];
      bew += w * q[4]; bex += w * q[5]; bey += w * q[6]; bez += w * q[7];
    }
    // Both parts by ‖b0‖ (shared/docs/algorithms.md §1).
    const float inv = 1.0f / std::sqrt(b0w * b0w + b0x * b0x + b0y * b0y + b0z * b0z);
    const float a0 = b0w * inv, dx0 = b0x * inv, dy0 = b0y * inv, dz0 = b0z * inv;
    const float ae = bew * inv, dxe = bex * inv, dye = bey * inv, dze = bez * inv;

    const float px = in_p[3 * v], py = in_p[3 * v + 1], pz = in_p[3 * v + 2];
    // t = d0 × v + a0 v;  v' = v + 2 d0 × t + 2 (a0 dε − aε d0 + d0 × dε)
    float tx = dy0 * pz - dz0 * py + a0 * px;
    float ty = dz0 * px - dx0 * pz + a0 * py;
    float tz = dx0 * py - dy0 * px + a0 * pz;
    const float trx = a0 * dxe - ae * dx0 + (dy0 * dze - dz0 * dye);
    const float try_ = a0 * dye - ae * dy0 + (dz0 * dxe - dx0 * dze);
    const float trz = a0 * dze - ae * dz0 + (dx0 * dye - dy0 * dxe);
    out_p[3 * v] = px + 2.0f * (dy0 * tz - dz0 * ty + trx);
    out_p[3 * v + 1] = py + 2.0f * (dz0 * tx - dx0 * tz + try_);
    out_p[3 * v + 2] = pz + 2.0f * (dx0 * ty - dy0 * tx + trz);
    if (in_n) {
      const float nx = in_n[3 * v], ny = in_n[3 * v + 1], nz = in_n[3 * v + 2];
      tx = dy0 * nz - dz0 * ny + a0 * nx;
      ty = dz0 * nx - dx0 * nz + a0 * ny;
      tz = dx0 * ny - dy0 * nx + a0 * nz;
      out_n[3 * v] = nx + 2.0f * (dy0 * tz - dz0 * ty);
      out_n[3 * v + 1] = ny + 2.0f * (dz0 * tx - dx0 * tz);
      out_n[3 * v + 2] = nz + 2.0f * (dx0 * ty - dy0 * tx);
    }
  }
}

HANDCAST_MULTIVERSION
void SkinLbs(const float* __restrict table, const std::uint16_t* __restrict joints,
             const float* __restrict weights, const float* __restrict in_p,
             const float* __restrict in_n, float* __restrict out_p, float* __restrict out_n,
             std::size_t count) {
  for (std::size_t v = 0; v < count; ++v) {
    float m[12] = {};
    for (int k = 0; k < kInfluences; ++k) {
      const float* t = table + std::size_t{joints[v * kInfluences + k]} * SkinningJob::kScratchFloatsPerJoint;
      const float w = weights[v * kInfluences + k];
      for (int i = 0; i < 12; ++i) m[i] += w * t[i];
    }
    const float px = in_p[3 * v], py = in_p[3 * v + 1], pz = in_p[3 * v + 2];
    out_p[3 * v] = m[0] * px + m[1] * py + m[2] * pz + m[3];
    out_p[3 * v + 1] = m[4] * px + m[5] * py + m[6] * pz + m[7];
    out_p[3 * v + 2] = m[8] * px + m[9] * py + m[10] * pz + m[11];
    if (in_n) {
      // The blended matrix is not rigid: normals take its inverse transpose, which is
      // proportional to the cofactor matrix; renormalise.
      const float nx = in_n[3 * v], ny = in_n[3 * v + 1], nz = in_n[3 * v + 2];
      const float c00 = m[5] * m[10] - m[6] * m[9], c01 = m[6] * m[8] - m[4] * m[10], c02 = m[4] * m[9] - m[5] * m[8];
      const float c10 = m[2] * m[9] - m[1] * m[10], c11 = m[0] * m[10] - m[2] * m[8], c12 = m[1] * m[8] - m[0] * m[9];
      const float c20 = m[1] * m[6] - m[2] * m[5], c21 = m[2] * m[4] - m[0] * m[6], c22 = m[0] * m[5] - m[1] * m[4];
      const float ox = c00 * nx + c01 * ny + c02 * nz;
      const float oy = c10 * nx + c11 * ny + c12 * nz;
      const float oz = c20 * nx + c21 * ny + c22 * nz;
      const float len2 = ox * ox + oy * oy + oz * oz;
      const float inv = len2 > 0.0f ? 1.0f / std::sqrt(len2) : 0.0f;
      out_n[3 * v] = ox * inv;
      out_n[3 * v + 1] = oy * inv;
      out_n[3 * v + 2] = oz * inv;
    }
  }
}

}  // namespace

Status SkinningJob::Validate() const {
  const std::size_t n = in_positions.size();
  const std::size_t jc = joint_count();
  if (jc == 0) return InvalidArgument("skinning job: no joints");
  if (!joint_dual_quats.empty() && (!skin_transforms.empty() || method != SkinningMethod::kDualQuaternion))
    return InvalidArgument("skinning job: joint_dual_quats is for DQS, instead of skin_transforms");
  if (joint_scratch.size() < jc * kScratchFloatsPerJoint)
    return InvalidArgument("skinning job: joint_scratch holds fewer than 12 floats per joint");
  if (joints.size() != 4 * n || weights.size() != 4 * n)
    return InvalidArgument("skinning job: joints/weights must hold 4 entries per vertex");
  if (out_positions.size() != n) return InvalidArgument("skinning job: out_positions size differs from in_positions");
  if (in_normals.size() != out_normals.size() || (!in_normals.empty() && in_normals.size() != n))
    return InvalidArgument("skinning job: normals in and out must both be empty or vertex count");
  return Status::Ok();
}

Status SkinningJob::ValidateWeights() const {
  HANDCAST_RETURN_IF_ERROR(Validate());
  const std::size_t jc = joint_count();
  for (std::size_t v = 0; v < in_positions.size(); ++v) {
    float sum = 0.0f;
    for (int k = 0; k < kInfluences; ++k) {
      const std::size_t i = 4 * v + static_cast<std::size_t>(k);
      if (joints[i] >= jc) return InvalidArgument("skinning job: vertex " + std::to_string(v) + " names joint " + std::to_string(joints[i]));
      if (!(weights[i] >= 0.0f)) return InvalidArgument("skinning job: vertex " + std::to_string(v) + " has a negative weight");
      if (k > 0 && weights[i] > weights[4 * v]) return InvalidArgument("skinning job: vertex " + std::to_string(v) + ": slot 0 must hold the largest weight");
      sum += weights[i];
    }
    if (std::fabs(sum - 1.0f) > 1e-3f) return InvalidArgument("skinning job: vertex " + std::to_string(v) + " weights sum to " + std::to_string(sum));
  }
  return Status::Ok();
}

void SkinningJob::Run() const {
  const auto* in_p = reinterpret_cast<const float*>(in_positions.data());
  const auto* in_n = in_normals.empty() ? nullptr : reinterpret_cast<const float*>(in_normals.data());
  auto* out_p = reinterpret_cast<float*>(out_positions.data());
  auto* out_n = out_normals.empty() ? nullptr : reinterpret_cast<float*>(out_normals.data());
  if (method == SkinningMethod::kDualQuaternion) {
    if (joint_dual_quats.empty()) PrepareDualQuaternions(skin_transforms, joint_scratch.data());
    else CopyDualQuaternions(joint_dual_quats, joint_scratch.data());
    SkinDqs(joint_scratch.data(), joints.data(), weights.data(), in_p, in_n, out_p, out_n, in_positions.size());
  } else {
    PrepareMatrices(skin_transforms, joint_scratch.data());
    SkinLbs(joint_scratch.data(), joints.data(), weights.data(), in_p, in_n, out_p, out_n, in_positions.size());
  }
}

}  // namespace handcast
