// Loads a skinned glTF 2.0 asset (.glb or .gltf): the first node with a mesh and a skin. All
// triangle primitives of that mesh are concatenated in order, vertices in accessor order (so
// output meshes keep the asset's vertex order and count). tinygltf is used here and nowhere else.
//
// Safe for untrusted files: every accessor is bounds-checked against its buffer, external
// buffers are read only from inside the asset's own folder (no absolute paths, no "..", no
// shell expansion), images are never decoded, and anything the loader cannot handle is refused
// with a message naming the asset and what is wrong.
#pragma once

#include <string>
#include <string_view>

#include "core/status.h"
#include "rig/rig.h"

namespace handcast {

enum class JointNaming {
  kAuto,   // WebXR names on a flat joint list -> rebuild from names; else the node hierarchy
  kWebXr,  // rebuild parents from the WebXR joint names
  kNodes,  // the glTF node hierarchy
};

struct GltfLoadOptions {
  JointNaming joint_naming = JointNaming::kAuto;
  // Where a vertex has more than kMaxInfluences influences (JOINTS_1/WEIGHTS_1), keep the
  // largest four and renormalise (logged) instead of refusing the asset.
  bool prune_influences = true;
};

// `label` names the asset in messages (usually its path).
StatusOr<Rig> LoadGltfRigFromMemory(std::string_view bytes, const std::string& label,
                                    const GltfLoadOptions& options = {},
                                    const std::string& base_dir = "");
StatusOr<Rig> LoadGltfRig(const std::string& path, const GltfLoadOptions& options = {});

}  // namespace handcast
