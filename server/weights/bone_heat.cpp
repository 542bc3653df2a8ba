#include "weights/bone_heat.h"

#include <spdlog/spdlog.h>

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <glm/geometric.hpp>
#include <limits>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

#include "mesh/weld.h"
#include "weights/bone_visibility.h"
#include "weights/cotangent_laplacian.h"

namespace handcast {
namespace {

// Pinocchio (attachment.cpp) assembles Σ cot (no ½) against Σ |e1 × e2| over the one-ring
// (2 × the ring's area, i.e. 6 × the barycentric mass M_ii), so its −Δ is L / (3 M): a third
// of Meyer's. Our system (L + M·H) uses M_ii = barycentric area; scaling H by 3 makes
// BoneHeatOptions::heat_c mean what c means in Pinocchio (c = 1 there).
constexpr double kPinocchioHeatScale = 3.0;

// d in H_ii = c / d² never goes below this fraction of the bounding-box diagonal: a vertex on a
// bone (a joint at the fingertip) would otherwise divide by zero.
constexpr double kMinBoneDistanceFraction = 1e-4;

Status ValidateInputs(const TriangleMesh& mesh, const Skeleton& skeleton,
                      const BoneHeatOptions& options) {
  if (mesh.vertex_count() == 0 || mesh.triangle_count() == 0)
    return InvalidArgument("heat weights: the mesh is empty (" +
                           std::to_string(mesh.vertex_count()) + " vertices, " +
                           std::to_string(mesh.triangle_count()) + " triangles)");
  if (mesh.indices.size() % 3 != 0)
    return InvalidArgument("heat weights: the index count " + std::to_string(mesh.indices.size()) +
                           " is not a multiple of 3");
  if (mesh.vertex_count() > std::numeric_limits<std::uint32_t>::max())
    return Unsupported("heat weights: more than 2^32 vertices");
  for (std::size_t i = 0; i < mesh.indices.size(); ++i)
    if (mesh.indices[i] >= mesh.vertex_count())
      return InvalidArgument("heat weights: triangle " + std::to_string(i / 3) + " names vertex " +
                             std::to_string(mesh.indices[i]) + ", the mesh has " +
                             std::to_string(mesh.vertex_count()));
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
    const glm::vec3& p = mesh.positions_m[v];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
      return InvalidArgument("heat weights: vertex " + std::to_string(v) +
                             " has a non-finite position");
  }
  const std::size_t joints = skeleton.names.size();
  if (joints == 0) return InvalidArgument("heat weights: the skeleton has no joints");
  if (joints > 65535) return Unsupported("heat weights: more than 65535 joints");
  if (skeleton.parents.size() != joints || skeleton.bind_world.size() != joints)
    return InvalidArgument("heat weights: skeleton arrays differ in length (names " +
                           std::to_string(joints) + ", parents " +
                           std::to_string(skeleton.parents.size()) + ", bind matrices " +
                           std::to_string(skeleton.bind_world.size()) + ")");
  for (std::size_t j = 0; j < joints; ++j) {
    const int p = skeleton.parents[j];
    if (p < -1 || p >= static_cast<int>(joints) || p == static_cast<int>(j))
      return InvalidArgument("heat weights: joint '" + skeleton.names[j] +
                             "' has an invalid parent " + std::to_string(p));
  }
  if (!std::isfinite(options.heat_c) || !(options.heat_c > 0.0))
    return InvalidArgument("heat weights: heat_c must be a positive finite number, got " +
                           std::to_string(options.heat_c));
  if (!std::isfinite(options.min_weight) || options.min_weight < 0.0f || options.min_weight >= 1.0f)
    return InvalidArgument("heat weights: min_weight must be in [0, 1), got " +
                           std::to_string(options.min_weight));
  return Status::Ok();
}

// A bone per (joint, child) pair, owned by the joint: its weights drive the joint's transform.
std::vector<BoneSegment> BoneSegments(const Skeleton& skeleton) {
  std::vector<BoneSegment> segments;
  for (std::size_t c = 0; c < skeleton.names.size(); ++c) {
    const int p = skeleton.parents[c];
    if (p < 0) continue;
    const glm::vec3 from(skeleton.bind_world[static_cast<std::size_t>(p)][3]);
    const glm::vec3 to(skeleton.bind_world[c][3]);
    segments.push_back({from, to, p});
  }
  return segments;
}

// Connected components over triangle edges (union-find with path halving).
std::vector<std::uint32_t> Components(const TriangleMesh& mesh) {
  std::vector<std::uint32_t> parent(mesh.vertex_count());
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](std::uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (std::size_t i = 0; i < mesh.indices.size(); i += 3)
    for (int k = 0; k < 2; ++k) {
      const std::uint32_t a = find(mesh.indices[i + k]), b = find(mesh.indices[i + k + 1]);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  for (std::uint32_t v = 0; v < parent.size(); ++v) parent[v] = find(v);
  return parent;
}

// Replaces the bones of the vertices in `redo` by `fallback`'s (nearest bone, no visibility).
NearestBones MergeFallback(const NearestBones& seen, const NearestBones& fallback,
                           const std::vector<char>& redo) {
  NearestBones out;
  const std::size_t n = seen.vertex_count();
  out.joint_begin.assign(n + 1, 0);
  out.distance_m.resize(n);
  out.rays_cast = seen.rays_cast;
  for (std::size_t v = 0; v < n; ++v) {
    const NearestBones& from = redo[v] ? fallback : seen;
    const auto joints = from.JointsOf(v);
    out.joints.insert(out.joints.end(), joints.begin(), joints.end());
    out.distance_m[v] = from.distance_m[v];
    if (joints.empty()) ++out.vertices_seeing_no_bone;
    out.joint_begin[v + 1] = static_cast<std::uint32_t>(out.joints.size());
  }
  return out;
}

}  // namespace

StatusOr<SkinWeights> ComputeBoneHeatWeights(const TriangleMesh& mesh, const Skeleton& skeleton,
                                             const BoneHeatOptions& options,
                                             const ProgressFn& progress) {
  const auto start = std::chrono::steady_clock::now();
  HANDCAST_RETURN_IF_ERROR(ValidateInputs(mesh, skeleton, options));
  const std::vector<BoneSegment> segments = BoneSegments(skeleton);
  if (segments.empty())
    return InvalidArgument("heat weights: the skeleton has no bones (no joint has a child)");
  auto report = [&](std::string_view stage, double fraction) {
    if (progress) progress(stage, fraction);
  };

  // Heat flows over the welded surface: a glTF seam would otherwise cut it
  // (docs/algorithms.md#seams).
  const WeldedMesh welded = WeldByPosition(mesh);
  const TriangleMesh& surface = welded.mesh;
  const std::size_t n = surface.vertex_count();
  if (surface.triangle_count() == 0)
    return InvalidArgument("heat weights: every triangle of the mesh is degenerate");

  // d(i) and the nearest visible bones (Baran & Popović 2007, §4).
  report("visibility", 0.0);
  BoneVisibilityOptions visibility_options;
  visibility_options.visibility = options.visibility;
  HANDCAST_ASSIGN_OR_RETURN(NearestBones nearest,
                            FindNearestVisibleBones(surface, segments, visibility_options,
                                                    [&](double f) { report("visibility", f); }));

  // A connected piece of surface where no vertex sees a bone has no heat source: its rows of
  // (L + M H) are singular. Such pieces (and vertices on no triangle) take the nearest bone
  // regardless of visibility.
  const CotangentLaplacian laplacian = BuildCotangentLaplacian(surface);
  const std::vector<std::uint32_t> component = Components(surface);
  std::vector<char> has_source(n, 0), redo(n, 0);
  for (std::size_t v = 0; v < n; ++v)
    if (!nearest.JointsOf(v).empty() && laplacian.vertex_area_m2[v] > 0.0)
      has_source[component[v]] = 1;
  std::size_t redo_count = 0;
  for (std::size_t v = 0; v < n; ++v) {
    const bool isolated = !(laplacian.vertex_area_m2[v] > 0.0);
    if (!has_source[component[v]] || (isolated && nearest.JointsOf(v).empty())) {
      redo[v] = 1;
      ++redo_count;
    }
  }
  if (redo_count > 0) {
    if (redo_count == n)
      spdlog::warn(
          "heat weights: no vertex sees any bone (is the skeleton inside the mesh?); "
          "using the nearest bone without visibility");
    else
      spdlog::warn(
          "heat weights: {} of {} vertices lie on surface pieces that see no bone; "
          "using the nearest bone without visibility there",
          redo_count, n);
    BoneVisibilityOptions blind = visibility_options;
    blind.visibility = false;
    HANDCAST_ASSIGN_OR_RETURN(NearestBones fallback,
                              FindNearestVisibleBones(surface, segments, blind));
    nearest = MergeFallback(nearest, fallback, redo);
  }

  // Columns of the right-hand side: one per joint that owns a bone.
  std::vector<int> column_of_joint(skeleton.names.size(), -1);
  std::vector<int> joint_of_column;
  for (const BoneSegment& s : segments)
    if (column_of_joint[static_cast<std::size_t>(s.joint)] < 0) {
      column_of_joint[static_cast<std::size_t>(s.joint)] = static_cast<int>(joint_of_column.size());
      joint_of_column.push_back(s.joint);
    }
  const std::size_t bones = joint_of_column.size();

  glm::dvec3 lo(std::numeric_limits<double>::max()), hi(-std::numeric_limits<double>::max());
  for (const glm::vec3& p : surface.positions_m) {
    lo = glm::min(lo, glm::dvec3(p));
    hi = glm::max(hi, glm::dvec3(p));
  }
  const double min_distance_m = std::max(kMinBoneDistanceFraction * glm::length(hi - lo), 1e-12);

  // Baran & Popović eq. (1), (−Δ + H) w_j = H p_j with −Δ = M⁻¹L, multiplied through by M to
  // stay symmetric: (L + M H) w_j = M H p_j. H_ii = c / d(i)², p_j(i) = 1/k for the k joints tied
  // for nearest (0 where no bone is visible, where then H_ii = 0 as well).
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(laplacian.values.size());
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t e = laplacian.row_begin[i]; e < laplacian.row_begin[i + 1]; ++e)
      triplets.emplace_back(static_cast<int>(i), static_cast<int>(laplacian.columns[e]),
                            laplacian.values[e]);
  Eigen::MatrixXd rhs =
      Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(bones));
  for (std::size_t i = 0; i < n; ++i) {
    const auto joints = nearest.JointsOf(i);
    if (joints.empty()) continue;
    double diagonal;  // M_ii H_ii
    if (laplacian.vertex_area_m2[i] > 0.0) {
      const double d = std::max(nearest.distance_m[i], min_distance_m);
      diagonal = laplacian.vertex_area_m2[i] * kPinocchioHeatScale * options.heat_c / (d * d);
    } else {
      diagonal = 1.0;  // on no triangle: an identity row, w = p
    }
    triplets.emplace_back(static_cast<int>(i), static_cast<int>(i), diagonal);
    for (int j : joints)
      rhs(static_cast<Eigen::Index>(i), column_of_joint[static_cast<std::size_t>(j)]) =
          diagonal / static_cast<double>(joints.size());
  }
  Eigen::SparseMatrix<double> system(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(n));
  system.setFromTriplets(triplets.begin(), triplets.end());

  // One factorisation serves every bone (Pinocchio, attachment.cpp).
  report("factor", 0.0);
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver;
  solver.compute(system);
  if (solver.info() != Eigen::Success)
    return Internal("heat weights: factorising the " + std::to_string(n) + "x" + std::to_string(n) +
                    " heat system (L + M H) failed: it is not positive definite (a surface "
                    "piece without a heat source, or degenerate geometry)");
  const auto pivots = solver.vectorD();
  if (!(pivots.minCoeff() > 0.0) || !std::isfinite(pivots.maxCoeff()))
    return Internal(
        "heat weights: the heat system (L + M H) is singular or not positive "
        "definite (smallest LDLT pivot " +
        std::to_string(pivots.minCoeff()) + ")");
  report("factor", 1.0);

  report("solve", 0.0);
  Eigen::MatrixXf heat(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(bones));
  for (std::size_t b = 0; b < bones; ++b) {
    const Eigen::VectorXd w = solver.solve(rhs.col(static_cast<Eigen::Index>(b)));
    if (solver.info() != Eigen::Success || !w.allFinite())
      return Internal("heat weights: back-substitution for joint '" +
                      skeleton.names[static_cast<std::size_t>(joint_of_column[b])] +
                      "' gave non-finite values");
    heat.col(static_cast<Eigen::Index>(b)) = w.cast<float>();
    report("solve", static_cast<double>(b + 1) / static_cast<double>(bones));
  }

  // Clamp to [0, 1], keep the four largest above min_weight, renormalise; then copy each
  // welded vertex's weights to every asset vertex at its position.
  SkinWeights welded_weights;
  welded_weights.joints.assign(n * kMaxInfluences, 0);
  welded_weights.weights.assign(n * kMaxInfluences, 0.0f);
  std::vector<std::pair<int, float>> candidates;
  candidates.reserve(bones);
  for (std::size_t i = 0; i < n; ++i) {
    candidates.clear();
    for (std::size_t b = 0; b < bones; ++b) {
      const float w =
          std::clamp(heat(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(b)), 0.0f, 1.0f);
      if (w > 0.0f) candidates.emplace_back(joint_of_column[b], w);
    }
    std::uint16_t* joints_out = &welded_weights.joints[i * kMaxInfluences];
    float* weights_out = &welded_weights.weights[i * kMaxInfluences];
    if (!PackInfluences(candidates, options.min_weight, joints_out, weights_out)) {
      // Every weight fell below min_weight: the vertex goes to its nearest bone.
      const auto joints = nearest.JointsOf(i);
      joints_out[0] = static_cast<std::uint16_t>(joints.empty() ? segments[0].joint : joints[0]);
      weights_out[0] = 1.0f;
    }
  }
  SkinWeights out;
  out.joints.resize(mesh.vertex_count() * kMaxInfluences);
  out.weights.resize(mesh.vertex_count() * kMaxInfluences);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
    const std::size_t w = welded.welded_from_vertex[v];
    std::copy_n(&welded_weights.joints[w * kMaxInfluences], kMaxInfluences,
                &out.joints[v * kMaxInfluences]);
    std::copy_n(&welded_weights.weights[w * kMaxInfluences], kMaxInfluences,
                &out.weights[v * kMaxInfluences]);
  }

  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  spdlog::debug(
      "heat weights: {} vertices ({} welded), {} bone joints, {} segments, {} rays, "
      "{} vertices see no bone, {} of {} edge weights clamped, {:.1f} ms",
      mesh.vertex_count(), n, bones, segments.size(), nearest.rays_cast,
      nearest.vertices_seeing_no_bone, laplacian.clamped_edges, laplacian.edge_count, ms);
  return out;
}

}  // namespace handcast
