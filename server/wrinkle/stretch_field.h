// The stretch tensor field of a deformed surface (Rohmer et al. 2010;
// docs/algorithms.md#the-stretch-tensor-field): per triangle, the deformation gradient F maps the
// rest triangle to the deformed one, C = FᵀF is the right Cauchy–Green tensor and the square roots
// of its eigenvalues λ1 ≤ λ2 are the principal stretches (λ1 < 1: compression along its
// eigenvector). Averaged to vertices by area, max(0, 1 − λ1) is the compression map the seed report
// shows in its Figure 3.
//
// Frames. Each rest triangle (p0, p1, p2) has its own orthonormal 2D frame in its plane:
// e1 along p1 − p0, e2 = n × e1 (n the unit face normal). Dm holds the rest edges in that frame,
// Ds the deformed edges in the deformed triangle's own frame, so F = Ds·Dm⁻¹ is 2x2. C does not
// depend on which orthonormal deformed frame is chosen (C = Dm⁻ᵀ·G·Dm⁻¹ with G the Gram matrix
// of the deformed edges), so the job computes C from G directly: no deformed frame is built.
// Tensors, principal directions and measurement directions are all expressed in the rest frame
// of their triangle; RestDirection() turns one into a rest-space 3D vector.
//
// Prepared once from the rest surface the wrinkles run on (the refined, welded surface:
// docs/algorithms.md#seams); StretchFieldJob runs per frame and allocates nothing.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>
#include <span>
#include <vector>

#include "core/status.h"

namespace handcast {

// A symmetric 2x2 tensor [[xx, xy], [xy, yy]]; the identity means "no deformation".
struct SymmetricTensor2 {
  float xx = 1.0f, xy = 0.0f, yy = 1.0f;
};

struct PrincipalStretches {
  float lambda_min = 1.0f, lambda_max = 1.0f;  // λ1 ≤ λ2, sqrt of C's eigenvalues (≥ 0)
  glm::vec2 dir_min{0.0f, 1.0f};               // unit eigenvector of λ1 (sign arbitrary)
  glm::vec2 dir_max{1.0f, 0.0f};               // unit eigenvector of λ2, ⟂ dir_min
};

// Closed-form eigen-decomposition of a symmetric 2x2 C. When C is isotropic (λ1 = λ2) the
// directions are the frame axes.
PrincipalStretches DecomposeStretch(const SymmetricTensor2& c);

// Stretch ratio along the unit rest-frame direction d: ‖F d‖ = sqrt(dᵀ C d). 1 = unchanged,
// < 1 compressed. Used for "compression across a wrinkle curve".
inline float StretchAlong(const SymmetricTensor2& c, const glm::vec2& d) {
  const float q = c.xx * d.x * d.x + 2.0f * c.xy * d.x * d.y + c.yy * d.y * d.y;
  return q > 0.0f ? std::sqrt(q) : 0.0f;
}

// The rest frame of one triangle (see the header comment).
struct TriangleFrame {
  glm::vec3 e1{1.0f, 0.0f, 0.0f}, e2{0.0f, 1.0f, 0.0f}, normal{0.0f, 0.0f, 1.0f};
  float area_m2 = 0.0f;  // 0: degenerate
};
// Triangles with area below this (m²) are degenerate: no frame, C = I, weight 0.
inline constexpr float kMinTriangleAreaM2 = 1e-16f;
TriangleFrame MakeTriangleFrame(const glm::vec3& p0, const glm::vec3& p1, const glm::vec3& p2);

class StretchField {
 public:
  // `rest_positions_m` and `indices` (3 per triangle, each < vertex count) are copied as needed.
  // Degenerate rest triangles are kept (their C is I and they weigh nothing), so triangle
  // indices stay those of `indices`.
  static StatusOr<StretchField> Create(std::span<const glm::vec3> rest_positions_m,
                                       std::span<const std::uint32_t> indices);

  std::size_t vertex_count() const {
    return vertex_offsets_.empty() ? 0 : vertex_offsets_.size() - 1;
  }
  std::size_t triangle_count() const { return area_m2_.size(); }
  std::span<const std::uint32_t> indices() const { return indices_; }
  std::span<const float> triangle_areas_m2() const { return area_m2_; }
  // The rest-space 3D direction of a rest-frame direction of triangle t.
  glm::vec3 RestDirection(std::size_t t, const glm::vec2& d) const {
    return d.x * e1_[t] + d.y * e2_[t];
  }

 private:
  friend struct StretchFieldJob;
  std::vector<std::uint32_t> indices_;
  // Dm⁻¹ is upper triangular in the rest frame ([[a, b], [0, c]]): stored as (a, b, c).
  std::vector<glm::vec3> inv_dm_;
  std::vector<glm::vec3> e1_, e2_;
  std::vector<float> area_m2_;
  // Vertex → its triangles with weights area / Σ areas (CSR): the compression map gathers per
  // vertex instead of scattering per triangle (no store-to-load chains between neighbours).
  std::vector<std::uint32_t> vertex_offsets_, vertex_triangles_;
  std::vector<float> vertex_weights_;
};

// Per frame. Sizes: positions vertex_count; per-triangle outputs triangle_count; per-vertex
// outputs vertex_count. Every output but `triangle_tensor` may be empty (then not computed).
//
// `triangles`, when not empty, restricts the work to those triangles (each < triangle_count):
// only their tensors are written, the rest of `triangle_tensor` is left as it was. The wrinkle
// job reads only its measurement triangles (WrinkleBinding::measure_triangle_set, a few percent
// of the mesh), so a frame that sends no compression map to viewers need not compute the rest.
// The optional outputs cover the whole mesh and must be empty with a subset.
struct StretchFieldJob {
  const StretchField* field = nullptr;
  std::span<const glm::vec3> positions_m;            // deformed, same vertex order as rest
  std::span<SymmetricTensor2> triangle_tensor;       // out: C = FᵀF in the rest frame
  std::span<PrincipalStretches> triangle_stretches;  // out (optional): λ1, λ2, directions
  std::span<glm::vec3> triangle_compression_dir;     // out (optional): rest 3D dir of λ1
  std::span<float> vertex_compression;               // out (optional): area-avg max(0,1−λ1)
  std::span<const std::uint32_t> triangles;          // optional subset (see above)
  // out (optional): max(0, 1 − λ1) per triangle. Required with vertex_compression (which is
  // averaged from it).
  std::span<float> triangle_compression;

  Status Validate() const;
  void Run() const;  // requires Validate().ok()
};

}  // namespace handcast
