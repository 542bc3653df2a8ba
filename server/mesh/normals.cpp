#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstring>
#include <glm/geometric.hpp>
#include <limits>
#include <string>

#include "mesh/triangle_mesh.h"
#include "mesh/vertex_normal_plan.h"

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace handcast {

StatusOr<VertexNormalPlan> VertexNormalPlan::Create(std::size_t vertex_count,
                                                    std::span<const std::uint32_t> indices) {
  if (indices.size() % 3 != 0)
    return InvalidArgument("vertex normals: " + std::to_string(indices.size()) +
                           " triangle indices, not a multiple of 3");
  if (indices.size() >= std::numeric_limits<std::uint32_t>::max() ||
      vertex_count >= std::numeric_limits<std::uint32_t>::max())
    return InvalidArgument("vertex normals: " + std::to_string(indices.size() / 3) +
                           " triangles on " + std::to_string(vertex_count) +
                           " vertices, more than 2^32 − 1 corners or vertices");
  for (std::size_t i = 0; i < indices.size(); ++i)
    if (indices[i] >= vertex_count)
      return InvalidArgument("vertex normals: triangle " + std::to_string(i / 3) + " has vertex " +
                             std::to_string(indices[i]) + ", expected < " +
                             std::to_string(vertex_count));
  VertexNormalPlan plan;
  plan.indices_.assign(indices.begin(), indices.end());
  // The per-frame face pass reads a position as 16 bytes (its xyz and the next vertex's x): the
  // last vertex has no next, so its triangles read vertex 0 there and are redone after.
  plan.load_indices_ = plan.indices_;
  if (vertex_count > 0) {
    const auto last = static_cast<std::uint32_t>(vertex_count - 1);
    for (std::size_t i = 0; i < indices.size(); ++i)
      if (indices[i] == last) {
        plan.load_indices_[i] = 0;
        if (plan.last_vertex_triangles_.empty() || plan.last_vertex_triangles_.back() != i / 3)
          plan.last_vertex_triangles_.push_back(static_cast<std::uint32_t>(i / 3));
      }
  }
  plan.offsets_.assign(vertex_count + 1, 0);
  for (const std::uint32_t v : indices) ++plan.offsets_[v + 1];
  for (std::size_t v = 0; v < vertex_count; ++v) plan.offsets_[v + 1] += plan.offsets_[v];
  plan.incident_triangles_.resize(indices.size());
  std::vector<std::uint32_t> fill(plan.offsets_.begin(), plan.offsets_.end() - 1);
  // Triangles in index order, so each vertex's list is ascending (the scatter's order). A
  // triangle that names a vertex twice is listed twice there, as the scatter adds it twice.
  for (std::size_t i = 0; i < indices.size(); ++i)
    plan.incident_triangles_[fill[indices[i]]++] = static_cast<std::uint32_t>(i / 3);
  // The fixed-width slots: as many as most vertices have triangles (6 on a Loop-refined
  // surface), padded with the zero face (index triangle_count()); a vertex on more keeps its
  // first `width` there and the rest in the overflow lists, summed after them (same order).
  std::vector<std::size_t> count_of_valence;
  for (std::size_t v = 0; v < vertex_count; ++v) {
    const std::size_t valence = plan.offsets_[v + 1] - plan.offsets_[v];
    if (valence >= count_of_valence.size()) count_of_valence.resize(valence + 1, 0);
    ++count_of_valence[valence];
  }
  std::size_t width = 0;
  for (std::size_t k = 1; k < count_of_valence.size(); ++k)
    if (count_of_valence[k] > count_of_valence[width]) width = k;
  plan.width_ = width;
  const auto zero_face = static_cast<std::uint32_t>(indices.size() / 3);
  plan.slots_.assign(vertex_count * width, zero_face);
  plan.overflow_offsets_.push_back(0);
  for (std::size_t v = 0; v < vertex_count; ++v) {
    const std::uint32_t begin = plan.offsets_[v], end = plan.offsets_[v + 1];
    for (std::uint32_t k = begin; k < end && k - begin < width; ++k)
      plan.slots_[v * width + (k - begin)] = plan.incident_triangles_[k];
    if (end - begin <= width) continue;
    plan.overflow_vertices_.push_back(static_cast<std::uint32_t>(v));
    for (std::uint32_t k = begin + static_cast<std::uint32_t>(width); k < end; ++k)
      plan.overflow_triangles_.push_back(plan.incident_triangles_[k]);
    plan.overflow_offsets_.push_back(static_cast<std::uint32_t>(plan.overflow_triangles_.size()));
  }
  // A sentinel: no vertex has this index, so the per-frame walk needs no bounds check.
  plan.overflow_vertices_.push_back(std::numeric_limits<std::uint32_t>::max());
  return plan;
}

namespace {

// n / |n|, or n itself when |n|² is not positive (zero, underflow, NaN). The SSE path below
// does the same operations in the same order, lane by lane.
inline void Finish(const glm::vec3& n, glm::vec3& out) {
  const float len2 = glm::dot(n, n);
  out = len2 > 0.0f ? n * (1.0f / std::sqrt(len2)) : n;
}

}  // namespace

void VertexNormalPlan::ComputeScalar(std::span<const glm::vec3> positions,
                                     std::span<glm::vec4> face_scratch,
                                     std::span<glm::vec3> normals) const {
  const std::uint32_t* idx = indices_.data();
  const std::size_t t_count = triangle_count(), v_count = vertex_count();
  for (std::size_t t = 0; t < t_count; ++t) {
    const glm::vec3 a = positions[idx[3 * t]], b = positions[idx[3 * t + 1]],
                    c = positions[idx[3 * t + 2]];
    face_scratch[t] = glm::vec4(glm::cross(b - a, c - a), 0.0f);
  }
  for (std::size_t v = 0; v < v_count; ++v) {
    glm::vec3 n(0.0f);
    for (std::uint32_t k = offsets_[v]; k < offsets_[v + 1]; ++k)
      n += glm::vec3(face_scratch[incident_triangles_[k]]);
    Finish(n, normals[v]);
  }
}

void VertexNormalPlan::Compute(std::span<const glm::vec3> positions,
                               std::span<glm::vec4> face_scratch,
                               std::span<glm::vec3> normals) const {
  assert(positions.size() == vertex_count() && normals.size() == vertex_count());
  assert(face_scratch.size() == face_scratch_size());
  const std::uint32_t* idx = indices_.data();
  const std::size_t t_count = triangle_count(), v_count = vertex_count();
  // glm vectors are tightly packed floats (triangle_mesh.h): 4 per face, 3 per vertex.
  static_assert(sizeof(glm::vec4) == 4 * sizeof(float));
  float* face = reinterpret_cast<float*>(face_scratch.data());
  const float* p = reinterpret_cast<const float*>(positions.data());
  float* out = reinterpret_cast<float*>(normals.data());

#if defined(__x86_64__)
  if (v_count < 2) return ComputeScalar(positions, face_scratch, normals);
  // 1. Face normals, one triangle a step in the lanes (x, y, z, ·); a position read as 16 bytes.
  const std::uint32_t* load_idx = load_indices_.data();
  for (std::size_t t = 0; t < t_count; ++t) {
    const __m128 a = _mm_loadu_ps(p + 3 * load_idx[3 * t]);
    const __m128 u = _mm_sub_ps(_mm_loadu_ps(p + 3 * load_idx[3 * t + 1]), a);
    const __m128 w = _mm_sub_ps(_mm_loadu_ps(p + 3 * load_idx[3 * t + 2]), a);
    // glm::cross(u, w) = (u.y w.z − w.y u.z, u.z w.x − w.z u.x, u.x w.y − w.x u.y): the same
    // products and differences (a product is the same float either way round).
    const __m128 u_yzx = _mm_shuffle_ps(u, u, _MM_SHUFFLE(3, 0, 2, 1));
    const __m128 w_yzx = _mm_shuffle_ps(w, w, _MM_SHUFFLE(3, 0, 2, 1));
    const __m128 u_zxy = _mm_shuffle_ps(u, u, _MM_SHUFFLE(3, 1, 0, 2));
    const __m128 w_zxy = _mm_shuffle_ps(w, w, _MM_SHUFFLE(3, 1, 0, 2));
    _mm_storeu_ps(face + 4 * t, _mm_sub_ps(_mm_mul_ps(u_yzx, w_zxy), _mm_mul_ps(w_yzx, u_zxy)));
  }
  for (const std::uint32_t t : last_vertex_triangles_) {  // (read vertex 0 above)
    const glm::vec3 a = positions[idx[3 * t]], b = positions[idx[3 * t + 1]],
                    c = positions[idx[3 * t + 2]];
    face_scratch[t] = glm::vec4(glm::cross(b - a, c - a), 0.0f);
  }
  _mm_storeu_ps(face + 4 * t_count, _mm_setzero_ps());

  // 2. Per vertex the sum of its faces (ascending), then four vertices at a time transposed to
  // x, y, z lanes and normalised.
  const std::uint32_t* slot = slots_.data();
  std::size_t next_overflow = 0;  // index into overflow_vertices_ (sentinel-terminated)
  // The slots' loop has a fixed length; 6 (a Loop-refined surface) is unrolled.
  auto sum = [&](std::size_t v) {
    __m128 n = _mm_setzero_ps();
    if (width_ == 6) {
      for (std::size_t k = 0; k < 6; ++k) n = _mm_add_ps(n, _mm_loadu_ps(face + 4 * slot[k]));
    } else {
      for (std::size_t k = 0; k < width_; ++k) n = _mm_add_ps(n, _mm_loadu_ps(face + 4 * slot[k]));
    }
    slot += width_;
    if (v == overflow_vertices_[next_overflow]) {
      for (std::uint32_t k = overflow_offsets_[next_overflow];
           k < overflow_offsets_[next_overflow + 1]; ++k)
        n = _mm_add_ps(n, _mm_loadu_ps(face + 4 * overflow_triangles_[k]));
      ++next_overflow;
    }
    return n;
  };
  const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0f);
  std::size_t v = 0;
  // Each 16-byte store also writes the next vertex's x, which a later store overwrites: the
  // block stops before the last vertex.
  for (; v + 4 < v_count; v += 4) {
    __m128 r0 = sum(v), r1 = sum(v + 1), r2 = sum(v + 2), r3 = sum(v + 3);
    _MM_TRANSPOSE4_PS(r0, r1, r2, r3);  // r0 = x of the four, r1 = y, r2 = z
    const __m128 len2 =
        _mm_add_ps(_mm_add_ps(_mm_mul_ps(r0, r0), _mm_mul_ps(r1, r1)), _mm_mul_ps(r2, r2));
    const __m128 inv = _mm_div_ps(one, _mm_sqrt_ps(len2));
    const __m128 positive = _mm_cmpgt_ps(len2, zero);
    const __m128 s = _mm_or_ps(_mm_and_ps(positive, inv), _mm_andnot_ps(positive, one));
    r0 = _mm_mul_ps(r0, s);
    r1 = _mm_mul_ps(r1, s);
    r2 = _mm_mul_ps(r2, s);
    _MM_TRANSPOSE4_PS(r0, r1, r2, r3);
    _mm_storeu_ps(out + 3 * v, r0);
    _mm_storeu_ps(out + 3 * v + 3, r1);
    _mm_storeu_ps(out + 3 * v + 6, r2);
    _mm_storeu_ps(out + 3 * v + 9, r3);
  }
  for (; v < v_count; ++v) {
    alignas(16) float n[4];
    _mm_store_ps(n, sum(v));
    Finish(glm::vec3(n[0], n[1], n[2]), normals[v]);
  }
#else
  (void)idx, (void)t_count, (void)face, (void)p, (void)out;
  ComputeScalar(positions, face_scratch, normals);
#endif
}

StatusOr<VertexNormalPlan::Region> VertexNormalPlan::RegionOf(
    std::span<const std::uint32_t> moved) const {
  const std::size_t v_count = vertex_count(), t_count = triangle_count();
  std::vector<char> on_triangle(t_count, 0), on_vertex(v_count, 0);
  for (const std::uint32_t v : moved) {
    if (v >= v_count)
      return InvalidArgument("vertex normals: moved vertex " + std::to_string(v) + ", expected < " +
                             std::to_string(v_count));
    for (std::uint32_t k = offsets_[v]; k < offsets_[v + 1]; ++k)
      on_triangle[incident_triangles_[k]] = 1;
  }
  Region r;
  for (std::size_t t = 0; t < t_count; ++t) {
    if (!on_triangle[t]) continue;
    r.triangles.push_back(static_cast<std::uint32_t>(t));
    for (int c = 0; c < 3; ++c) on_vertex[indices_[3 * t + c]] = 1;
  }
  for (std::size_t v = 0; v < v_count; ++v)
    if (on_vertex[v]) r.vertices.push_back(static_cast<std::uint32_t>(v));
  return r;
}

void VertexNormalPlan::Recompute(const Region& region, std::span<const glm::vec3> positions,
                                 std::span<glm::vec4> face_scratch,
                                 std::span<glm::vec3> normals) const {
  assert(positions.size() == vertex_count() && normals.size() == vertex_count());
  assert(face_scratch.size() == face_scratch_size());
  const std::uint32_t* idx = indices_.data();
  // The same operations as Compute(): glm::cross per face, the list summed in ascending order
  // (Compute's padding with the zero face adds exact zeros).
  for (const std::uint32_t t : region.triangles) {
    const glm::vec3 a = positions[idx[3 * t]], b = positions[idx[3 * t + 1]],
                    c = positions[idx[3 * t + 2]];
    face_scratch[t] = glm::vec4(glm::cross(b - a, c - a), 0.0f);
  }
  for (const std::uint32_t v : region.vertices) {
    glm::vec3 n(0.0f);
    for (std::uint32_t k = offsets_[v]; k < offsets_[v + 1]; ++k)
      n += glm::vec3(face_scratch[incident_triangles_[k]]);
    Finish(n, normals[v]);
  }
}

void ComputeVertexNormals(std::span<const glm::vec3> positions,
                          std::span<const std::uint32_t> indices, std::span<glm::vec3> normals) {
  assert(normals.size() == positions.size());
  auto plan = VertexNormalPlan::Create(positions.size(), indices);
  assert(plan.ok());
  if (!plan.ok()) {  // a caller's bug (indices out of range): no normals rather than a crash
    for (glm::vec3& n : normals) n = glm::vec3(0.0f);
    return;
  }
  std::vector<glm::vec4> faces(plan->face_scratch_size());
  plan->Compute(positions, faces, normals);
}

}  // namespace handcast
