#include "skin/skinning_job.h"

#include <cmath>
#include <cstdlib>
#include <glm/gtc/quaternion.hpp>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace handcast {
namespace {

constexpr int kInfluences = 4;

// Joint table for DQS, structure of arrays: T[c * J + j] is component c of joint j's unit dual
// quaternion (c = q0.w, q0.x, q0.y, q0.z, qε.w, qε.x, qε.y, qε.z). Then the J×J sign table
// S[a * J + b] = ±1, the sign that brings joint b's rotation into joint a's hemisphere: each
// vertex pivots on its slot 0, its largest weight, so a tiny weight never picks the hemisphere.
void PrepareDualQuaternions(std::span<const glm::mat4> m, std::span<const DualQuat> dq,
                            float* out) {
  const std::size_t J = dq.empty() ? m.size() : dq.size();
  for (std::size_t j = 0; j < J; ++j) {
    glm::quat r, d;
    if (dq.empty()) {
      r = glm::normalize(glm::quat_cast(glm::mat3(m[j])));
      const glm::vec3 t(m[j][3]);
      // qε = ½ (0, t) q0
      d = glm::quat(
          -0.5f * (t.x * r.x + t.y * r.y + t.z * r.z), 0.5f * (t.x * r.w + t.y * r.z - t.z * r.y),
          0.5f * (-t.x * r.z + t.y * r.w + t.z * r.x), 0.5f * (t.x * r.y - t.y * r.x + t.z * r.w));
    } else {
      r = dq[j].real;
      d = dq[j].dual;
    }
    const float c[8] = {r.w, r.x, r.y, r.z, d.w, d.x, d.y, d.z};
    for (std::size_t k = 0; k < 8; ++k) out[k * J + j] = c[k];
  }
  float* sign = out + 8 * J;
  for (std::size_t a = 0; a < J; ++a)
    for (std::size_t b = 0; b < J; ++b) {
      const float dot = out[a] * out[b] + out[J + a] * out[J + b] +
                        out[2 * J + a] * out[2 * J + b] + out[3 * J + a] * out[3 * J + b];
      sign[a * J + b] = dot < 0.0f ? -1.0f : 1.0f;
    }
}

// Joint table for LBS: the top 3 rows of each matrix, row-major (12 floats per joint).
void PrepareMatrices(std::span<const glm::mat4> m, float* out) {
  for (std::size_t j = 0; j < m.size(); ++j) {
    float* o = out + j * 12;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) o[r * 4 + c] = m[j][c][r];
  }
}

struct SkinArgs {
  const float* table;
  std::size_t J;
  const std::uint16_t* joints;
  const float* weights;
  const float* in_p;
  const float* in_n;  // may be null
  float* out_p;
  float* out_n;
};

// Vertices [begin, end), one at a time.
void SkinDqsScalar(const SkinArgs& a, std::size_t begin, std::size_t end) {
  const float* T = a.table;
  const float* S = a.table + 8 * a.J;
  const std::size_t J = a.J;
  for (std::size_t v = begin; v < end; ++v) {
    const std::uint16_t* jv = a.joints + v * kInfluences;
    const float* wv = a.weights + v * kInfluences;
    // Blend (Kavan et al. 2008, eq. 4), each influence flipped into slot 0's hemisphere.
    const std::size_t row = std::size_t{jv[0]} * J;
    const float w[4] = {wv[0], wv[1] * S[row + jv[1]], wv[2] * S[row + jv[2]],
                        wv[3] * S[row + jv[3]]};
    float b[8];
    for (std::size_t c = 0; c < 8; ++c) {
      const float* t = T + c * J;
      b[c] = ((w[0] * t[jv[0]] + w[1] * t[jv[1]]) + w[2] * t[jv[2]]) + w[3] * t[jv[3]];
    }
    // Both parts by ‖b0‖ (docs/algorithms.md#dual-quaternion-skinning, Normalisation).
    const float inv = 1.0f / std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2] + b[3] * b[3]);
    const float a0 = b[0] * inv, dx0 = b[1] * inv, dy0 = b[2] * inv, dz0 = b[3] * inv;
    const float ae = b[4] * inv, dxe = b[5] * inv, dye = b[6] * inv, dze = b[7] * inv;

    const float px = a.in_p[3 * v], py = a.in_p[3 * v + 1], pz = a.in_p[3 * v + 2];
    // t = d0 × v + a0 v;  v' = v + 2 d0 × t + 2 (a0 dε − aε d0 + d0 × dε)
    float tx = dy0 * pz - dz0 * py + a0 * px;
    float ty = dz0 * px - dx0 * pz + a0 * py;
    float tz = dx0 * py - dy0 * px + a0 * pz;
    const float trx = a0 * dxe - ae * dx0 + (dy0 * dze - dz0 * dye);
    const float try_ = a0 * dye - ae * dy0 + (dz0 * dxe - dx0 * dze);
    const float trz = a0 * dze - ae * dz0 + (dx0 * dye - dy0 * dxe);
    a.out_p[3 * v] = px + 2.0f * (dy0 * tz - dz0 * ty + trx);
    a.out_p[3 * v + 1] = py + 2.0f * (dz0 * tx - dx0 * tz + try_);
    a.out_p[3 * v + 2] = pz + 2.0f * (dx0 * ty - dy0 * tx + trz);
    if (a.in_n) {
      const float nx = a.in_n[3 * v], ny = a.in_n[3 * v + 1], nz = a.in_n[3 * v + 2];
      tx = dy0 * nz - dz0 * ny + a0 * nx;
      ty = dz0 * nx - dx0 * nz + a0 * ny;
      tz = dx0 * ny - dy0 * nx + a0 * nz;
      a.out_n[3 * v] = nx + 2.0f * (dy0 * tz - dz0 * ty);
      a.out_n[3 * v + 1] = ny + 2.0f * (dz0 * tx - dx0 * tz);
      a.out_n[3 * v + 2] = nz + 2.0f * (dx0 * ty - dy0 * tx);
    }
  }
}

void SkinLbsScalar(const SkinArgs& a, std::size_t begin, std::size_t end) {
  for (std::size_t v = begin; v < end; ++v) {
    float m[12] = {};
    for (int k = 0; k < kInfluences; ++k) {
      const float* t =
          a.table + std::size_t{a.joints[v * kInfluences + static_cast<std::size_t>(k)]} * 12;
      const float w = a.weights[v * kInfluences + static_cast<std::size_t>(k)];
      for (int i = 0; i < 12; ++i) m[i] += w * t[i];
    }
    const float px = a.in_p[3 * v], py = a.in_p[3 * v + 1], pz = a.in_p[3 * v + 2];
    a.out_p[3 * v] = m[0] * px + m[1] * py + m[2] * pz + m[3];
    a.out_p[3 * v + 1] = m[4] * px + m[5] * py + m[6] * pz + m[7];
    a.out_p[3 * v + 2] = m[8] * px + m[9] * py + m[10] * pz + m[11];
    if (a.in_n) {
      // The blended matrix is not rigid: normals take its inverse transpose, which is
      // proportional to the cofactor matrix; renormalise.
      const float nx = a.in_n[3 * v], ny = a.in_n[3 * v + 1], nz = a.in_n[3 * v + 2];
      const float c00 = m[5] * m[10] - m[6] * m[9], c01 = m[6] * m[8] - m[4] * m[10],
                  c02 = m[4] * m[9] - m[5] * m[8];
      const float c10 = m[2] * m[9] - m[1] * m[10], c11 = m[0] * m[10] - m[2] * m[8],
                  c12 = m[1] * m[8] - m[0] * m[9];
      const float c20 = m[1] * m[6] - m[2] * m[5], c21 = m[2] * m[4] - m[0] * m[6],
                  c22 = m[0] * m[5] - m[1] * m[4];
      const float ox = c00 * nx + c01 * ny + c02 * nz;
      const float oy = c10 * nx + c11 * ny + c12 * nz;
      const float oz = c20 * nx + c21 * ny + c22 * nz;
      const float len2 = ox * ox + oy * oy + oz * oz;
      const float inv = len2 > 0.0f ? 1.0f / std::sqrt(len2) : 0.0f;
      a.out_n[3 * v] = ox * inv;
      a.out_n[3 * v + 1] = oy * inv;
      a.out_n[3 * v + 2] = oz * inv;
    }
  }
}

#if defined(__x86_64__)
#define HANDCAST_AVX2 __attribute__((target("avx2,fma")))

// Eight xyz triples from x, y, z lanes to interleaved floats.
HANDCAST_AVX2 inline void StoreInterleaved3(__m256 x, __m256 y, __m256 z, float* out) {
  const __m256 xp = _mm256_permutevar8x32_ps(x, _mm256_setr_epi32(0, 3, 6, 1, 4, 7, 2, 5));
  const __m256 yp = _mm256_permutevar8x32_ps(y, _mm256_setr_epi32(5, 0, 3, 6, 1, 4, 7, 2));
  const __m256 zp = _mm256_permutevar8x32_ps(z, _mm256_setr_epi32(2, 5, 0, 3, 6, 1, 4, 7));
  _mm256_storeu_ps(out, _mm256_blend_ps(_mm256_blend_ps(xp, yp, 0b10010010), zp, 0b00100100));
  _mm256_storeu_ps(out + 8, _mm256_blend_ps(_mm256_blend_ps(xp, yp, 0b00100100), zp, 0b01001001));
  _mm256_storeu_ps(out + 16, _mm256_blend_ps(_mm256_blend_ps(xp, yp, 0b01001001), zp, 0b10010010));
}

// SkinDqsScalar, eight vertices a step: AVX2 gathers from the joint table (which fits in L1).
// Covers [0, count - count % 8); the caller does the tail.
HANDCAST_AVX2 void SkinDqsAvx2(const SkinArgs& a, std::size_t count) {
  const int J = static_cast<int>(a.J);
  const float* T = a.table;
  const float* S = a.table + 8 * a.J;
  const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i lane2 = _mm256_slli_epi32(lane, 1), lane4 = _mm256_slli_epi32(lane, 2);
  const __m256i lane3 = _mm256_add_epi32(lane2, lane);
  const __m256i lo16 = _mm256_set1_epi32(0xFFFF), vJ = _mm256_set1_epi32(J);
  const __m256 two = _mm256_set1_ps(2.0f), one = _mm256_set1_ps(1.0f);
  for (std::size_t v = 0; v + 8 <= count; v += 8) {
    // Joint indices: two u16 per 32-bit gather.
    const int* jb = reinterpret_cast<const int*>(a.joints + 4 * v);
    const __m256i g01 = _mm256_i32gather_epi32(jb, lane2, 4);
    const __m256i g23 = _mm256_i32gather_epi32(jb + 1, lane2, 4);
    const __m256i j0 = _mm256_and_si256(g01, lo16), j1 = _mm256_srli_epi32(g01, 16);
    const __m256i j2 = _mm256_and_si256(g23, lo16), j3 = _mm256_srli_epi32(g23, 16);
    const float* wb = a.weights + 4 * v;
    const __m256i row = _mm256_mullo_epi32(j0, vJ);
    const __m256 w0 = _mm256_i32gather_ps(wb, lane4, 4);
    const __m256 w1 = _mm256_mul_ps(_mm256_i32gather_ps(wb + 1, lane4, 4),
                                    _mm256_i32gather_ps(S, _mm256_add_epi32(row, j1), 4));
    const __m256 w2 = _mm256_mul_ps(_mm256_i32gather_ps(wb + 2, lane4, 4),
                                    _mm256_i32gather_ps(S, _mm256_add_epi32(row, j2), 4));
    const __m256 w3 = _mm256_mul_ps(_mm256_i32gather_ps(wb + 3, lane4, 4),
                                    _mm256_i32gather_ps(S, _mm256_add_epi32(row, j3), 4));
    __m256 b[8];
    for (int c = 0; c < 8; ++c) {
      const float* t = T + c * J;
      __m256 acc = _mm256_add_ps(_mm256_mul_ps(w0, _mm256_i32gather_ps(t, j0, 4)),
                                 _mm256_mul_ps(w1, _mm256_i32gather_ps(t, j1, 4)));
      acc = _mm256_add_ps(acc, _mm256_mul_ps(w2, _mm256_i32gather_ps(t, j2, 4)));
      b[c] = _mm256_add_ps(acc, _mm256_mul_ps(w3, _mm256_i32gather_ps(t, j3, 4)));
    }
    __m256 len2 = _mm256_mul_ps(b[0], b[0]);
    len2 = _mm256_fmadd_ps(b[1], b[1], len2);
    len2 = _mm256_fmadd_ps(b[2], b[2], len2);
    len2 = _mm256_fmadd_ps(b[3], b[3], len2);
    const __m256 inv = _mm256_div_ps(one, _mm256_sqrt_ps(len2));
    const __m256 a0 = _mm256_mul_ps(b[0], inv), x0 = _mm256_mul_ps(b[1], inv);
    const __m256 y0 = _mm256_mul_ps(b[2], inv), z0 = _mm256_mul_ps(b[3], inv);
    const __m256 ae = _mm256_mul_ps(b[4], inv), xe = _mm256_mul_ps(b[5], inv);
    const __m256 ye = _mm256_mul_ps(b[6], inv), ze = _mm256_mul_ps(b[7], inv);
    // a0 dε − aε d0 + d0 × dε
    const __m256 trx = _mm256_fmsub_ps(
        a0, xe, _mm256_fmsub_ps(ae, x0, _mm256_fmsub_ps(y0, ze, _mm256_mul_ps(z0, ye))));
    const __m256 try_ = _mm256_fmsub_ps(
        a0, ye, _mm256_fmsub_ps(ae, y0, _mm256_fmsub_ps(z0, xe, _mm256_mul_ps(x0, ze))));
    const __m256 trz = _mm256_fmsub_ps(
        a0, ze, _mm256_fmsub_ps(ae, z0, _mm256_fmsub_ps(x0, ye, _mm256_mul_ps(y0, xe))));
    for (int pass = 0; pass < 2; ++pass) {
      const float* src = pass == 0 ? a.in_p : a.in_n;
      float* dst = pass == 0 ? a.out_p : a.out_n;
      if (!src) break;
      src += 3 * v;
      const __m256 px = _mm256_i32gather_ps(src, lane3, 4);
      const __m256 py = _mm256_i32gather_ps(src + 1, lane3, 4);
      const __m256 pz = _mm256_i32gather_ps(src + 2, lane3, 4);
      const __m256 tx = _mm256_fmadd_ps(a0, px, _mm256_fmsub_ps(y0, pz, _mm256_mul_ps(z0, py)));
      const __m256 ty = _mm256_fmadd_ps(a0, py, _mm256_fmsub_ps(z0, px, _mm256_mul_ps(x0, pz)));
      const __m256 tz = _mm256_fmadd_ps(a0, pz, _mm256_fmsub_ps(x0, py, _mm256_mul_ps(y0, px)));
      __m256 cx = _mm256_fmsub_ps(y0, tz, _mm256_mul_ps(z0, ty));
      __m256 cy = _mm256_fmsub_ps(z0, tx, _mm256_mul_ps(x0, tz));
      __m256 cz = _mm256_fmsub_ps(x0, ty, _mm256_mul_ps(y0, tx));
      if (pass == 0) {
        cx = _mm256_add_ps(cx, trx);
        cy = _mm256_add_ps(cy, try_);
        cz = _mm256_add_ps(cz, trz);
      }
      StoreInterleaved3(_mm256_fmadd_ps(two, cx, px), _mm256_fmadd_ps(two, cy, py),
                        _mm256_fmadd_ps(two, cz, pz), dst + 3 * v);
    }
  }
}

bool UseAvx2() {
  // HANDCAST_SKIN_SCALAR=1 forces the portable path (for comparison and for tests).
  static const bool use = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
                          std::getenv("HANDCAST_SKIN_SCALAR") == nullptr;
  return use;
}
#endif

}  // namespace

std::size_t SkinningJob::ScratchFloats(std::size_t joint_count) {
  return 12 * joint_count + joint_count * joint_count;
}

bool SkinningJob::UsesSimd() {
#if defined(__x86_64__)
  return UseAvx2();
#else
  return false;
#endif
}

Status SkinningJob::Validate() const {
  const std::size_t n = in_positions.size();
  const std::size_t jc = joint_count();
  if (jc == 0) return InvalidArgument("skinning job: no joints");
  if (jc > 65536) return InvalidArgument("skinning job: more than 65536 joints");
  if (!joint_dual_quats.empty() &&
      (!skin_transforms.empty() || method != SkinningMethod::kDualQuaternion))
    return InvalidArgument("skinning job: joint_dual_quats is for DQS, instead of skin_transforms");
  if (joint_scratch.size() < ScratchFloats(jc))
    return InvalidArgument(
        "skinning job: joint_scratch holds fewer than ScratchFloats(joint count) floats");
  if (joints.size() != 4 * n || weights.size() != 4 * n)
    return InvalidArgument("skinning job: joints/weights must hold 4 entries per vertex");
  if (out_positions.size() != n)
    return InvalidArgument("skinning job: out_positions size differs from in_positions");
  if (in_normals.size() != out_normals.size() || (!in_normals.empty() && in_normals.size() != n))
    return InvalidArgument("skinning job: normals in and out must both be empty or vertex count");
  return Status::Ok();
}

Status SkinningJob::ValidateWeights() const {
  HANDCAST_RETURN_IF_ERROR(Validate());
  const std::size_t jc = joint_count();
  for (std::size_t v = 0; v < in_positions.size(); ++v) {
    float sum = 0.0f;
    for (std::size_t k = 0; k < kInfluences; ++k) {
      const std::size_t i = 4 * v + k;
      const std::string where = "skinning job: vertex " + std::to_string(v);
      if (joints[i] >= jc)
        return InvalidArgument(where + " names joint " + std::to_string(joints[i]));
      if (!(weights[i] >= 0.0f)) return InvalidArgument(where + " has a negative or NaN weight");
      if (k > 0 && weights[i] > weights[4 * v])
        return InvalidArgument(where + ": slot 0 must hold the largest weight");
      sum += weights[i];
    }
    if (std::fabs(sum - 1.0f) > 1e-3f)
      return InvalidArgument("skinning job: vertex " + std::to_string(v) + " weights sum to " +
                             std::to_string(sum));
  }
  return Status::Ok();
}

void SkinningJob::Run() const {
  SkinArgs a;
  a.table = joint_scratch.data();
  a.J = joint_count();
  a.joints = joints.data();
  a.weights = weights.data();
  a.in_p = reinterpret_cast<const float*>(in_positions.data());
  a.in_n = in_normals.empty() ? nullptr : reinterpret_cast<const float*>(in_normals.data());
  a.out_p = reinterpret_cast<float*>(out_positions.data());
  a.out_n = out_normals.empty() ? nullptr : reinterpret_cast<float*>(out_normals.data());
  const std::size_t n = in_positions.size();
  if (method == SkinningMethod::kDualQuaternion) {
    PrepareDualQuaternions(skin_transforms, joint_dual_quats, joint_scratch.data());
    std::size_t done = 0;
#if defined(__x86_64__)
    if (UseAvx2()) {
      SkinDqsAvx2(a, n);
      done = n - n % 8;
    }
#endif
    SkinDqsScalar(a, done, n);
  } else {
    PrepareMatrices(skin_transforms, joint_scratch.data());
    SkinLbsScalar(a, 0, n);
  }
}

}  // namespace handcast
