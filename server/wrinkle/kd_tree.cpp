// The only translation unit that includes FLANN (see kd_tree.h).
#include "wrinkle/kd_tree.h"

#include <cmath>
#include <exception>
#include <flann/flann.hpp>
#include <string>

namespace handcast {

struct KdTree::Impl {
  std::vector<float> points;  // 3 per point; flann::Matrix below points into it
  flann::Matrix<float> matrix;
  flann::Index<flann::L2_Simple<float>> index;

  explicit Impl(std::vector<float> p)
      : points(std::move(p)),
        matrix(points.data(), points.size() / 3, 3),
        index(matrix, flann::KDTreeSingleIndexParams(/*leaf_max_size=*/10)) {
    index.buildIndex();
  }
};

KdTree::KdTree() = default;
KdTree::KdTree(KdTree&&) noexcept = default;
KdTree& KdTree::operator=(KdTree&&) noexcept = default;
KdTree::~KdTree() = default;

StatusOr<KdTree> KdTree::Build(std::span<const glm::vec3> points_m) {
  if (points_m.empty()) return InvalidArgument("kd-tree: no points");
  if (points_m.size() >= (std::size_t{1} << 32)) return InvalidArgument("kd-tree: too many points");
  std::vector<float> flat;
  flat.reserve(3 * points_m.size());
  for (std::size_t i = 0; i < points_m.size(); ++i) {
    const glm::vec3& p = points_m[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
      return InvalidArgument("kd-tree: point " + std::to_string(i) + " is not finite");
    flat.insert(flat.end(), {p.x, p.y, p.z});
  }
  KdTree tree;
  try {
    tree.impl_ = std::make_unique<Impl>(std::move(flat));
  } catch (const std::exception& e) {  // FLANN reports failures by throwing
    return Internal(std::string("kd-tree: FLANN failed to build the index: ") + e.what());
  }
  return tree;
}

std::size_t KdTree::size() const { return impl_ ? impl_->matrix.rows : 0; }

KdTree::Neighbor KdTree::Nearest(const glm::vec3& query) const {
  float q[3] = {query.x, query.y, query.z};
  std::size_t index = 0;
  float dist2 = 0.0f;
  flann::Matrix<float> qm(q, 1, 3);
  flann::Matrix<std::size_t> im(&index, 1, 1);
  flann::Matrix<float> dm(&dist2, 1, 1);
  flann::SearchParams params(flann::FLANN_CHECKS_UNLIMITED, /*eps=*/0.0f, /*sorted=*/true);
  impl_->index.knnSearch(qm, im, dm, 1, params);
  return {static_cast<std::uint32_t>(index), std::sqrt(dist2)};
}

void KdTree::WithinRadius(const glm::vec3& query, float radius_m,
                          std::vector<Neighbor>* out) const {
  out->clear();
  if (!(radius_m >= 0.0f)) return;
  float q[3] = {query.x, query.y, query.z};
  flann::Matrix<float> qm(q, 1, 3);
  std::vector<std::vector<std::size_t>> indices;
  std::vector<std::vector<float>> dists2;
  flann::SearchParams params(flann::FLANN_CHECKS_UNLIMITED, /*eps=*/0.0f, /*sorted=*/true);
  // L2_Simple measures squared distances, so the radius goes in squared.
  impl_->index.radiusSearch(qm, indices, dists2, radius_m * radius_m, params);
  if (indices.empty()) return;
  out->reserve(indices[0].size());
  for (std::size_t k = 0; k < indices[0].size(); ++k)
    out->push_back({static_cast<std::uint32_t>(indices[0][k]), std::sqrt(dists2[0][k])});
}

}  // namespace handcast
