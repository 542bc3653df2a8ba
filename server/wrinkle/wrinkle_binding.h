// Binding wrinkle curves to a rest surface: once per rig and subdivision level, read-only after.
//
// The surface is the one the wrinkles run on: the refined, welded rest mesh
// (docs/algorithms.md#seams), the same vertices and triangles (same order) that StretchFieldJob
// and WrinkleJob see.
//
// Per curve (Rohmer et al. 2010, §5; the seed report's step 3):
//   1. resample the polyline at spacing ≤ sample_spacing_fraction · width_m;
//   2. snap every sample to the nearest point of the rest surface (kd-tree nearest vertex, then
//      the closest point on the triangles around it); a sample farther than
//      max_snap_distance_fraction · width_m from the surface is an error (usually a curve in
//      the wrong coordinate space, e.g. Blender's Z-up);
//   3. at each sample, the rest-space "across" direction: the surface tangent perpendicular to
//      the curve's tangent;
//   4. bind every vertex closer than width_m to the snapped polyline (Euclidean distance d ≥ 0,
//      found with kd-tree radius queries) and connected over mesh edges to the curve through
//      such vertices (so a curve never reaches across a gap onto another finger);
//   5. the measurement triangles: the triangles under the samples and those touching a bound
//      vertex with d ≤ measure_fraction · width_m, each with its area (normalised per curve)
//      and the across direction of its nearest sample expressed in the triangle's rest frame
//      (the frame of stretch_field.h). WrinkleJob averages sqrt(dᵀCd) over them.
// The cross-section profile is evaluated here, since it depends on rest data only:
//   profile(d) = cos²(π/2 · d / width_m)
// 1 on the curve, 0 with zero slope at d = width_m (why not the arc itself: wrinkle_job.h).
//
// Everything is stored in flat arrays, CSR-style; the per-frame job only reads them.
#pragma once

#include <cstdint>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>
#include <span>
#include <string>
#include <vector>

#include "core/status.h"
#include "wrinkle/arc_model.h"
#include "wrinkle/wrinkle_curves.h"

namespace handcast {

struct WrinkleBindOptions {
  float sample_spacing_fraction = 0.25f;    // sample spacing ≤ this · width_m
  float measure_fraction = 0.5f;            // measurement region: d ≤ this · width_m
  float max_snap_distance_fraction = 2.0f;  // a sample may lie this · width_m off the surface
  std::size_t max_samples = 1u << 16;       // over all curves (bounds work on hostile files)
};

struct WrinkleBinding {
  struct Curve {
    std::string name;  // from the file, or "curves[i]"
    WrinkleSide side = WrinkleSide::kPalmar;
    float width_m = 0.0f;        // influence half-width
    float rest_length_m = 0.0f;  // l0 of the arc model: the fold's footprint, 2 · width_m
    FoldParams fold;             // R_min and the height cap
    // Statistics, for logs and tools.
    std::uint32_t bound_vertex_count = 0;
    std::uint32_t measure_triangle_count = 0;
    float max_snap_distance_m = 0.0f;
  };

  std::size_t vertex_count = 0;  // of the surface bound to
  std::size_t triangle_count = 0;
  std::vector<Curve> curves;

  // Samples, CSR by curve: curve c owns [sample_offsets[c], sample_offsets[c + 1]).
  std::vector<std::uint32_t> sample_offsets;
  std::vector<glm::vec3> sample_positions_m;  // snapped onto the rest surface
  std::vector<glm::vec3> sample_normals;      // unit rest surface normal there
  std::vector<glm::vec3> sample_across;       // unit rest tangent ⟂ the curve

  // Measurement triangles, CSR by curve.
  std::vector<std::uint32_t> measure_offsets;
  std::vector<std::uint32_t> measure_triangles;
  std::vector<float> measure_weights;         // area / Σ area, per curve
  std::vector<glm::vec2> measure_directions;  // unit, in the triangle's rest frame
  // Every triangle some curve measures, ascending and unique: the subset of the stretch field
  // the wrinkle job reads (StretchFieldJob::triangles).
  std::vector<std::uint32_t> measure_triangle_set;

  // Bound vertices, CSR by vertex: bound_vertices[b] (ascending) owns entries
  // [bound_offsets[b], bound_offsets[b + 1]), one per curve reaching it.
  std::vector<std::uint32_t> bound_vertices;
  std::vector<std::uint32_t> bound_offsets;
  std::vector<std::uint32_t> entry_curves;
  std::vector<std::uint32_t> entry_samples;  // nearest sample (global index)
  std::vector<float> entry_distances_m;      // d across the wrinkle, in [0, width_m)
  std::vector<float> entry_profiles;         // profile(d) in (0, 1]

  std::size_t curve_count() const { return curves.size(); }
  std::size_t entry_count() const { return entry_curves.size(); }
};

// The cross-section profile at rest distance d from a curve of half-width width_m.
float WrinkleProfile(float d_m, float width_m);

// `rest_positions_m`, `indices`: the refined welded rest surface (3 indices per triangle).
// Errors name the curve ("curves[3] 'pip-palmar-0': ...").
StatusOr<WrinkleBinding> BindWrinkleCurves(std::span<const glm::vec3> rest_positions_m,
                                           std::span<const std::uint32_t> indices,
                                           const WrinkleCurveSet& curves,
                                           const WrinkleBindOptions& options = {});

}  // namespace handcast
