#include "wrinkle/wrinkle_binding.h"

#include <algorithm>
#include <cmath>
#include <glm/geometric.hpp>
#include <limits>
#include <numbers>
#include <string>

#include "mesh/triangle_mesh.h"
#include "wrinkle/kd_tree.h"
#include "wrinkle/stretch_field.h"

namespace handcast {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

// Vertex → incident triangles, CSR.
struct VertexTriangles {
  std::vector<std::uint32_t> offsets, triangles;

  VertexTriangles(std::size_t vertex_count, std::span<const std::uint32_t> indices) {
    offsets.assign(vertex_count + 1, 0);
    for (std::uint32_t v : indices) ++offsets[v + 1];
    for (std::size_t v = 0; v < vertex_count; ++v) offsets[v + 1] += offsets[v];
    triangles.resize(indices.size());
    std::vector<std::uint32_t> fill(offsets.begin(), offsets.end() - 1);
    for (std::size_t i = 0; i < indices.size(); ++i)
      triangles[fill[indices[i]]++] = static_cast<std::uint32_t>(i / 3);
  }
  std::span<const std::uint32_t> Of(std::uint32_t v) const {
    return std::span<const std::uint32_t>(triangles).subspan(offsets[v],
                                                             offsets[v + 1] - offsets[v]);
  }
};

struct ClosestPoint {
  glm::dvec3 point{0.0};
  glm::dvec3 bary{1.0, 0.0, 0.0};
};

// The point of triangle (a, b, c) closest to p, by Voronoi regions of the vertices, edges and
// face (the classic construction, e.g. Ericson, Real-Time Collision Detection §5.1.5).
ClosestPoint ClosestPointOnTriangle(const glm::dvec3& p, const glm::dvec3& a, const glm::dvec3& b,
                                    const glm::dvec3& c) {
  const glm::dvec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
  if (d1 <= 0.0 && d2 <= 0.0) return {a, {1, 0, 0}};
  const glm::dvec3 bp = p - b;
  const double d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp);
  if (d3 >= 0.0 && d4 <= d3) return {b, {0, 1, 0}};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    const double v = d1 / (d1 - d3);
    return {a + v * ab, {1 - v, v, 0}};
  }
  const glm::dvec3 cp = p - c;
  const double d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
  if (d6 >= 0.0 && d5 <= d6) return {c, {0, 0, 1}};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    const double w = d2 / (d2 - d6);
    return {a + w * ac, {1 - w, 0, w}};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {b + w * (c - b), {0, 1 - w, w}};
  }
  const double denom = va + vb + vc;
  if (!(denom > 0.0)) return {a, {1, 0, 0}};  // degenerate triangle
  const double v = vb / denom, w = vc / denom;
  return {a + v * ab + w * ac, {1 - v - w, v, w}};
}

// Points at uniform arc length along a polyline, at most `spacing` apart; first and last point
// kept for an open curve.
std::vector<glm::dvec3> Resample(const WrinkleCurve& curve, std::size_t segment_count) {
  std::vector<glm::dvec3> pts(curve.points_m.begin(), curve.points_m.end());
  if (curve.closed) pts.push_back(pts.front());
  std::vector<double> cumulative(pts.size(), 0.0);
  for (std::size_t i = 1; i < pts.size(); ++i)
    cumulative[i] = cumulative[i - 1] + glm::distance(pts[i - 1], pts[i]);
  const double total = cumulative.back();
  const std::size_t count = curve.closed ? segment_count : segment_count + 1;
  std::vector<glm::dvec3> out;
  out.reserve(count);
  std::size_t seg = 1;
  for (std::size_t k = 0; k < count; ++k) {
    const double s = total * static_cast<double>(k) / static_cast<double>(segment_count);
    while (seg + 1 < pts.size() && cumulative[seg] < s) ++seg;
    const double len = cumulative[seg] - cumulative[seg - 1];
    const double t = len > 0.0 ? std::clamp((s - cumulative[seg - 1]) / len, 0.0, 1.0) : 0.0;
    out.push_back(pts[seg - 1] + t * (pts[seg] - pts[seg - 1]));
  }
  if (!curve.closed) out.back() = pts.back();
  return out;
}

// Any unit vector ⟂ n.
glm::dvec3 AnyPerpendicular(const glm::dvec3& n) {
  const glm::dvec3 axis = std::abs(n.x) < 0.9 ? glm::dvec3(1, 0, 0) : glm::dvec3(0, 1, 0);
  return glm::normalize(glm::cross(n, axis));
}

struct Entry {
  std::uint32_t vertex, curve, sample;
  float distance_m;
};

}  // namespace

float WrinkleProfile(float d_m, float width_m) {
  if (!(width_m > 0.0f) || !(d_m < width_m)) return 0.0f;
  const float c = std::cos(0.5f * std::numbers::pi_v<float> * std::max(d_m, 0.0f) / width_m);
  return c * c;
}

StatusOr<WrinkleBinding> BindWrinkleCurves(std::span<const glm::vec3> rest_positions_m,
                                           std::span<const std::uint32_t> indices,
                                           const WrinkleCurveSet& curves,
                                           const WrinkleBindOptions& options) {
  const std::size_t nv = rest_positions_m.size();
  if (nv == 0 || indices.empty() || indices.size() % 3 != 0)
    return InvalidArgument("wrinkle binding: expected a non-empty triangle mesh");
  for (std::uint32_t i : indices)
    if (i >= nv) return InvalidArgument("wrinkle binding: a triangle index is out of range");
  if (!(options.sample_spacing_fraction > 0.0f) || !(options.measure_fraction > 0.0f) ||
      !(options.max_snap_distance_fraction > 0.0f))
    return InvalidArgument("wrinkle binding: options must be positive");

  HANDCAST_ASSIGN_OR_RETURN(KdTree tree, KdTree::Build(rest_positions_m));
  const VertexTriangles vertex_triangles(nv, indices);
  std::vector<glm::vec3> rest_normals(nv);
  ComputeVertexNormals(rest_positions_m, indices, rest_normals);
  const std::size_t nt = indices.size() / 3;
  std::vector<TriangleFrame> frames(nt);
  for (std::size_t t = 0; t < nt; ++t)
    frames[t] =
        MakeTriangleFrame(rest_positions_m[indices[3 * t]], rest_positions_m[indices[3 * t + 1]],
                          rest_positions_m[indices[3 * t + 2]]);
  auto position = [&](std::uint32_t v) { return glm::dvec3(rest_positions_m[v]); };

  WrinkleBinding out;
  out.vertex_count = nv;
  out.triangle_count = nt;
  out.sample_offsets.push_back(0);
  out.measure_offsets.push_back(0);

  // Per-curve scratch over all vertices / triangles, reset through the touched lists.
  std::vector<float> best_distance(nv, kInf);
  std::vector<std::uint32_t> best_sample(nv, 0);
  std::vector<std::uint8_t> reached(nv, 0);
  std::vector<std::uint8_t> triangle_marked(nt, 0);
  std::vector<std::uint32_t> touched, queue, sample_triangles, curve_triangles;
  std::vector<KdTree::Neighbor> neighbors;
  std::vector<Entry> entries;
  std::size_t total_samples = 0;

  for (std::size_t ci = 0; ci < curves.curves.size(); ++ci) {
    const WrinkleCurve& curve = curves.curves[ci];
    const std::string label = "curves[" + std::to_string(ci) + "]";
    const std::string where =
        "wrinkle binding: " + label + (curve.name.empty() ? "" : " '" + curve.name + "'") + ": ";
    if (!(curve.width_m > 0.0f) || !std::isfinite(curve.width_m))
      return InvalidArgument(where + "width_m must be a positive finite number");
    const std::size_t min_points = curve.closed ? 3 : 2;
    if (curve.points_m.size() < min_points) return InvalidArgument(where + "too few points");

    // 1. Resample.
    double length = 0.0;
    for (std::size_t i = 1; i < curve.points_m.size(); ++i)
      length += glm::distance(glm::dvec3(curve.points_m[i - 1]), glm::dvec3(curve.points_m[i]));
    if (curve.closed)
      length +=
          glm::distance(glm::dvec3(curve.points_m.back()), glm::dvec3(curve.points_m.front()));
    if (!(length > 0.0) || !std::isfinite(length))
      return InvalidArgument(where + "the polyline has zero length");
    const double spacing = static_cast<double>(options.sample_spacing_fraction) * curve.width_m;
    const double wanted = std::ceil(length / spacing);
    if (!(wanted + static_cast<double>(total_samples) <= static_cast<double>(options.max_samples)))
      return InvalidArgument(where + "needs " + std::to_string(static_cast<long long>(wanted)) +
                             " samples (length " + std::to_string(length) + " m at width " +
                             std::to_string(curve.width_m) + " m); the limit over all curves is " +
                             std::to_string(options.max_samples));
    const std::size_t segment_count =
        std::max<std::size_t>(static_cast<std::size_t>(wanted), curve.closed ? 3 : 1);
    const std::vector<glm::dvec3> raw = Resample(curve, segment_count);
    const std::size_t ns = raw.size();
    total_samples += ns;

    // 2. Snap each sample to the closest point on the triangles around its nearest vertex.
    std::vector<glm::dvec3> snapped(ns), normals(ns);
    sample_triangles.assign(ns, 0);
    float max_snap = 0.0f;
    for (std::size_t k = 0; k < ns; ++k) {
      const KdTree::Neighbor nearest = tree.Nearest(glm::vec3(raw[k]));
      double best = std::numeric_limits<double>::infinity();
      ClosestPoint best_point{position(nearest.index), {1, 0, 0}};
      std::uint32_t best_tri = std::numeric_limits<std::uint32_t>::max();
      for (std::uint32_t t : vertex_triangles.Of(nearest.index)) {
        if (frames[t].area_m2 == 0.0f) continue;
        const ClosestPoint cp =
            ClosestPointOnTriangle(raw[k], position(indices[3 * t]), position(indices[3 * t + 1]),
                                   position(indices[3 * t + 2]));
        const double d = glm::distance(cp.point, raw[k]);
        if (d < best) {
          best = d;
          best_point = cp;
          best_tri = t;
        }
      }
      if (best_tri == std::numeric_limits<std::uint32_t>::max())
        return InvalidArgument(where + "sample " + std::to_string(k) +
                               " lies near no triangle of the surface");
      const float snap = static_cast<float>(best);
      max_snap = std::max(max_snap, snap);
      if (snap > options.max_snap_distance_fraction * curve.width_m)
        return InvalidArgument(
            where + "lies " + std::to_string(snap * 1e3f) +
            " mm from the rest surface (more than " +
            std::to_string(options.max_snap_distance_fraction * curve.width_m * 1e3f) +
            " mm): are the points in the rig's model space, in metres?");
      snapped[k] = best_point.point;
      sample_triangles[k] = best_tri;
      glm::dvec3 n(0.0);
      for (int i = 0; i < 3; ++i)
        n += best_point.bary[i] *
             glm::dvec3(rest_normals[indices[3 * best_tri + static_cast<std::size_t>(i)]]);
      normals[k] = glm::length(n) > 1e-12 ? glm::normalize(n) : glm::dvec3(frames[best_tri].normal);
    }

    // 3. Across directions: the surface tangent ⟂ the (snapped) curve tangent.
    auto neighbor_delta = [&](const std::vector<glm::dvec3>& pts, std::size_t k) {
      if (curve.closed) return pts[(k + 1) % ns] - pts[(k + ns - 1) % ns];
      if (k == 0) return pts[1] - pts[0];
      if (k + 1 == ns) return pts[k] - pts[k - 1];
      return pts[k + 1] - pts[k - 1];
    };
    const std::size_t sample_base = out.sample_positions_m.size();
    for (std::size_t k = 0; k < ns; ++k) {
      const glm::dvec3 n = normals[k];
      glm::dvec3 t = neighbor_delta(snapped, k);
      t -= glm::dot(t, n) * n;
      if (glm::dot(t, t) < 1e-24) {  // snapped samples coincide: fall back to the drawn curve
        t = neighbor_delta(raw, k);
        t -= glm::dot(t, n) * n;
      }
      const glm::dvec3 across =
          glm::dot(t, t) < 1e-24 ? AnyPerpendicular(n) : glm::normalize(glm::cross(n, t));
      out.sample_positions_m.emplace_back(snapped[k]);
      out.sample_normals.emplace_back(n);
      out.sample_across.emplace_back(across);
    }
    out.sample_offsets.push_back(static_cast<std::uint32_t>(out.sample_positions_m.size()));

    // 4. Vertices within width_m of the snapped polyline. The true nearest point of a vertex
    // lies on a segment one of whose ends is within width + max_segment / 2 of it, so a radius
    // query of width + max_segment around each sample, then exact distances to the segments
    // adjacent to that sample, find every such vertex.
    const std::size_t segs = curve.closed ? ns : ns - 1;
    double max_segment = 0.0;
    for (std::size_t s = 0; s < segs; ++s)
      max_segment = std::max(max_segment, glm::distance(snapped[s], snapped[(s + 1) % ns]));
    const float width = curve.width_m;
    const float radius = width + static_cast<float>(max_segment);
    touched.clear();
    auto consider_segment = [&](std::uint32_t v, std::size_t a, std::size_t b) {
      const glm::dvec3 p = position(v), ab = snapped[b] - snapped[a];
      const double len2 = glm::dot(ab, ab);
      const double t = len2 > 0.0 ? std::clamp(glm::dot(p - snapped[a], ab) / len2, 0.0, 1.0) : 0.0;
      const float d = static_cast<float>(glm::distance(p, snapped[a] + t * ab));
      if (d < best_distance[v]) {
        if (best_distance[v] == kInf) touched.push_back(v);
        best_distance[v] = d;
        best_sample[v] = static_cast<std::uint32_t>(sample_base + (t < 0.5 ? a : b));
      }
    };
    for (std::size_t k = 0; k < ns; ++k) {
      tree.WithinRadius(glm::vec3(snapped[k]), radius, &neighbors);
      for (const KdTree::Neighbor& nb : neighbors) {
        if (curve.closed || k > 0) consider_segment(nb.index, (k + ns - 1) % ns, k);
        if (curve.closed || k + 1 < ns) consider_segment(nb.index, k, (k + 1) % ns);
      }
    }

    // Keep those connected to the curve over edges between vertices within width_m: seeds are
    // the corners of the triangles the samples snapped onto.
    queue.clear();
    for (std::size_t k = 0; k < ns; ++k)
      for (int i = 0; i < 3; ++i) {
        const std::uint32_t v = indices[3 * sample_triangles[k] + static_cast<std::size_t>(i)];
        if (best_distance[v] < width && !reached[v]) {
          reached[v] = 1;
          queue.push_back(v);
        }
      }
    for (std::size_t q = 0; q < queue.size(); ++q)
      for (std::uint32_t t : vertex_triangles.Of(queue[q]))
        for (int i = 0; i < 3; ++i) {
          const std::uint32_t u = indices[3 * t + static_cast<std::size_t>(i)];
          if (best_distance[u] < width && !reached[u]) {
            reached[u] = 1;
            queue.push_back(u);
          }
        }

    // 5. Measurement triangles.
    const float measure_d = options.measure_fraction * width;
    curve_triangles.clear();
    auto mark = [&](std::uint32_t t) {
      if (!triangle_marked[t] && frames[t].area_m2 > 0.0f) {
        triangle_marked[t] = 1;
        curve_triangles.push_back(t);
      }
    };
    for (std::size_t k = 0; k < ns; ++k) mark(sample_triangles[k]);
    std::uint32_t bound = 0;
    for (std::uint32_t v : queue) {
      entries.push_back({v, static_cast<std::uint32_t>(ci), best_sample[v], best_distance[v]});
      ++bound;
      if (best_distance[v] <= measure_d)
        for (std::uint32_t t : vertex_triangles.Of(v)) mark(t);
    }
    double area_sum = 0.0;
    const std::size_t measure_begin = out.measure_triangles.size();
    for (std::uint32_t t : curve_triangles) {
      triangle_marked[t] = 0;
      const TriangleFrame& f = frames[t];
      const glm::dvec3 centroid =
          (position(indices[3 * t]) + position(indices[3 * t + 1]) + position(indices[3 * t + 2])) /
          3.0;
      std::size_t nearest = 0;
      double nearest_d2 = std::numeric_limits<double>::infinity();
      for (std::size_t k = 0; k < ns; ++k) {
        const glm::dvec3 d = snapped[k] - centroid;
        if (glm::dot(d, d) < nearest_d2) {
          nearest_d2 = glm::dot(d, d);
          nearest = k;
        }
      }
      // The across direction in the triangle's plane; a triangle nearly edge-on to it (< ~17°)
      // cannot measure compression across the curve.
      const glm::dvec3 a = glm::dvec3(out.sample_across[sample_base + nearest]);
      const glm::dvec2 d2(glm::dot(a, glm::dvec3(f.e1)), glm::dot(a, glm::dvec3(f.e2)));
      if (glm::length(d2) < 0.3) continue;
      out.measure_triangles.push_back(t);
      out.measure_weights.push_back(f.area_m2);
      out.measure_directions.emplace_back(glm::normalize(d2));
      area_sum += f.area_m2;
    }
    for (std::size_t i = measure_begin; i < out.measure_weights.size(); ++i)
      out.measure_weights[i] = static_cast<float>(out.measure_weights[i] / area_sum);
    out.measure_offsets.push_back(static_cast<std::uint32_t>(out.measure_triangles.size()));

    for (std::uint32_t v : touched) {
      best_distance[v] = kInf;
      reached[v] = 0;
    }
    WrinkleBinding::Curve info;
    info.name = curve.name.empty() ? label : curve.name;
    info.side = curve.side;
    info.width_m = width;
    info.rest_length_m = 2.0f * width;
    info.fold.r_min_m = curve.r_min_m;
    info.fold.max_height_m = curve.max_height_m;
    info.bound_vertex_count = bound;
    info.measure_triangle_count =
        static_cast<std::uint32_t>(out.measure_triangles.size() - measure_begin);
    info.max_snap_distance_m = max_snap;
    out.curves.push_back(std::move(info));
  }

  // Bound vertices, CSR by vertex.
  std::sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
    return a.vertex != b.vertex ? a.vertex < b.vertex : a.curve < b.curve;
  });
  out.entry_curves.reserve(entries.size());
  out.entry_samples.reserve(entries.size());
  out.entry_distances_m.reserve(entries.size());
  out.entry_profiles.reserve(entries.size());
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const Entry& e = entries[i];
    if (i == 0 || entries[i - 1].vertex != e.vertex) {
      out.bound_vertices.push_back(e.vertex);
      out.bound_offsets.push_back(static_cast<std::uint32_t>(i));
    }
    out.entry_curves.push_back(e.curve);
    out.entry_samples.push_back(e.sample);
    out.entry_distances_m.push_back(e.distance_m);
    out.entry_profiles.push_back(WrinkleProfile(e.distance_m, out.curves[e.curve].width_m));
  }
  out.bound_offsets.push_back(static_cast<std::uint32_t>(entries.size()));
  out.measure_triangle_set = out.measure_triangles;
  std::sort(out.measure_triangle_set.begin(), out.measure_triangle_set.end());
  out.measure_triangle_set.erase(
      std::unique(out.measure_triangle_set.begin(), out.measure_triangle_set.end()),
      out.measure_triangle_set.end());
  return out;
}

}  // namespace handcast
