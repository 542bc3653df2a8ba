#include "subdiv/loop_subdivider.h"

#include <opensubdiv/far/stencilTable.h>
#include <opensubdiv/far/stencilTableFactory.h>
#include <opensubdiv/far/topologyDescriptor.h>
#include <opensubdiv/far/topologyRefiner.h>
#include <opensubdiv/far/topologyRefinerFactory.h>
#include <opensubdiv/sdc/options.h>
#include <opensubdiv/sdc/types.h>

#include <algorithm>
#include <cassert>
#include <cstring>
#include <limits>
#include <string>
#include <utility>

namespace handcast {

namespace Far = OpenSubdiv::Far;
namespace Sdc = OpenSubdiv::Sdc;

// Float stencils. Held as the StencilTableReal<float> base the factory actually makes:
// StencilTableFactory::Create static_casts it down to StencilTable, which UBSan flags (the object
// is not a StencilTable), so the base factory is called directly.
using StencilTable = Far::StencilTableReal<float>;
using StencilTableFactory = Far::StencilTableFactoryReal<float>;

struct LoopSubdivider::Stencils {
  std::unique_ptr<const StencilTable> table;
  // Views of the table's arrays, read by the per-frame loops (the table never changes).
  const int* sizes = nullptr;
  const Far::Index* sources = nullptr;
  const float* weights = nullptr;
  std::size_t stencil_count = 0;
};

namespace {

Status CheckTriangles(const TriangleMesh& coarse) {
  const std::size_t n = coarse.vertex_count();
  const std::vector<std::uint32_t>& idx = coarse.indices;
  if (idx.size() % 3 != 0)
    return InvalidArgument("subdivision: mesh has " + std::to_string(idx.size()) +
                           " indices, expected a multiple of 3 (triangles)");
  if (idx.empty()) return InvalidArgument("subdivision: mesh has no triangles");
  if (n > static_cast<std::size_t>(std::numeric_limits<int>::max()) ||
      idx.size() / 3 > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    return InvalidArgument("subdivision: mesh too large for OpenSubdiv (" + std::to_string(n) +
                           " vertices)");
  for (std::size_t t = 0; t < idx.size(); t += 3) {
    const std::uint32_t a = idx[t], b = idx[t + 1], c = idx[t + 2];
    for (std::uint32_t v : {a, b, c})
      if (v >= n)
        return InvalidArgument("subdivision: triangle " + std::to_string(t / 3) + " uses vertex " +
                               std::to_string(v) + ", expected an index below the vertex count " +
                               std::to_string(n));
    if (a == b || b == c || a == c)
      return InvalidArgument("subdivision: triangle " + std::to_string(t / 3) +
                             " is degenerate (uses vertex " +
                             std::to_string(a == b || a == c ? a : b) +
                             " twice); weld with WeldByPosition, which drops such triangles");
  }
  return Status::Ok();
}

// A manifold, consistently wound surface uses each undirected edge on at most two triangles,
// once in each direction. OpenSubdiv would accept the rest (it makes non-manifold edges sharp
// creases), but on a hand that is a broken asset or weld, not a wanted crease.
Status CheckManifold(std::span<const std::uint32_t> idx) {
  struct HalfEdge {
    std::uint32_t lo, hi;
    std::uint32_t triangle;
    bool forward;  // lo -> hi in the triangle's winding
  };
  std::vector<HalfEdge> half_edges;
  half_edges.reserve(idx.size());
  for (std::size_t t = 0; t < idx.size(); t += 3)
    for (std::size_t k = 0; k < 3; ++k) {
      const std::uint32_t a = idx[t + k], b = idx[t + (k + 1) % 3];
      half_edges.push_back(
          {std::min(a, b), std::max(a, b), static_cast<std::uint32_t>(t / 3), a < b});
    }
  std::sort(half_edges.begin(), half_edges.end(), [](const HalfEdge& x, const HalfEdge& y) {
    return x.lo != y.lo ? x.lo < y.lo : x.hi != y.hi ? x.hi < y.hi : x.triangle < y.triangle;
  });
  for (std::size_t i = 0; i < half_edges.size();) {
    std::size_t j = i + 1;
    while (j < half_edges.size() && half_edges[j].lo == half_edges[i].lo &&
           half_edges[j].hi == half_edges[i].hi)
      ++j;
    if (j - i == 1 || (j - i == 2 && half_edges[i].forward != half_edges[i + 1].forward)) {
      i = j;
      continue;
    }
    const std::string edge =
        std::to_string(half_edges[i].lo) + "-" + std::to_string(half_edges[i].hi);
    if (j - i > 2)
      return InvalidArgument("subdivision: edge " + edge + " is shared by " +
                             std::to_string(j - i) + " triangles (first " +
                             std::to_string(half_edges[i].triangle) +
                             "), expected at most 2: the surface is not manifold");
    return InvalidArgument("subdivision: triangles " + std::to_string(half_edges[i].triangle) +
                           " and " + std::to_string(half_edges[i + 1].triangle) +
                           " both run edge " + edge +
                           " the same way, expected opposite windings: inconsistent orientation");
  }
  return Status::Ok();
}

}  // namespace

StatusOr<LoopSubdivider> LoopSubdivider::Create(const TriangleMesh& coarse, int level) {
  if (level < 0 || level > kMaxLevel)
    return InvalidArgument("subdivision: level " + std::to_string(level) +
                           " out of range, expected 0.." + std::to_string(kMaxLevel));
  HANDCAST_RETURN_IF_ERROR(CheckTriangles(coarse));

  LoopSubdivider s;
  s.level_ = level;
  s.coarse_vertex_count_ = coarse.vertex_count();
  if (level == 0) {  // subdivision off: any valid triangle list passes through
    s.fine_vertex_count_ = coarse.vertex_count();
    s.fine_indices_ = coarse.indices;
    return s;
  }
  HANDCAST_RETURN_IF_ERROR(CheckManifold(coarse.indices));

  const int face_count = static_cast<int>(coarse.triangle_count());
  std::vector<int> verts_per_face(static_cast<std::size_t>(face_count), 3);
  std::vector<Far::Index> face_verts(coarse.indices.begin(), coarse.indices.end());

  Far::TopologyDescriptor desc;
  desc.numVertices = static_cast<int>(coarse.vertex_count());
  desc.numFaces = face_count;
  desc.numVertsPerFace = verts_per_face.data();
  desc.vertIndicesPerFace = face_verts.data();

  Sdc::Options sdc_options;
  sdc_options.SetVtxBoundaryInterpolation(Sdc::Options::VTX_BOUNDARY_EDGE_ONLY);
  using RefinerFactory = Far::TopologyRefinerFactory<Far::TopologyDescriptor>;
  RefinerFactory::Options refiner_options(Sdc::SCHEME_LOOP, sdc_options);
  // The refiner is only needed here: once the stencils exist it is dropped.
  std::unique_ptr<Far::TopologyRefiner> refiner(RefinerFactory::Create(desc, refiner_options));
  if (!refiner)
    return InvalidArgument("subdivision: OpenSubdiv refused the topology of a mesh with " +
                           std::to_string(desc.numVertices) + " vertices and " +
                           std::to_string(face_count) +
                           " triangles (non-manifold or inconsistent faces?)");

  Far::TopologyRefiner::UniformOptions uniform(level);
  uniform.fullTopologyInLastLevel = false;  // only face-vertices of the last level are read
  refiner->RefineUniform(uniform);

  const Far::TopologyLevel& fine = refiner->GetLevel(level);
  const int fine_faces = fine.GetNumFaces();
  s.fine_indices_.resize(3 * static_cast<std::size_t>(fine_faces));
  for (int f = 0; f < fine_faces; ++f) {
    const Far::ConstIndexArray fv = fine.GetFaceVertices(f);
    if (fv.size() != 3)
      return Internal("subdivision: OpenSubdiv produced a fine face with " +
                      std::to_string(fv.size()) + " vertices");
    for (int k = 0; k < 3; ++k)
      s.fine_indices_[3 * static_cast<std::size_t>(f) + k] = static_cast<std::uint32_t>(fv[k]);
  }
  s.fine_vertex_count_ = static_cast<std::size_t>(fine.GetNumVertices());

  StencilTableFactory::Options stencil_options;
  stencil_options.interpolationMode = StencilTableFactory::INTERPOLATE_VERTEX;
  stencil_options.generateIntermediateLevels = false;  // last level only, factorised to the coarse
  stencil_options.generateOffsets = true;
  stencil_options.generateControlVerts = false;
  auto stencils = std::make_unique<Stencils>();
  stencils->table.reset(StencilTableFactory::Create(*refiner, stencil_options));
  if (!stencils->table ||
      static_cast<std::size_t>(stencils->table->GetNumStencils()) != s.fine_vertex_count_)
    return Internal("subdivision: OpenSubdiv made " +
                    std::to_string(stencils->table ? stencils->table->GetNumStencils() : 0) +
                    " stencils for " + std::to_string(s.fine_vertex_count_) + " fine vertices");
  stencils->sizes = stencils->table->GetSizes().data();
  stencils->sources = stencils->table->GetControlIndices().data();
  stencils->weights = stencils->table->GetWeights().data();
  stencils->stencil_count = s.fine_vertex_count_;
  s.stencils_ = std::move(stencils);
  return s;
}

LoopSubdivider::LoopSubdivider(LoopSubdivider&&) noexcept = default;
LoopSubdivider& LoopSubdivider::operator=(LoopSubdivider&&) noexcept = default;
LoopSubdivider::~LoopSubdivider() = default;

std::size_t LoopSubdivider::stencil_weight_count() const {
  return stencils_ ? stencils_->table->GetWeights().size() : 0;
}

void LoopSubdivider::Refine(std::span<const glm::vec3> coarse, std::span<glm::vec3> fine) const {
  assert(coarse.size() == coarse_vertex_count_);
  assert(fine.size() == fine_vertex_count_);
  if (!stencils_) {
    std::memcpy(fine.data(), coarse.data(), coarse.size_bytes());
    return;
  }
  const int* sizes = stencils_->sizes;
  const Far::Index* src = stencils_->sources;
  const float* w = stencils_->weights;
  const glm::vec3* in = coarse.data();
  for (std::size_t i = 0, n = stencils_->stencil_count; i < n; ++i) {
    // Three scalar accumulators rather than a glm::vec3 keep the sum in registers.
    float x = 0.0f, y = 0.0f, z = 0.0f;
    for (int k = 0, size = sizes[i]; k < size; ++k) {
      const glm::vec3& p = in[src[k]];
      x += w[k] * p.x;
      y += w[k] * p.y;
      z += w[k] * p.z;
    }
    src += sizes[i];
    w += sizes[i];
    fine[i] = glm::vec3(x, y, z);
  }
}

void LoopSubdivider::RefineAttribute(std::span<const float> coarse, std::span<float> fine,
                                     int stride) const {
  assert(stride >= 1);
  const auto s = static_cast<std::size_t>(stride);
  assert(coarse.size() == s * coarse_vertex_count_);
  assert(fine.size() == s * fine_vertex_count_);
  if (!stencils_) {
    std::memcpy(fine.data(), coarse.data(), coarse.size_bytes());
    return;
  }
  const int* sizes = stencils_->sizes;
  const Far::Index* src = stencils_->sources;
  const float* w = stencils_->weights;
  for (std::size_t i = 0, n = stencils_->stencil_count; i < n; ++i) {
    float* out = fine.data() + s * i;
    for (std::size_t c = 0; c < s; ++c) out[c] = 0.0f;
    for (int k = 0, size = sizes[i]; k < size; ++k) {
      const float* v = coarse.data() + s * static_cast<std::size_t>(src[k]);
      for (std::size_t c = 0; c < s; ++c) out[c] += w[k] * v[c];
    }
    src += sizes[i];
    w += sizes[i];
  }
}

}  // namespace handcast
