// On-disk cache of computed skin weights, keyed by a hash of the mesh (positions, triangles),
// the skeleton (names, parents, bind matrices) and the heat options. A cache file that is
// missing, truncated, corrupt or for another key is ignored (and rewritten), never trusted.
//
// Cache folder: $HANDCAST_CACHE_DIR, else $XDG_CACHE_HOME/handcast, else ~/.cache/handcast.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "weights/bone_heat.h"

namespace handcast {

std::uint64_t WeightCacheKey(const TriangleMesh& mesh, const Skeleton& skeleton,
                             const BoneHeatOptions& options);
std::string DefaultWeightCacheDir();

// Serialises weights with a header (magic, version, key, counts) and a checksum.
std::string EncodeWeightCache(const SkinWeights& weights, std::uint64_t key);
// Refuses anything that is not exactly a cache file for `key` with `vertex_count` vertices
// and joints below `joint_count`. Safe for untrusted bytes.
StatusOr<SkinWeights> DecodeWeightCache(std::string_view bytes, std::uint64_t key,
                                        std::size_t vertex_count, int joint_count);

// Loads weights from `cache_dir` (empty: no caching) or computes and stores them.
StatusOr<SkinWeights> LoadOrComputeBoneHeatWeights(
    const TriangleMesh& mesh, const Skeleton& skeleton, const BoneHeatOptions& options,
    const std::string& cache_dir, const ProgressFn& progress = {}, bool* from_cache = nullptr);

}  // namespace handcast
