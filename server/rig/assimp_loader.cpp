#include "rig/assimp_loader.h"

#include <assimp/MemoryIOWrapper.h>
#include <assimp/config.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <assimp/IOStream.hpp>
#include <assimp/IOSystem.hpp>
#include <assimp/Importer.hpp>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <map>

#include "core/file_io.h"
#include "rig/joint_frames.h"

namespace handcast {
namespace {

// Serves the one file read into memory; every other file the asset names is refused.
class OneFileIo : public Assimp::IOSystem {
 public:
  OneFileIo(std::string name, const std::string* bytes) : name_(std::move(name)), bytes_(bytes) {}
  bool Exists(const char* file) const override { return file != nullptr && name_ == file; }
  char getOsSeparator() const override { return '/'; }
  Assimp::IOStream* Open(const char* file, const char* mode) override {
    if (!Exists(file) || mode == nullptr || mode[0] != 'r') {
      if (file != nullptr && name_ != file)
        spdlog::warn("{}: refused to open '{}', which the asset names", name_, file);
      return nullptr;
    }
    return new Assimp::MemoryIOStream(reinterpret_cast<const std::uint8_t*>(bytes_->data()),
                                      bytes_->size(), false);
  }
  void Close(Assimp::IOStream* stream) override { delete stream; }

 private:
  std::string name_;
  const std::string* bytes_;
};

glm::dmat4 ToGlm(const aiMatrix4x4& m) {
  glm::dmat4 out(1.0);
  for (unsigned r = 0; r < 4; ++r)
    for (unsigned c = 0; c < 4; ++c) out[static_cast<int>(c)][static_cast<int>(r)] = m[r][c];
  return out;
}

bool AllFinite(const glm::dmat4& m) {
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r)
      if (!std::isfinite(m[c][r])) return false;
  return true;
}

double MaxAbsDifference(const glm::dmat4& a, const glm::dmat4& b) {
  double d = 0.0;
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) d = std::max(d, std::fabs(a[c][r] - b[c][r]));
  return d;
}

// The scene graph flattened: parents before children.
struct Nodes {
  std::vector<const aiNode*> node;
  std::vector<int> parent;
  std::vector<glm::dmat4> world;
};

Nodes Flatten(const aiNode* root) {
  Nodes n;
  std::vector<std::pair<const aiNode*, int>> stack{{root, -1}};
  while (!stack.empty() && n.node.size() < (1u << 22)) {
    auto [node, parent] = stack.back();
    stack.pop_back();
    const int index = static_cast<int>(n.node.size());
    n.node.push_back(node);
    n.parent.push_back(parent);
    const glm::dmat4 local = ToGlm(node->mTransformation);
    n.world.push_back(parent < 0 ? local : n.world[static_cast<std::size_t>(parent)] * local);
    for (unsigned c = node->mNumChildren; c-- > 0;)
      if (node->mChildren[c] != nullptr) stack.emplace_back(node->mChildren[c], index);
  }
  return n;
}

// FBX's UnitScaleFactor (centimetres per file unit), when the file says it.
double FbxUnitScale(const aiScene& scene) {
  if (scene.mMetaData == nullptr) return 0.0;
  double d = 0.0;
  float f = 0.0f;
  if (scene.mMetaData->Get("UnitScaleFactor", d)) return d;
  if (scene.mMetaData->Get("UnitScaleFactor", f)) return f;
  return 0.0;
}

std::string Lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

}  // namespace

bool IsAssimpRigPath(std::string_view path) {
  const std::string ext = Lower(std::filesystem::path(path).extension().string());
  return ext == ".dae" || ext == ".fbx";
}

StatusOr<Rig> LoadAssimpRig(const std::string& path, const AssimpLoadOptions& options) {
  const std::string& label = path;
  HANDCAST_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(path, 256ull << 20));
  const bool fbx = Lower(std::filesystem::path(path).extension().string()) == ".fbx";

  Assimp::Importer importer;
  importer.SetIOHandler(new OneFileIo(path, &bytes));  // the importer owns it
  importer.SetPropertyBool(AI_CONFIG_IMPORT_COLLADA_USE_COLLADA_NAMES, true);
  importer.SetPropertyBool(AI_CONFIG_IMPORT_FBX_PRESERVE_PIVOTS, false);
  importer.SetPropertyBool(AI_CONFIG_IMPORT_FBX_READ_ANIMATIONS, false);
  importer.SetPropertyBool(AI_CONFIG_IMPORT_NO_SKELETON_MESHES, true);
  const aiScene* ai =
      importer.ReadFile(path, aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                                  aiProcess_ValidateDataStructure);
  if (ai == nullptr || ai->mRootNode == nullptr)
    return ParseError(label + ": not a readable " + (fbx ? "FBX" : "COLLADA") +
                      " file (assimp: " + importer.GetErrorString() + ")");

  const Nodes nodes = Flatten(ai->mRootNode);
  for (std::size_t i = 0; i < nodes.node.size(); ++i)
    if (!AllFinite(nodes.world[i]))
      return InvalidArgument(label + ": node '" + nodes.node[i]->mName.C_Str() +
                             "' has a non-finite transform");

  // --- The skinned mesh: the node with the most skinned vertices ------------------------
  std::vector<std::pair<int, std::size_t>> skinned;  // node, skinned vertices
  for (std::size_t i = 0; i < nodes.node.size(); ++i) {
    const aiNode* n = nodes.node[i];
    std::size_t count = 0;
    for (unsigned k = 0; k < n->mNumMeshes; ++k) {
      if (n->mMeshes[k] >= ai->mNumMeshes) continue;
      const aiMesh* m = ai->mMeshes[n->mMeshes[k]];
      if (m != nullptr && m->HasBones()) count += m->mNumVertices;
    }
    if (count > 0) skinned.emplace_back(static_cast<int>(i), count);
  }
  int mesh_node = -1;
  std::size_t best = 0;
  for (const auto& [i, count] : skinned)
    if (count > best) {
      best = count;
      mesh_node = i;
    }
  std::vector<std::string> others;
  for (const auto& [i, count] : skinned)
    if (i != mesh_node) others.emplace_back(nodes.node[static_cast<std::size_t>(i)]->mName.C_Str());
  if (mesh_node < 0) return Unsupported(label + ": no skinned mesh (no mesh has bones)");
  const aiNode* mnode = nodes.node[static_cast<std::size_t>(mesh_node)];
  if (!others.empty()) {
    std::string list;
    for (const auto& o : others) list += (list.empty() ? "'" : ", '") + o + "'";
    spdlog::warn("{}: {} skinned meshes; loading '{}' ({} vertices, the most), not {}", label,
                 others.size() + 1, mnode->mName.C_Str(), best, list);
  }
  std::vector<const aiMesh*> meshes;
  for (unsigned k = 0; k < mnode->mNumMeshes; ++k) {
    const aiMesh* m = ai->mMeshes[mnode->mMeshes[k]];
    if (m->HasBones())
      meshes.push_back(m);
    else
      spdlog::warn("{}: mesh '{}' of node '{}' has no bones: not loaded", label, m->mName.C_Str(),
                   mnode->mName.C_Str());
  }

  // --- Bones: name -> offset matrix (mesh space to bone space) --------------------------
  std::map<std::string, glm::dmat4> offsets;
  for (const aiMesh* m : meshes)
    for (unsigned b = 0; b < m->mNumBones; ++b) {
      const aiBone* bone = m->mBones[b];
      const glm::dmat4 off = ToGlm(bone->mOffsetMatrix);
      if (!AllFinite(off))
        return InvalidArgument(label + ": bone '" + bone->mName.C_Str() +
                               "' has a non-finite offset (inverse bind) matrix");
      auto [it, inserted] = offsets.emplace(bone->mName.C_Str(), off);
      if (!inserted &&
          MaxAbsDifference(it->second, off) > 1e-5 * std::max(1.0, glm::length(off[3])))
        return Unsupported(label + ": bone '" + it->first +
                           "' has different bind matrices in the meshes of '" +
                           mnode->mName.C_Str() + "'");
    }
  // The node of every bone, by name.
  std::map<std::string, int> node_of;
  for (std::size_t i = 0; i < nodes.node.size(); ++i)
    node_of.emplace(nodes.node[i]->mName.C_Str(), static_cast<int>(i));
  std::vector<char> is_bone(nodes.node.size(), 0), in_skeleton(nodes.node.size(), 0);
  for (const auto& [name, off] : offsets) {
    auto it = node_of.find(name);
    if (it == node_of.end())
      return InvalidArgument(label + ": bone '" + name + "' has no node in the scene");
    is_bone[static_cast<std::size_t>(it->second)] = 1;
  }
  // The deepest node above every bone; the skeleton lies below it (it too when it is a bone).
  auto ancestors = [&](int i) {
    std::vector<int> chain;
    for (int p = i; p >= 0; p = nodes.parent[static_cast<std::size_t>(p)]) chain.push_back(p);
    std::reverse(chain.begin(), chain.end());
    return chain;
  };
  std::vector<int> common;
  for (std::size_t i = 0; i < nodes.node.size(); ++i) {
    if (!is_bone[i]) continue;
    const std::vector<int> chain = ancestors(static_cast<int>(i));
    if (common.empty()) {
      common = chain;
      continue;
    }
    std::size_t k = 0;
    while (k < common.size() && k < chain.size() && common[k] == chain[k]) ++k;
    common.resize(k);
  }
  const int top = common.empty() ? -1 : common.back();
  for (std::size_t i = 0; i < nodes.node.size(); ++i) {
    if (!is_bone[i]) continue;
    // The bone and the nodes between it and `top`.
    for (int p = static_cast<int>(i); p >= 0 && p != top;
         p = nodes.parent[static_cast<std::size_t>(p)])
      in_skeleton[static_cast<std::size_t>(p)] = 1;
  }
  if (top >= 0 && is_bone[static_cast<std::size_t>(top)])
    in_skeleton[static_cast<std::size_t>(top)] = 1;
  // Below a bone: the nodes without meshes (nodes come parents first).
  for (std::size_t i = 0; i < nodes.node.size(); ++i) {
    const int p = nodes.parent[i];
    if (!in_skeleton[i] && p >= 0 && in_skeleton[static_cast<std::size_t>(p)] &&
        nodes.node[i]->mNumMeshes == 0)
      in_skeleton[i] = 1;
  }

  Rig rig;
  rig.source = label;
  rig.name = std::filesystem::path(label).stem().string();
  Skeleton& sk = rig.skeleton;
  std::vector<int> joint_of_node(nodes.node.size(), -1);
  std::vector<int> joint_node;
  for (std::size_t i = 0; i < nodes.node.size(); ++i) {
    if (!in_skeleton[i]) continue;
    joint_of_node[i] = static_cast<int>(joint_node.size());
    joint_node.push_back(static_cast<int>(i));
    std::string name = nodes.node[i]->mName.C_Str();
    if (name.empty()) name = "joint" + std::to_string(joint_node.size() - 1);
    sk.names.push_back(name);
  }
  const std::size_t joint_count = joint_node.size();
  if (joint_count > 65535) return Unsupported(label + ": more than 65535 joints");
  for (std::size_t j = 0; j < joint_count; ++j) {
    int p = nodes.parent[static_cast<std::size_t>(joint_node[j])];
    sk.parents.push_back(p >= 0 ? joint_of_node[static_cast<std::size_t>(p)] : -1);
  }

  // --- Mesh and weights -------------------------------------------------------------------
  std::vector<std::vector<std::pair<int, float>>> influences;
  for (const aiMesh* m : meshes) {
    const std::string where = label + ": mesh '" + m->mName.C_Str() + "'";
    const std::size_t base = rig.mesh.positions_m.size();
    const std::size_t count = m->mNumVertices;
    if (base + count > (1u << 31)) return Unsupported(where + ": too many vertices");
    for (std::size_t i = 0; i < count; ++i) {
      const aiVector3D& p = m->mVertices[i];
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
        return InvalidArgument(where + ": vertex " + std::to_string(i) +
                               " has a non-finite position");
      rig.mesh.positions_m.emplace_back(p.x, p.y, p.z);
      glm::vec3 n(0.0f);
      if (m->HasNormals()) n = glm::vec3(m->mNormals[i].x, m->mNormals[i].y, m->mNormals[i].z);
      if (!std::isfinite(n.x) || !std::isfinite(n.y) || !std::isfinite(n.z)) n = glm::vec3(0.0f);
      rig.mesh.normals.push_back(n);
    }
    for (unsigned f = 0; f < m->mNumFaces; ++f) {
      const aiFace& face = m->mFaces[f];
      if (face.mNumIndices != 3)
        return Unsupported(where + ": face " + std::to_string(f) + " has " +
                           std::to_string(face.mNumIndices) +
                           " corners; only triangle meshes are supported");
      for (unsigned k = 0; k < 3; ++k) {
        if (face.mIndices[k] >= count)
          return InvalidArgument(where + ": face " + std::to_string(f) + " names vertex " +
                                 std::to_string(face.mIndices[k]) + " of " + std::to_string(count));
        rig.mesh.indices.push_back(static_cast<std::uint32_t>(base + face.mIndices[k]));
      }
    }
    influences.resize(base + count);
    for (unsigned b = 0; b < m->mNumBones; ++b) {
      const aiBone* bone = m->mBones[b];
      const int j = joint_of_node[static_cast<std::size_t>(node_of.at(bone->mName.C_Str()))];
      for (unsigned k = 0; k < bone->mNumWeights; ++k) {
        const aiVertexWeight& vw = bone->mWeights[k];
        if (vw.mVertexId >= count)
          return InvalidArgument(where + ": bone '" + bone->mName.C_Str() + "' weights vertex " +
                                 std::to_string(vw.mVertexId) + " of " + std::to_string(count));
        if (!std::isfinite(vw.mWeight) || vw.mWeight < 0.0f)
          return InvalidArgument(where + ": bone '" + bone->mName.C_Str() + "' gives vertex " +
                                 std::to_string(vw.mVertexId) + " a negative or non-finite weight");
        if (vw.mWeight > 0.0f) influences[base + vw.mVertexId].emplace_back(j, vw.mWeight);
      }
    }
  }
  if (rig.mesh.indices.empty())
    return InvalidArgument(label + ": the skinned mesh has no triangles");

  // --- Bind frames in mesh space, and the scene's transform -----------------------------
  // assimp skins v by sum_j w_j world(bone j) offset_j v: at rest a viewer shows scene v with
  // scene = world(bone) offset for every bone. `scene` comes from the first bone (parents come
  // first, so the highest); bones whose nodes are not at their bind pose are named in a warning.
  // Joints that are not bones take their bind frames from their nodes: inverse(scene) world.
  //
  // Which space the offsets map from is read two ways by exporters: assimp's own (the mesh's
  // local space: FBX) or the file's world (Blender's COLLADA exporter: inverse bind matrices of
  // the joints' world frames, vertices local to a mesh node under a scaled root). Where the mesh
  // node's transform is not the identity, the reading that puts the bones' joints nearest
  // the surface (mean distance from each joint to its nearest vertex) is taken.
  std::size_t ref = joint_count;
  for (std::size_t j = 0; j < joint_count && ref == joint_count; ++j)
    if (is_bone[static_cast<std::size_t>(joint_node[j])]) ref = j;
  auto world_of = [&](std::size_t j) {
    return nodes.world[static_cast<std::size_t>(joint_node[j])];
  };
  // The mesh node's transform in the file's own world: below assimp's root node, which carries
  // the corrections assimp applies (COLLADA's up axis and <unit>).
  const glm::dmat4 mesh_world =
      glm::inverse(nodes.world[0]) * nodes.world[static_cast<std::size_t>(mesh_node)];
  if (MaxAbsDifference(mesh_world, glm::dmat4(1.0)) > 1e-9 &&
      std::fabs(glm::determinant(glm::dmat3(mesh_world))) > 1e-18) {
    auto mean_nearest = [&](const glm::dmat4& to_world) {
      const std::size_t n = rig.mesh.positions_m.size();
      const std::size_t step = std::max<std::size_t>(1, n / 20000);
      double sum = 0.0;
      int bones = 0;
      for (std::size_t j = 0; j < joint_count; ++j) {
        if (!is_bone[static_cast<std::size_t>(joint_node[j])]) continue;
        const glm::dvec3 at(world_of(j)[3]);
        double nearest = 1e300;
        for (std::size_t v = 0; v < n; v += step)
          nearest = std::min(
              nearest,
              glm::distance(
                  at, glm::dvec3(to_world * glm::dvec4(glm::dvec3(rig.mesh.positions_m[v]), 1.0))));
        sum += nearest;
        ++bones;
      }
      return bones > 0 ? sum / bones : 0.0;
    };
    const glm::dmat4 local = world_of(ref) * offsets.at(sk.names[ref]);
    const double d_local = mean_nearest(local), d_world = mean_nearest(local * mesh_world);
    if (d_world < d_local) {
      spdlog::info(
          "{}: the bind matrices are of the joints' world frames (the mesh node's transform "
          "applies first: joints {:.3g} from the surface, against {:.3g} the other way)",
          label, d_world, d_local);
      for (auto& [name, off] : offsets) off = off * mesh_world;
    }
  }
  const glm::dmat4 scene_nodes = world_of(ref) * offsets.at(sk.names[ref]);
  if (!AllFinite(scene_nodes) || !(std::fabs(glm::determinant(glm::dmat3(scene_nodes))) > 1e-18))
    return Unsupported(label + ": the transform above the skeleton is singular or not finite");
  const glm::dmat4 mesh_from_scene = glm::inverse(scene_nodes);
  std::size_t disagree = 0;
  std::string first;
  const double s_nodes = std::cbrt(std::fabs(glm::determinant(glm::dmat3(scene_nodes))));
  sk.bind_world.resize(joint_count);
  for (std::size_t j = 0; j < joint_count; ++j) {
    if (is_bone[static_cast<std::size_t>(joint_node[j])]) {
      const glm::dmat4& off = offsets.at(sk.names[j]);
      if (!(std::fabs(glm::determinant(glm::dmat3(off))) > 1e-18))
        return Unsupported(label + ": bone '" + sk.names[j] + "' has a singular offset matrix");
      sk.bind_world[j] = glm::mat4(glm::inverse(off));
      if (MaxAbsDifference(world_of(j) * off, scene_nodes) > 1e-4 * std::max(1.0, s_nodes) &&
          disagree++ == 0)
        first = sk.names[j];
    } else {
      sk.bind_world[j] = glm::mat4(mesh_from_scene * world_of(j));
    }
  }
  if (disagree > 0)
    spdlog::warn(
        "{}: {} bones ('{}' first) are not at their bind pose in the scene's nodes; the bind pose "
        "is taken from the offset matrices, placed like '{}'",
        label, disagree, first, sk.names[ref]);
  sk.inverse_bind.resize(joint_count);
  for (std::size_t j = 0; j < joint_count; ++j) sk.inverse_bind[j] = glm::inverse(sk.bind_world[j]);

  glm::dmat4 scene = scene_nodes;
  if (fbx) {
    const double cm_per_unit = FbxUnitScale(*ai);
    if (cm_per_unit > 0.0 && std::isfinite(cm_per_unit)) {
      spdlog::debug("{}: UnitScaleFactor {} (centimetres per unit)", label, cm_per_unit);
      scene = glm::dmat4(glm::dmat3(0.01 * cm_per_unit)) * scene;
    } else {
      spdlog::warn("{}: no UnitScaleFactor: file units taken as centimetres (FBX's default)",
                   label);
      scene = glm::dmat4(glm::dmat3(0.01)) * scene;
    }
  }

  HANDCAST_RETURN_IF_ERROR(ApplySceneTransform(scene, label, rig));
  HANDCAST_RETURN_IF_ERROR(sk.Finalize().WithContext(label));

  CompleteVertexNormals(rig.mesh);  // missing or zero normals: from the surface

  HANDCAST_ASSIGN_OR_RETURN(rig.artist_weights,
                            PackSkinWeights(influences, options.prune_influences, label));
  rig.default_weights = WeightSource::kArtist;
  rig.limits.assign(joint_count, JointLimitsDeg{});
  AssignDerivedJointAxes(rig, label);
  return rig;
}

}  // namespace handcast
