#include "weights/cotangent_laplacian.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <glm/geometric.hpp>
#include <glm/vec3.hpp>
#include <utility>

namespace handcast {
namespace {

struct HalfEdgeWeight {
  std::uint32_t lo, hi;  // lo < hi
  double weight;         // ½ cot of the corner opposite the edge in one triangle
  bool operator<(const HalfEdgeWeight& o) const { return lo != o.lo ? lo < o.lo : hi < o.hi; }
};

}  // namespace

double CotangentLaplacian::At(std::uint32_t row, std::uint32_t column) const {
  const auto begin = columns.begin() + row_begin[row];
  const auto end = columns.begin() + row_begin[row + 1];
  const auto it = std::lower_bound(begin, end, column);
  if (it == end || *it != column) return 0.0;
  return values[static_cast<std::size_t>(it - columns.begin())];
}

CotangentLaplacian BuildCotangentLaplacian(const TriangleMesh& mesh,
                                           const CotangentLaplacianOptions& options) {
  CotangentLaplacian out;
  const std::size_t n = mesh.vertex_count();
  out.vertex_count = n;
  out.vertex_area_m2.assign(n, 0.0);

  std::vector<HalfEdgeWeight> half_edges;
  half_edges.reserve(mesh.indices.size());
  for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    const std::uint32_t v[3] = {mesh.indices[t], mesh.indices[t + 1], mesh.indices[t + 2]};
    assert(v[0] < n && v[1] < n && v[2] < n);
    if (v[0] == v[1] || v[1] == v[2] || v[0] == v[2]) continue;
    const glm::dvec3 p[3] = {glm::dvec3(mesh.positions_m[v[0]]), glm::dvec3(mesh.positions_m[v[1]]),
                             glm::dvec3(mesh.positions_m[v[2]])};
    // |u × w| is twice the area and the same at every corner, so cot = (u·w) / |u × w|.
    const double twice_area = glm::length(glm::cross(p[1] - p[0], p[2] - p[0]));
    double longest2 = 0.0;
    for (int k = 0; k < 3; ++k) {
      const glm::dvec3 e = p[(k + 1) % 3] - p[k];
      longest2 = std::max(longest2, glm::dot(e, e));
    }
    if (!(twice_area > 1e-14 * longest2)) continue;  // collinear corners: no area, no angles

    for (int k = 0; k < 3; ++k) {
      // Corner k faces the edge (k+1, k+2).
      const int a = (k + 1) % 3, b = (k + 2) % 3;
      double cot = glm::dot(p[a] - p[k], p[b] - p[k]) / twice_area;
      if (std::fabs(cot) > options.max_cotangent) {
        cot = std::copysign(options.max_cotangent, cot);
        ++out.clamped_cotangents;
      }
      half_edges.push_back({std::min(v[a], v[b]), std::max(v[a], v[b]), 0.5 * cot});
      // Barycentric lumping: each corner gets a third of the triangle (Meyer et al. 2003 §3.3
      // mention it as the simple alternative to mixed Voronoi cells).
      out.vertex_area_m2[v[k]] += twice_area / 6.0;
    }
  }

  // Merge the (up to two, more on non-manifold edges) halves of each edge and clamp.
  std::sort(half_edges.begin(), half_edges.end());
  struct Edge {
    std::uint32_t lo, hi;
    double weight;
  };
  std::vector<Edge> edges;
  edges.reserve(half_edges.size() / 2 + 1);
  for (std::size_t i = 0; i < half_edges.size();) {
    std::size_t j = i;
    double w = 0.0;
    while (j < half_edges.size() && half_edges[j].lo == half_edges[i].lo &&
           half_edges[j].hi == half_edges[i].hi)
      w += half_edges[j++].weight;
    if (w < options.min_edge_weight) {
      w = options.min_edge_weight;
      ++out.clamped_edges;
    }
    edges.push_back({half_edges[i].lo, half_edges[i].hi, w});
    i = j;
  }
  out.edge_count = edges.size();

  // Compressed rows: count, offset, fill. Each row gets its diagonal plus one entry per edge.
  std::vector<std::uint32_t> degree(n, 0);
  for (const Edge& e : edges) {
    ++degree[e.lo];
    ++degree[e.hi];
  }
  out.row_begin.assign(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i) out.row_begin[i + 1] = out.row_begin[i] + degree[i] + 1;
  out.columns.assign(out.row_begin[n], 0);
  out.values.assign(out.row_begin[n], 0.0);
  std::vector<std::uint32_t> fill(out.row_begin.begin(), out.row_begin.end() - 1);
  std::vector<double> diagonal(n, 0.0);
  for (const Edge& e : edges) {
    out.columns[fill[e.lo]] = e.hi;
    out.values[fill[e.lo]++] = -e.weight;
    out.columns[fill[e.hi]] = e.lo;
    out.values[fill[e.hi]++] = -e.weight;
    diagonal[e.lo] += e.weight;
    diagonal[e.hi] += e.weight;
  }
  for (std::size_t i = 0; i < n; ++i) {
    out.columns[fill[i]] = static_cast<std::uint32_t>(i);
    out.values[fill[i]] = diagonal[i];
    // Sort the row by column (rows are short: a vertex's valence plus one).
    const std::size_t b = out.row_begin[i], e = out.row_begin[i + 1];
    for (std::size_t x = b + 1; x < e; ++x)
      for (std::size_t y = x; y > b && out.columns[y - 1] > out.columns[y]; --y) {
        std::swap(out.columns[y - 1], out.columns[y]);
        std::swap(out.values[y - 1], out.values[y]);
      }
  }
  return out;
}

}  // namespace handcast
