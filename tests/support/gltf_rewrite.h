// glTF assets rewritten for tests with tinygltf: the WebXR hand as another tool would export it
// (other units under a scaled root, placed in a room, its joints renamed to another naming
// convention, joints removed: a rig without finger metacarpals; bind frames turned: other bone
// frames). Link TinyGLTF::TinyGLTF.
#pragma once

#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/vec3.hpp>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "rig/webxr_joints.h"

namespace handcast::test {

inline const std::string kWebXrRightGlb =
    std::string(HANDCAST_SOURCE_DIR) +
    "/node_modules/@webxr-input-profiles/assets/dist/profiles/generic-hand/right.glb";

inline bool LoadGltfModel(const std::string& path, tinygltf::Model* model) {
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader([](tinygltf::Image*, const int, std::string*, std::string*, int, int,
                           const unsigned char*, int, void*) { return true; },
                        nullptr);
  std::string err, warn;
  return loader.LoadBinaryFromFile(model, &err, &warn, path);
}

// Multiplies the float VEC3 data of an accessor (or the translation column of its MAT4s).
inline void ScaleAccessor(tinygltf::Model& m, int accessor, double k) {
  const tinygltf::Accessor& a = m.accessors[static_cast<std::size_t>(accessor)];
  ASSERT_EQ(a.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
  const tinygltf::BufferView& v = m.bufferViews[static_cast<std::size_t>(a.bufferView)];
  unsigned char* base =
      m.buffers[static_cast<std::size_t>(v.buffer)].data.data() + v.byteOffset + a.byteOffset;
  const bool mat = a.type == TINYGLTF_TYPE_MAT4;
  const std::size_t elem = mat ? 64 : 12;
  const std::size_t stride = v.byteStride ? v.byteStride : elem;
  for (std::size_t i = 0; i < a.count; ++i) {
    float f[16];
    std::memcpy(f, base + i * stride, elem);
    for (int c = mat ? 12 : 0; c < (mat ? 15 : 3); ++c) f[c] = static_cast<float>(f[c] * k);
    std::memcpy(base + i * stride, f, elem);
  }
}

// Re-parents the WebXR hand's joint nodes (flat under "Armature" in the asset) into their
// WebXR chains, as rigs from modelling tools are: each joint's local transform made relative to
// its parent's, so that every world transform stays the same.
inline void ChainWebXrJoints(tinygltf::Model& m) {
  auto local = [](const tinygltf::Node& n) {
    glm::dmat4 t(1.0);
    if (n.translation.size() == 3)
      t = glm::translate(t, glm::dvec3(n.translation[0], n.translation[1], n.translation[2]));
    if (n.rotation.size() == 4)
      t = t *
          glm::mat4_cast(glm::dquat(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]));
    return t;
  };
  std::map<std::string, int> by_name;
  for (std::size_t i = 0; i < m.nodes.size(); ++i) by_name[m.nodes[i].name] = static_cast<int>(i);
  std::vector<glm::dmat4> world(m.nodes.size());
  for (std::size_t i = 0; i < m.nodes.size(); ++i) world[i] = local(m.nodes[i]);
  for (auto& n : m.nodes) {
    if (!IsWebXrJointName(n.name)) continue;
    const std::string parent(WebXrParentName(n.name));
    if (parent.empty()) continue;
    const int p = by_name.at(parent), self = by_name.at(n.name);
    const glm::dmat4 rel =
        glm::inverse(world[static_cast<std::size_t>(p)]) * world[static_cast<std::size_t>(self)];
    const glm::dquat q = glm::normalize(glm::quat_cast(glm::dmat3(rel)));
    n.translation = {rel[3].x, rel[3].y, rel[3].z};
    n.rotation = {q.x, q.y, q.z, q.w};
    for (auto& other : m.nodes) std::erase(other.children, self);
    m.nodes[static_cast<std::size_t>(p)].children.push_back(self);
  }
}

// The bytes of element `i` of an accessor (its buffer view's stride honoured).
inline unsigned char* AccessorElement(tinygltf::Model& m, int accessor, std::size_t i,
                                      std::size_t elem) {
  const tinygltf::Accessor& a = m.accessors[static_cast<std::size_t>(accessor)];
  const tinygltf::BufferView& v = m.bufferViews[static_cast<std::size_t>(a.bufferView)];
  const std::size_t stride = v.byteStride ? v.byteStride : elem;
  return m.buffers[static_cast<std::size_t>(v.buffer)].data.data() + v.byteOffset + a.byteOffset +
         i * stride;
}

inline glm::dmat4 NodeLocal(const tinygltf::Node& n) {
  glm::dmat4 t(1.0);
  if (n.translation.size() == 3)
    t = glm::translate(t, glm::dvec3(n.translation[0], n.translation[1], n.translation[2]));
  if (n.rotation.size() == 4)
    t = t * glm::mat4_cast(glm::dquat(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]));
  return t;
}

inline void SetNodeLocal(tinygltf::Node& n, const glm::dmat4& m) {
  const glm::dquat q = glm::normalize(glm::quat_cast(glm::dmat3(m)));
  n.translation = {m[3].x, m[3].y, m[3].z};
  n.rotation = {q.x, q.y, q.z, q.w};
}

// The same hand with other bone frames: turns the bind frame of each named joint by `turn[name]`
// about its own origin (new world = old world * turn): the node's local rotation, its children's
// locals and its inverse bind matrix compensated, so every world position and the mesh stay. Run on
// a chained hierarchy.
inline void TurnJointFrames(tinygltf::Model& m, const std::map<std::string, glm::dquat>& turn) {
  std::map<int, int> parent;
  for (std::size_t i = 0; i < m.nodes.size(); ++i)
    for (int c : m.nodes[i].children) parent[c] = static_cast<int>(i);
  auto turn_of = [&](int node) {
    const auto it = turn.find(m.nodes[static_cast<std::size_t>(node)].name);
    return it == turn.end() ? glm::dmat4(1.0) : glm::dmat4(glm::mat4_cast(it->second));
  };
  // local'_j = turn_parent^-1 * local_j * turn_j, from the originals.
  std::vector<glm::dmat4> local(m.nodes.size());
  for (std::size_t i = 0; i < m.nodes.size(); ++i) local[i] = NodeLocal(m.nodes[i]);
  for (std::size_t i = 0; i < m.nodes.size(); ++i) {
    const int node = static_cast<int>(i);
    const auto p = parent.find(node);
    const glm::dmat4 up = p == parent.end() ? glm::dmat4(1.0) : turn_of(p->second);
    if (up == glm::dmat4(1.0) && turn_of(node) == glm::dmat4(1.0)) continue;
    SetNodeLocal(m.nodes[i], glm::inverse(up) * local[i] * turn_of(node));
  }
  for (const auto& skin : m.skins) {
    for (std::size_t k = 0; k < skin.joints.size(); ++k) {
      const glm::dmat4 t = turn_of(skin.joints[k]);
      if (t == glm::dmat4(1.0)) continue;
      unsigned char* e = AccessorElement(m, skin.inverseBindMatrices, k, 64);
      float f[16];
      std::memcpy(f, e, 64);
      glm::dmat4 ibm(1.0);
      for (int c = 0; c < 16; ++c) ibm[c / 4][c % 4] = f[c];
      ibm = glm::inverse(t) * ibm;
      for (int c = 0; c < 16; ++c) f[c] = static_cast<float>(ibm[c / 4][c % 4]);
      std::memcpy(e, f, 64);
    }
  }
}

// Removes the named joints from the skin, as a rig made without them (most production hand rigs
// have no finger metacarpals): each one's children are re-parented to its parent node (their
// local transforms composed with its own, so every world transform stays), its skin weights go
// to its parent joint (the nearest ancestor in the skin) and its inverse bind matrix is
// dropped. The node itself stays in the model, childless and reached from no scene. Run it on a
// hierarchy (ChainWebXrJoints first for the WebXR hand).
inline void RemoveJoints(tinygltf::Model& m, const std::vector<std::string>& names) {
  auto local = [](const tinygltf::Node& n) {
    glm::dmat4 t(1.0);
    if (n.translation.size() == 3)
      t = glm::translate(t, glm::dvec3(n.translation[0], n.translation[1], n.translation[2]));
    if (n.rotation.size() == 4)
      t = t *
          glm::mat4_cast(glm::dquat(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]));
    if (n.scale.size() == 3) t = glm::scale(t, glm::dvec3(n.scale[0], n.scale[1], n.scale[2]));
    return t;
  };
  for (const std::string& name : names) {
    int r = -1, parent = -1;
    for (std::size_t i = 0; i < m.nodes.size(); ++i)
      if (m.nodes[i].name == name) r = static_cast<int>(i);
    ASSERT_GE(r, 0) << "no node " << name;
    for (std::size_t i = 0; i < m.nodes.size(); ++i)
      for (int c : m.nodes[i].children)
        if (c == r) parent = static_cast<int>(i);
    ASSERT_GE(parent, 0) << name << " has no parent node (ChainWebXrJoints first)";
    tinygltf::Node& removed = m.nodes[static_cast<std::size_t>(r)];
    const glm::dmat4 removed_local = local(removed);
    for (int c : removed.children) {
      tinygltf::Node& child = m.nodes[static_cast<std::size_t>(c)];
      const glm::dmat4 t = removed_local * local(child);
      const glm::dvec3 scale{glm::length(glm::dvec3(t[0])), glm::length(glm::dvec3(t[1])),
                             glm::length(glm::dvec3(t[2]))};
      const glm::dmat3 rot{glm::dvec3(t[0]) / scale.x, glm::dvec3(t[1]) / scale.y,
                           glm::dvec3(t[2]) / scale.z};
      const glm::dquat q = glm::normalize(glm::quat_cast(rot));
      child.translation = {t[3].x, t[3].y, t[3].z};
      child.rotation = {q.x, q.y, q.z, q.w};
      child.scale = {scale.x, scale.y, scale.z};
      m.nodes[static_cast<std::size_t>(parent)].children.push_back(c);
    }
    removed.children.clear();
    std::erase(m.nodes[static_cast<std::size_t>(parent)].children, r);

    for (std::size_t si = 0; si < m.skins.size(); ++si) {
      tinygltf::Skin& skin = m.skins[si];
      const auto at = std::find(skin.joints.begin(), skin.joints.end(), r);
      if (at == skin.joints.end()) continue;
      const int k = static_cast<int>(at - skin.joints.begin());
      // The parent joint: the nearest ancestor node in the skin.
      int pk = -1;
      for (int a = parent; a >= 0 && pk < 0;) {
        const auto it = std::find(skin.joints.begin(), skin.joints.end(), a);
        if (it != skin.joints.end()) {
          pk = static_cast<int>(it - skin.joints.begin());
          break;
        }
        int up = -1;
        for (std::size_t i = 0; i < m.nodes.size(); ++i)
          for (int c : m.nodes[i].children)
            if (c == a) up = static_cast<int>(i);
        a = up;
      }
      ASSERT_GE(pk, 0) << name << " has no parent joint in the skin";
      const int new_pk = pk > k ? pk - 1 : pk;
      skin.joints.erase(at);
      if (skin.inverseBindMatrices >= 0) {
        tinygltf::Accessor& ibm = m.accessors[static_cast<std::size_t>(skin.inverseBindMatrices)];
        for (std::size_t i = static_cast<std::size_t>(k); i + 1 < ibm.count; ++i)
          std::memmove(AccessorElement(m, skin.inverseBindMatrices, i, 64),
                       AccessorElement(m, skin.inverseBindMatrices, i + 1, 64), 64);
        --ibm.count;
      }
      // The weights of every mesh this skin deforms.
      std::vector<int> done;
      for (const auto& node : m.nodes) {
        if (node.skin != static_cast<int>(si) || node.mesh < 0) continue;
        for (const auto& prim : m.meshes[static_cast<std::size_t>(node.mesh)].primitives) {
          for (const auto& [key, accessor] : prim.attributes) {
            if (!key.starts_with("JOINTS_") ||
                std::find(done.begin(), done.end(), accessor) != done.end())
              continue;
            done.push_back(accessor);
            const tinygltf::Accessor& a = m.accessors[static_cast<std::size_t>(accessor)];
            ASSERT_TRUE(a.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
                        a.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
            const bool bytes = a.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE;
            auto remap = [&](int j) { return j == k ? new_pk : (j > k ? j - 1 : j); };
            for (std::size_t i = 0; i < a.count; ++i) {
              unsigned char* e = AccessorElement(m, accessor, i, bytes ? 4 : 8);
              for (int c = 0; c < 4; ++c) {
                if (bytes) {
                  e[c] = static_cast<unsigned char>(remap(e[c]));
                } else {
                  std::uint16_t v;
                  std::memcpy(&v, e + 2 * c, 2);
                  v = static_cast<std::uint16_t>(remap(v));
                  std::memcpy(e + 2 * c, &v, 2);
                }
              }
            }
          }
        }
      }
    }
  }
}

// The model with every node's translation and the mesh (positions and inverse bind
// translations) multiplied by `units`, re-rooted under a node "Room" with translation `t`,
// rotation `r` and uniform `scale`, and its nodes renamed by `rename` (old name -> new; others
// kept); as GLB bytes. Textures are dropped (the loader never reads them).
inline std::string Rewritten(tinygltf::Model m, double units, const glm::dvec3& t,
                             const glm::dquat& r, double scale,
                             const std::map<std::string, std::string>& rename = {}) {
  m.images.clear();
  m.textures.clear();
  m.samplers.clear();
  for (auto& mat : m.materials) {
    mat.pbrMetallicRoughness.baseColorTexture = {};
    mat.pbrMetallicRoughness.metallicRoughnessTexture = {};
    mat.normalTexture = {};
    mat.occlusionTexture = {};
    mat.emissiveTexture = {};
  }
  for (auto& n : m.nodes) {
    EXPECT_TRUE(n.matrix.empty());
    for (auto& x : n.translation) x *= units;
    if (auto it = rename.find(n.name); it != rename.end()) n.name = it->second;
  }
  if (units != 1.0) {
    for (const auto& mesh : m.meshes)
      for (const auto& p : mesh.primitives) ScaleAccessor(m, p.attributes.at("POSITION"), units);
    for (const auto& s : m.skins) ScaleAccessor(m, s.inverseBindMatrices, units);
  }
  tinygltf::Node root;
  root.name = "Room";
  root.translation = {t.x, t.y, t.z};
  root.rotation = {r.x, r.y, r.z, r.w};
  root.scale = {scale, scale, scale};
  const int id = static_cast<int>(m.nodes.size());
  for (auto& scene : m.scenes) {
    root.children = scene.nodes;
    scene.nodes = {id};
  }
  m.nodes.push_back(root);
  std::ostringstream out;
  tinygltf::TinyGLTF writer;
  EXPECT_TRUE(writer.WriteGltfSceneToStream(&m, out, false, true));
  return out.str();
}

}  // namespace handcast::test
