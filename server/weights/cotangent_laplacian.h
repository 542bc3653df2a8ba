// The cotangent Laplacian of a triangle mesh (Pinkall & Polthier 1993; Meyer, Desbrun, Schröder
// & Barr 2003, eq. 8) and its lumped (barycentric) mass matrix, the discrete operators of the
// heat-equilibrium weights (Baran & Popović 2007, §4).
//
// With L the stiffness matrix below and M the diagonal mass, the discrete Laplace-Beltrami
// operator is Δ = −M⁻¹L (Meyer eq. 8 with barycentric areas). Both are kept apart so the heat
// system can be written in its symmetric form (L + M H) w = M H p.
//
// Kept free of Eigen so that callers (and tests) need no Eigen headers; the heat solver copies
// the rows into an Eigen matrix.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "mesh/triangle_mesh.h"

namespace handcast {

struct CotangentLaplacianOptions {
  // Cotangents of near-zero angles are clamped to ±max_cotangent (a sliver triangle would
  // otherwise put 1/sin(0) into the matrix).
  double max_cotangent = 1e3;
  // Edge weights ½(cot α + cot β) are clamped to at least this. A non-Delaunay edge has a
  // negative weight; clamping makes L a graph Laplacian with positive weights, which is
  // positive semi-definite for any geometry and whose heat system (L + M H) is an M-matrix:
  // its solutions obey the maximum principle (weights stay in [0, 1]). The slight loss of
  // accuracy on obtuse triangles is the price; Pinocchio keeps negative weights and clips the
  // result instead.
  double min_edge_weight = 1e-6;
};

// Symmetric, compressed rows, every row's columns ascending, the diagonal stored:
//   L_ij = −w_ij for each edge (i, j), w_ij = ½(cot α_ij + cot β_ij) (clamped as above),
//   L_ii = Σ_j w_ij,
// so every row sums to zero and L is positive semi-definite. Dimensionless (cotangents).
struct CotangentLaplacian {
  std::size_t vertex_count = 0;
  std::vector<std::uint32_t> row_begin;  // vertex_count + 1 offsets into columns / values
  std::vector<std::uint32_t> columns;
  std::vector<double> values;
  // M_ii: one third of the area of the triangles around vertex i (square metres); 0 for a
  // vertex on no triangle.
  std::vector<double> vertex_area_m2;
  std::size_t edge_count = 0;
  std::size_t clamped_edges = 0;       // edges whose weight hit min_edge_weight
  std::size_t clamped_cotangents = 0;  // corner cotangents that hit ±max_cotangent

  double At(std::uint32_t row, std::uint32_t column) const;  // 0 where nothing is stored
};

// `mesh` must be welded (a seam would cut the surface) and its indices in range (asserted).
// Triangles with a repeated corner or zero area (collinear corners: the cotangents are
// undefined and the triangle carries no area) are skipped; slivers keep their clamped
// cotangents.
CotangentLaplacian BuildCotangentLaplacian(const TriangleMesh& mesh,
                                           const CotangentLaplacianOptions& options = {});

}  // namespace handcast
