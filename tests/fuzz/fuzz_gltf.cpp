// glTF / GLB bytes: a rig or an error. External buffers cannot be read (no base folder).
#include <cstdint>
#include <string_view>

#include "rig/gltf_loader.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  auto r = handcast::LoadGltfRigFromMemory(bytes, "fuzz.glb");
  if (r.ok()) {
    const auto& rig = *r;
    if (rig.mesh.normals.size() != rig.mesh.vertex_count()) __builtin_trap();
    for (std::uint32_t i : rig.mesh.indices)
      if (i >= rig.mesh.vertex_count()) __builtin_trap();
    if (rig.artist_weights &&
        !handcast::ValidateSkinWeights(*rig.artist_weights, rig.mesh.vertex_count(),
                                       rig.skeleton.joint_count())
             .ok())
      __builtin_trap();
  }
  return 0;
}
