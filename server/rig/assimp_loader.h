// Loads a skinned COLLADA (.dae) or FBX (.fbx) hand rig through assimp (Debian libassimp-dev)
// into the same Rig the glTF loader makes: mesh, skeleton with bind frames, artist weights, in
// metres. assimp is used here and nowhere else.
//
// Rules:
// - The skinned mesh: the scene node whose meshes have bones. Several meshes of one node (a mesh
//   split by material) are concatenated in assimp's order; where several nodes have skinned
//   meshes, the one with the most vertices is loaded and the others are named in a warning.
// - Vertex order: assimp's, with identical corners joined (aiProcess_JoinIdenticalVertices: the
//   first use of a vertex keeps its place). COLLADA and FBX store corners, not vertices, so the
//   count and order are those of the file's corners joined, not necessarily of the mesh the
//   rig was modelled as (a .glb of the same hand may order them differently).
// - Skeleton: every node that is a bone (aiBone: its offset matrix is the inverse bind pose),
//   the nodes between them, and the nodes below a bone that carry no mesh (tips, end bones,
//   unweighted joints: their bind frames from the nodes' rest transforms). Parents follow the
//   node hierarchy.
// - Units and placement: as for glTF, the transform above the skeleton (root bone's node world
//   times its offset matrix: an armature's 0.01 scale, COLLADA's <unit> and up axis, which
//   assimp puts on the root node) times, for FBX, the file's UnitScaleFactor (centimetres per
//   unit) is applied (ApplySceneTransform in rig.h); `Rig::scene_scale` reports it.
// - Untrusted files: only the named file is opened (external references, textures and other
//   files the asset names are refused), at most 256 MiB; non-finite positions, normals, weights,
//   bind or node matrices, faces that are not triangles, and a vertex with no weight are refused
//   with a message naming the asset.
#pragma once

#include <string>
#include <string_view>

#include "core/status.h"
#include "rig/rig.h"

namespace handcast {

struct AssimpLoadOptions {
  // Where a vertex has more than kMaxInfluences influences, keep the largest four and
  // renormalise (logged) instead of refusing the asset.
  bool prune_influences = true;
};

// True for the paths this loader takes: ending in .dae or .fbx (any case).
bool IsAssimpRigPath(std::string_view path);

StatusOr<Rig> LoadAssimpRig(const std::string& path, const AssimpLoadOptions& options = {});

}  // namespace handcast
