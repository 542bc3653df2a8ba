#include "rig/gltf_loader.h"

#include <spdlog/spdlog.h>
#include <tiny_gltf.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <glm/mat3x3.hpp>

#include "core/file_io.h"
#include "rig/joint_frames.h"
#include "rig/webxr_joints.h"

namespace handcast {
namespace {

// We never need the textures: skip decoding images entirely.
bool SkipImage(tinygltf::Image*, const int, std::string*, std::string*, int, int,
               const unsigned char*, int, void*) {
  return true;
}

// Filesystem access for external buffers (.gltf with "uri": "x.bin"): only regular files inside
// the asset's own folder, never absolute paths or "..", no shell expansion, at most 256 MiB.
struct ConfinedFs {
  std::filesystem::path root;  // empty: no external files at all
};

bool ResolveInside(const ConfinedFs& fs, const std::string& path, std::filesystem::path& out) {
  if (fs.root.empty()) return false;
  std::error_code ec;
  const auto root = std::filesystem::weakly_canonical(fs.root, ec);
  if (ec) return false;
  const auto full = std::filesystem::weakly_canonical(std::filesystem::path(path), ec);
  if (ec) return false;
  const auto rel = full.lexically_relative(root);
  if (rel.empty() || *rel.begin() == "..") return false;
  out = full;
  return true;
}

bool ConfinedFileExists(const std::string& path, void* user) {
  std::filesystem::path p;
  std::error_code ec;
  return ResolveInside(*static_cast<ConfinedFs*>(user), path, p) &&
         std::filesystem::is_regular_file(p, ec);
}

std::string ConfinedExpand(const std::string& path, void*) { return path; }

bool ConfinedRead(std::vector<unsigned char>* out, std::string* err, const std::string& path,
                  void* user) {
  std::filesystem::path p;
  if (!ResolveInside(*static_cast<ConfinedFs*>(user), path, p)) {
    if (err) *err += "external file '" + path + "' is outside the asset's folder\n";
    return false;
  }
  std::error_code ec;
  if (!std::filesystem::is_regular_file(p, ec)) {
    if (err) *err += "external file '" + path + "' is not a regular file\n";
    return false;
  }
  auto bytes = ReadFileToString(p.string(), 256ull << 20);
  if (!bytes.ok()) {
    if (err) *err += bytes.status().message() + "\n";
    return false;
  }
  out->assign(bytes->begin(), bytes->end());
  return true;
}

bool RefuseWrite(std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
  if (err) *err += "writing files is disabled\n";
  return false;
}

int ComponentSize(int component_type) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return 2;
    case TINYGLTF_COMPONENT_TYPE_INT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
      return 4;
    default:
      return 0;
  }
}

int ComponentCount(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR:
      return 1;
    case TINYGLTF_TYPE_VEC2:
      return 2;
    case TINYGLTF_TYPE_VEC3:
      return 3;
    case TINYGLTF_TYPE_VEC4:
      return 4;
    case TINYGLTF_TYPE_MAT4:
      return 16;
    default:
      return 0;
  }
}

double ReadComponent(const unsigned char* p, int component_type, bool normalized) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_FLOAT: {
      float f;
      std::memcpy(&f, p, 4);
      return f;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return normalized ? p[0] / 255.0 : p[0];
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      const auto v = static_cast<std::int8_t>(p[0]);
      return normalized ? std::max(v / 127.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      std::uint16_t v;
      std::memcpy(&v, p, 2);
      return normalized ? v / 65535.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      std::int16_t v;
      std::memcpy(&v, p, 2);
      return normalized ? std::max(v / 32767.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
      std::uint32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case TINYGLTF_COMPONENT_TYPE_INT: {
      std::int32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
    default:
      return 0.0;
  }
}

// Reads accessor `index` as doubles, `components` per element, with every byte range checked.
Status ReadAccessor(const tinygltf::Model& model, int index, int components,
                    const std::string& what, std::vector<double>& out) {
  if (index < 0 || index >= static_cast<int>(model.accessors.size()))
    return InvalidArgument(what + ": accessor " + std::to_string(index) + " does not exist");
  const tinygltf::Accessor& a = model.accessors[static_cast<std::size_t>(index)];
  const int csize = ComponentSize(a.componentType);
  const int ccount = ComponentCount(a.type);
  if (csize == 0 || ccount != components)
    return InvalidArgument(what + ": accessor " + std::to_string(index) + " has type " +
                           std::to_string(a.type) + "/" + std::to_string(a.componentType) +
                           ", expected " + std::to_string(components) + " components");
  if (a.sparse.isSparse) return Unsupported(what + ": sparse accessors are not supported");
  const std::size_t count = a.count;
  out.assign(count * static_cast<std::size_t>(components), 0.0);
  if (a.bufferView < 0) return Status::Ok();  // all zeros, per the glTF spec
  if (a.bufferView >= static_cast<int>(model.bufferViews.size()))
    return InvalidArgument(what + ": bufferView " + std::to_string(a.bufferView) +
                           " does not exist");
  const tinygltf::BufferView& view = model.bufferViews[static_cast<std::size_t>(a.bufferView)];
  if (view.buffer < 0 || view.buffer >= static_cast<int>(model.buffers.size()))
    return InvalidArgument(what + ": buffer " + std::to_string(view.buffer) + " does not exist");
  const std::vector<unsigned char>& data =
      model.buffers[static_cast<std::size_t>(view.buffer)].data;
  const std::size_t elem = static_cast<std::size_t>(csize) * static_cast<std::size_t>(components);
  const std::size_t stride = view.byteStride ? view.byteStride : elem;
  if (stride < elem) return InvalidArgument(what + ": byteStride smaller than the element");
  if (count == 0) return Status::Ok();
  const std::size_t begin = view.byteOffset + a.byteOffset;
  // Overflow-safe: (count - 1) * stride + elem must fit in the view and the view in the buffer.
  if (count - 1 > (SIZE_MAX - elem) / stride) return InvalidArgument(what + ": accessor too large");
  const std::size_t span = (count - 1) * stride + elem;
  if (a.byteOffset > view.byteLength || span > view.byteLength - a.byteOffset ||
      view.byteOffset > data.size() || view.byteLength > data.size() - view.byteOffset)
    return InvalidArgument(what + ": accessor " + std::to_string(index) + " reads past its buffer");
  for (std::size_t i = 0; i < count; ++i) {
    const unsigned char* p = data.data() + begin + i * stride;
    for (int c = 0; c < components; ++c)
      out[i * static_cast<std::size_t>(components) + static_cast<std::size_t>(c)] =
          ReadComponent(p + c * csize, a.componentType, a.normalized);
  }
  return Status::Ok();
}

bool AllFinite(const std::vector<double>& v) {
  for (double d : v)
    if (!std::isfinite(d)) return false;
  return true;
}

// A node's local transform (glTF: `matrix`, or translation · rotation · scale).
glm::dmat4 NodeLocal(const tinygltf::Node& n) {
  if (n.matrix.size() == 16) {
    glm::dmat4 m(1.0);
    for (int k = 0; k < 16; ++k) glm::value_ptr(m)[k] = n.matrix[static_cast<std::size_t>(k)];
    return m;
  }
  glm::dmat4 m(1.0);
  if (n.translation.size() == 3)
    m = glm::translate(m, glm::dvec3(n.translation[0], n.translation[1], n.translation[2]));
  if (n.rotation.size() == 4)
    m = m * glm::mat4_cast(glm::normalize(
                glm::dquat(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2])));
  if (n.scale.size() == 3) m = glm::scale(m, glm::dvec3(n.scale[0], n.scale[1], n.scale[2]));
  return m;
}

// The world transform of every node of the scene graph (the product of its ancestors' locals).
std::vector<glm::dmat4> NodeWorlds(const tinygltf::Model& model, const std::vector<int>& parent) {
  const std::size_t n = model.nodes.size();
  std::vector<glm::dmat4> world(n, glm::dmat4(1.0));
  std::vector<char> done(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    // Walk up to the first node already done (or a root), then down again.
    std::vector<std::size_t> chain;
    for (int p = static_cast<int>(i);
         p >= 0 && !done[static_cast<std::size_t>(p)] && chain.size() <= n;
         p = parent[static_cast<std::size_t>(p)])
      chain.push_back(static_cast<std::size_t>(p));
    for (auto it = chain.rbegin(); it != chain.rend(); ++it) {
      const int p = parent[*it];
      world[*it] = (p >= 0 ? world[static_cast<std::size_t>(p)] : glm::dmat4(1.0)) *
                   NodeLocal(model.nodes[*it]);
      done[*it] = 1;
    }
  }
  return world;
}

bool AllFinite(const glm::dmat4& m) {
  for (int k = 0; k < 16; ++k)
    if (!std::isfinite(glm::value_ptr(m)[k])) return false;
  return true;
}

double MaxAbsDifference(const glm::dmat4& a, const glm::dmat4& b) {
  double d = 0.0;
  for (int k = 0; k < 16; ++k)
    d = std::max(d, std::fabs(glm::value_ptr(a)[k] - glm::value_ptr(b)[k]));
  return d;
}

}  // namespace

StatusOr<Rig> LoadGltfRigFromMemory(std::string_view bytes, const std::string& label,
                                    const GltfLoadOptions& options, const std::string& base_dir) {
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(SkipImage, nullptr);
  ConfinedFs confined{base_dir.empty() ? std::filesystem::path() : std::filesystem::path(base_dir)};
  loader.SetFsCallbacks(tinygltf::FsCallbacks{ConfinedFileExists, ConfinedExpand, ConfinedRead,
                                              RefuseWrite, &confined});
  tinygltf::Model model;
  std::string err, warn;
  const auto* data = reinterpret_cast<const unsigned char*>(bytes.data());
  const bool binary = bytes.size() >= 4 && std::memcmp(bytes.data(), "glTF", 4) == 0;
  bool ok = false;
  if (bytes.size() > std::numeric_limits<unsigned int>::max())
    return InvalidArgument(label + ": file too large");
  if (binary) {
    ok = loader.LoadBinaryFromMemory(&model, &err, &warn, data,
                                     static_cast<unsigned int>(bytes.size()), base_dir);
  } else {
    ok = loader.LoadASCIIFromString(&model, &err, &warn, bytes.data(),
                                    static_cast<unsigned int>(bytes.size()), base_dir);
  }
  if (!ok) {
    while (!err.empty() && (err.back() == '\n' || err.back() == '\r')) err.pop_back();
    return ParseError(label +
                      ": not a readable glTF 2.0 file: " + (err.empty() ? "unknown error" : err));
  }

  // The first node that has both a mesh and a skin.
  int mesh_node = -1;
  for (std::size_t i = 0; i < model.nodes.size(); ++i) {
    const auto& n = model.nodes[i];
    if (n.mesh >= 0 && n.skin >= 0) {
      mesh_node = static_cast<int>(i);
      break;
    }
  }
  if (mesh_node < 0)
    return Unsupported(label + ": no skinned mesh (no node has both a mesh and a skin)");
  const tinygltf::Node& node = model.nodes[static_cast<std::size_t>(mesh_node)];
  if (node.mesh >= static_cast<int>(model.meshes.size()) ||
      node.skin >= static_cast<int>(model.skins.size()))
    return InvalidArgument(label + ": node " + std::to_string(mesh_node) +
                           " names a missing mesh or skin");
  const tinygltf::Skin& skin = model.skins[static_cast<std::size_t>(node.skin)];
  const tinygltf::Mesh& gmesh = model.meshes[static_cast<std::size_t>(node.mesh)];
  const std::size_t joint_count = skin.joints.size();
  if (joint_count == 0) return Unsupported(label + ": skin has no joints");
  if (joint_count > 65535) return Unsupported(label + ": skin has more than 65535 joints");

  Rig rig;
  rig.source = label;
  rig.name = gmesh.name.empty() ? std::filesystem::path(label).stem().string() : gmesh.name;

  // --- Skeleton ---------------------------------------------------------------------------
  Skeleton& sk = rig.skeleton;
  std::vector<int> node_parent(model.nodes.size(), -1);
  for (std::size_t i = 0; i < model.nodes.size(); ++i)
    for (int c : model.nodes[i].children)
      if (c >= 0 && c < static_cast<int>(model.nodes.size()))
        node_parent[static_cast<std::size_t>(c)] = static_cast<int>(i);
  std::vector<int> joint_of_node(model.nodes.size(), -1);
  for (std::size_t j = 0; j < joint_count; ++j) {
    const int nidx = skin.joints[j];
    if (nidx < 0 || nidx >= static_cast<int>(model.nodes.size()))
      return InvalidArgument(label + ": skin joint " + std::to_string(j) + " names missing node " +
                             std::to_string(nidx));
    joint_of_node[static_cast<std::size_t>(nidx)] = static_cast<int>(j);
    std::string name = model.nodes[static_cast<std::size_t>(nidx)].name;
    if (name.empty()) name = "joint" + std::to_string(j);
    sk.names.push_back(name);
  }
  // Inverse bind matrices: identity when absent (glTF spec).
  sk.inverse_bind.assign(joint_count, glm::mat4(1.0f));
  if (skin.inverseBindMatrices >= 0) {
    std::vector<double> ibm;
    HANDCAST_RETURN_IF_ERROR(
        ReadAccessor(model, skin.inverseBindMatrices, 16, label + ": inverseBindMatrices", ibm));
    if (ibm.size() != joint_count * 16)
      return InvalidArgument(label + ": inverseBindMatrices has " +
                             std::to_string(ibm.size() / 16) + " matrices for " +
                             std::to_string(joint_count) + " joints");
    if (!AllFinite(ibm))
      return InvalidArgument(label + ": inverseBindMatrices has non-finite values");
    for (std::size_t j = 0; j < joint_count; ++j)
      for (int k = 0; k < 16; ++k)
        glm::value_ptr(sk.inverse_bind[j])[k] =
            static_cast<float>(ibm[j * 16 + static_cast<std::size_t>(k)]);
  }
  sk.bind_world.resize(joint_count);
  for (std::size_t j = 0; j < joint_count; ++j) sk.bind_world[j] = glm::inverse(sk.inverse_bind[j]);

  bool flat = true;
  for (std::size_t j = 0; j < joint_count; ++j) {
    int p = node_parent[static_cast<std::size_t>(skin.joints[j])];
    for (int guard = 0; p >= 0 && joint_of_node[static_cast<std::size_t>(p)] < 0 && guard < 10000;
         ++guard)
      p = node_parent[static_cast<std::size_t>(p)];
    sk.parents.push_back(p >= 0 ? joint_of_node[static_cast<std::size_t>(p)] : -1);
    if (p >= 0) flat = false;
  }
  bool all_webxr = true;
  for (const auto& n : sk.names) all_webxr = all_webxr && IsWebXrJointName(n);
  const bool use_webxr = options.joint_naming == JointNaming::kWebXr ||
                         (options.joint_naming == JointNaming::kAuto && flat && all_webxr);
  if (use_webxr) {
    for (std::size_t j = 0; j < joint_count; ++j) {
      if (!IsWebXrJointName(sk.names[j]))
        return InvalidArgument(label + ": joint '" + sk.names[j] +
                               "' is not a WebXR hand joint name");
      const std::string_view parent = WebXrParentName(sk.names[j]);
      int pj = -1;
      if (!parent.empty()) {
        pj = sk.Find(parent);
        if (pj < 0)
          return InvalidArgument(label + ": joint '" + sk.names[j] + "' needs its WebXR parent '" +
                                 std::string(parent) + "', which the skin does not have");
      }
      sk.parents[j] = pj;
    }
  }
  // --- Placement and units from the scene ----------------------------------------------
  // glTF skins a vertex v by sum_j w_j world(joint j) inverseBind_j v, so at rest a viewer
  // (three.js) shows `scene` v with scene = world(joint) inverseBind for every joint: the nodes
  // above the skeleton (an armature's 0.01 scale for a rig modelled in centimetres, a placement
  // in the room) included. That is the space handcast deforms in: the mesh and the bind frames
  // are taken through `scene` once here, the frames made rigid again (the scale goes into the
  // positions), so a centimetre rig is deformed in metres. `scene` comes from the root joint;
  // joints whose nodes are not in the bind pose (an animation left in the file) are named in a
  // warning and follow the root.
  glm::dmat4 scene(1.0);
  std::size_t scene_root = joint_count;
  for (std::size_t j = 0; j < joint_count && scene_root == joint_count; ++j)
    if (sk.parents[j] < 0) scene_root = j;
  if (skin.inverseBindMatrices >= 0 && scene_root < joint_count) {
    const std::vector<glm::dmat4> worlds = NodeWorlds(model, node_parent);
    auto placed = [&](std::size_t j) {
      return worlds[static_cast<std::size_t>(skin.joints[j])] * glm::dmat4(sk.inverse_bind[j]);
    };
    scene = placed(scene_root);
    if (!AllFinite(scene)) return InvalidArgument(label + ": the node transforms are not finite");
    const double s = std::cbrt(std::fabs(glm::determinant(glm::dmat3(scene))));
    std::size_t disagree = 0;
    std::string first;
    for (std::size_t j = 0; j < joint_count; ++j)
      if (MaxAbsDifference(placed(j), scene) > 1e-4 * std::max(1.0, s)) {
        if (disagree++ == 0) first = sk.names[j];
      }
    if (disagree > 0)
      spdlog::warn(
          "{}: {} joints ('{}' first) are not at their bind pose in the scene's nodes; the bind "
          "pose is taken from inverseBindMatrices, placed like the root joint '{}'",
          label, disagree, first, sk.names[scene_root]);
  }
  // --- Mesh and weights -------------------------------------------------------------------
  std::vector<std::vector<std::pair<int, float>>> influences;
  bool has_weights = true;
  for (std::size_t pi = 0; pi < gmesh.primitives.size(); ++pi) {
    const tinygltf::Primitive& prim = gmesh.primitives[pi];
    const std::string where = label + ": mesh '" + gmesh.name + "' primitive " + std::to_string(pi);
    if (prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != -1)
      return Unsupported(where + ": mode " + std::to_string(prim.mode) +
                         ", only triangles are supported");
    auto attr = [&](const char* key) {
      auto it = prim.attributes.find(key);
      return it == prim.attributes.end() ? -1 : it->second;
    };
    if (attr("POSITION") < 0) return InvalidArgument(where + ": no POSITION attribute");
    std::vector<double> pos, nrm, idx;
    HANDCAST_RETURN_IF_ERROR(ReadAccessor(model, attr("POSITION"), 3, where + ": POSITION", pos));
    if (!AllFinite(pos)) return InvalidArgument(where + ": POSITION has non-finite values");
    const std::size_t base = rig.mesh.positions_m.size();
    const std::size_t count = pos.size() / 3;
    if (base + count > (1u << 31)) return Unsupported(where + ": too many vertices");
    for (std::size_t i = 0; i < count; ++i)
      rig.mesh.positions_m.emplace_back(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]);
    if (attr("NORMAL") >= 0) {
      HANDCAST_RETURN_IF_ERROR(ReadAccessor(model, attr("NORMAL"), 3, where + ": NORMAL", nrm));
      if (nrm.size() != pos.size())
        return InvalidArgument(where + ": NORMAL count differs from POSITION");
    }
    for (std::size_t i = 0; i < count; ++i) {
      glm::vec3 n(0.0f);
      if (!nrm.empty()) n = glm::vec3(nrm[3 * i], nrm[3 * i + 1], nrm[3 * i + 2]);
      rig.mesh.normals.push_back(n);
    }
    if (prim.indices >= 0) {
      HANDCAST_RETURN_IF_ERROR(ReadAccessor(model, prim.indices, 1, where + ": indices", idx));
    } else {
      idx.resize(count);
      for (std::size_t i = 0; i < count; ++i) idx[i] = static_cast<double>(i);
    }
    if (idx.size() % 3 != 0) return InvalidArgument(where + ": index count is not a multiple of 3");
    for (double d : idx) {
      if (!(d >= 0.0) || d >= static_cast<double>(count))
        return InvalidArgument(where + ": index " + std::to_string(static_cast<long long>(d)) +
                               " out of range (" + std::to_string(count) + " vertices)");
      rig.mesh.indices.push_back(static_cast<std::uint32_t>(base + static_cast<std::size_t>(d)));
    }
    // JOINTS_n / WEIGHTS_n sets; more than one set means more than 4 influences.
    influences.resize(base + count);
    if (attr("JOINTS_0") < 0 || attr("WEIGHTS_0") < 0) has_weights = false;
    for (int set = 0; has_weights; ++set) {
      const std::string jk = "JOINTS_" + std::to_string(set), wk = "WEIGHTS_" + std::to_string(set);
      if (attr(jk.c_str()) < 0 || attr(wk.c_str()) < 0) break;
      std::vector<double> js, ws;
      HANDCAST_RETURN_IF_ERROR(ReadAccessor(model, attr(jk.c_str()), 4, where + ": " + jk, js));
      HANDCAST_RETURN_IF_ERROR(ReadAccessor(model, attr(wk.c_str()), 4, where + ": " + wk, ws));
      if (js.size() != pos.size() / 3 * 4 || ws.size() != js.size())
        return InvalidArgument(where + ": " + jk + "/" + wk + " count differs from POSITION");
      for (std::size_t i = 0; i < count; ++i)
        for (int k = 0; k < 4; ++k) {
          const double j = js[4 * i + static_cast<std::size_t>(k)],
                       w = ws[4 * i + static_cast<std::size_t>(k)];
          if (!std::isfinite(w) || w < 0.0)
            return InvalidArgument(where + ": " + wk + " vertex " + std::to_string(i) +
                                   " has a negative or non-finite weight");
          if (w == 0.0) continue;
          if (j < 0 || j >= static_cast<double>(joint_count))
            return InvalidArgument(where + ": " + jk + " vertex " + std::to_string(i) +
                                   " names joint " + std::to_string(static_cast<long long>(j)) +
                                   ", the skin has " + std::to_string(joint_count));
          influences[base + i].emplace_back(static_cast<int>(j), static_cast<float>(w));
        }
    }
  }
  if (rig.mesh.indices.empty())
    return InvalidArgument(label + ": the skinned mesh has no triangles");

  // The mesh and the bind frames into the scene's space, then the skeleton's derived fields.
  HANDCAST_RETURN_IF_ERROR(ApplySceneTransform(scene, label, rig));
  HANDCAST_RETURN_IF_ERROR(sk.Finalize().WithContext(label));

  CompleteVertexNormals(rig.mesh);  // missing or zero normals: from the surface

  if (has_weights) {
    HANDCAST_ASSIGN_OR_RETURN(rig.artist_weights,
                              PackSkinWeights(influences, options.prune_influences, label));
    rig.default_weights = WeightSource::kArtist;
  } else {
    rig.default_weights = WeightSource::kHeat;
  }
  if (!warn.empty()) spdlog::debug("{}: tinygltf: {}", label, warn);
  rig.limits.assign(static_cast<std::size_t>(rig.skeleton.joint_count()), JointLimitsDeg{});
  AssignDerivedJointAxes(rig, label);
  return rig;
}

StatusOr<Rig> LoadGltfRig(const std::string& path, const GltfLoadOptions& options) {
  HANDCAST_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(path, 256ull << 20));
  const std::string base = std::filesystem::path(path).parent_path().string();
  return LoadGltfRigFromMemory(bytes, path, options, base);
}

}  // namespace handcast
