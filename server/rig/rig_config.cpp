#include "rig/rig_config.h"

#include <cmath>
#include <filesystem>
#include <glm/geometric.hpp>
#include <initializer_list>
#include <string_view>

#include "core/file_io.h"
#include "core/json.h"
#include "rig/assimp_loader.h"
#include "rig/builtin_finger.h"
#include "rig/gltf_loader.h"
#include "rig/joint_name_list.h"

namespace handcast {
namespace {

bool EndsWith(const std::string& s, std::string_view suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

StatusOr<glm::vec3> ReadUnitVector(const nlohmann::json& j, const std::string& field) {
  if (!j.is_array() || j.size() != 3)
    return InvalidArgument(field + ": expected an array of 3 numbers");
  glm::vec3 v;
  for (int i = 0; i < 3; ++i) {
    if (!j[static_cast<std::size_t>(i)].is_number())
      return InvalidArgument(field + ": expected numbers");
    v[i] = j[static_cast<std::size_t>(i)].get<float>();
  }
  const float len = glm::length(v);
  if (!std::isfinite(len) || len < 1e-6f)
    return InvalidArgument(field + ": expected a non-zero finite vector");
  return v / len;
}

StatusOr<glm::vec2> ReadRange(const nlohmann::json& j, const std::string& field) {
  if (!j.is_array() || j.size() != 2 || !j[0].is_number() || !j[1].is_number())
    return InvalidArgument(field + ": expected [min_deg, max_deg]");
  const glm::vec2 r(j[0].get<float>(), j[1].get<float>());
  if (!std::isfinite(r.x) || !std::isfinite(r.y) || r.x > r.y)
    return InvalidArgument(field + ": expected finite min <= max");
  return r;
}

// A limits key matches a joint by its full name, or as "*-suffix" by the end of its name.
bool KeyMatches(const std::string& key, const std::string& joint) {
  if (key.size() > 1 && key[0] == '*') return EndsWith(joint, key.substr(1));
  return key == joint;
}

// The keys a rig JSON may have (README.md beside the rigs, configs/rigs/README.md), per object;
// "comment" anywhere. Anything else is refused, naming the key: a typo is not dropped silently.
Status CheckKeys(const nlohmann::json& object, const std::string& where,
                 std::initializer_list<std::string_view> known) {
  if (!object.is_object()) return Status::Ok();  // the readers name the type
  for (auto it = object.begin(); it != object.end(); ++it) {
    if (it.key() == "comment") continue;
    bool ok = false;
    for (std::string_view k : known) ok = ok || it.key() == k;
    if (ok) continue;
    std::string list;
    for (std::string_view k : known) list += (list.empty() ? "" : ", ") + std::string(k);
    return InvalidArgument(where + ": unknown key '" + it.key() + "' (expected " + list +
                           " or comment; configs/rigs/README.md)");
  }
  return Status::Ok();
}

Status CheckRigJsonKeys(const nlohmann::json& doc, const std::string& path) {
  HANDCAST_RETURN_IF_ERROR(
      CheckKeys(doc, path,
                {"format", "version", "name", "asset", "joint_naming", "weights", "axes",
                 "joint_axes", "limits_deg", "heat", "subdiv", "wrinkles"}));
  if (doc.contains("axes"))
    HANDCAST_RETURN_IF_ERROR(
        CheckKeys(doc["axes"], path + ": axes", {"flex", "abduction", "twist"}));
  if (doc.contains("joint_axes") && doc["joint_axes"].is_object())
    for (auto it = doc["joint_axes"].begin(); it != doc["joint_axes"].end(); ++it)
      HANDCAST_RETURN_IF_ERROR(
          CheckKeys(it.value(), path + ": joint_axes." + it.key(), {"flex", "abduction", "twist"}));
  if (doc.contains("limits_deg") && doc["limits_deg"].is_object())
    for (auto it = doc["limits_deg"].begin(); it != doc["limits_deg"].end(); ++it)
      HANDCAST_RETURN_IF_ERROR(
          CheckKeys(it.value(), path + ": limits_deg." + it.key(), {"flex", "abduction", "twist"}));
  if (doc.contains("heat"))
    HANDCAST_RETURN_IF_ERROR(
        CheckKeys(doc["heat"], path + ": heat", {"c", "min_weight", "visibility"}));
  if (doc.contains("subdiv"))
    HANDCAST_RETURN_IF_ERROR(CheckKeys(doc["subdiv"], path + ": subdiv", {"level"}));
  if (doc.contains("wrinkles"))
    HANDCAST_RETURN_IF_ERROR(CheckKeys(doc["wrinkles"], path + ": wrinkles",
                                       {"curves", "wires_m", "compression_onset", "r_min_m"}));
  return Status::Ok();
}

Status ApplyLimits(const nlohmann::json& limits, const std::string& where, Rig& rig) {
  if (!limits.is_object()) return InvalidArgument(where + ": limits_deg: expected an object");
  for (auto it = limits.begin(); it != limits.end(); ++it) {
    const std::string field = where + ": limits_deg." + it.key();
    if (!it.value().is_object()) return InvalidArgument(field + ": expected an object");
    bool matched = false;
    for (int j = 0; j < rig.skeleton.joint_count(); ++j) {
      if (!KeyMatches(it.key(), rig.skeleton.names[static_cast<std::size_t>(j)])) continue;
      matched = true;
      static constexpr const char* kAxes[] = {"flex", "abduction", "twist"};
      for (int a = 0; a < 3; ++a) {
        if (!it.value().contains(kAxes[a])) continue;
        HANDCAST_ASSIGN_OR_RETURN(glm::vec2 r,
                                  ReadRange(it.value()[kAxes[a]], field + "." + kAxes[a]));
        rig.limits[static_cast<std::size_t>(j)].min[a] = r.x;
        rig.limits[static_cast<std::size_t>(j)].max[a] = r.y;
      }
    }
    if (!matched)
      return InvalidArgument(
          field + ": matches no joint of the rig (its joints: " + JointNameList(rig.skeleton) +
          "; a key is a joint's name or *-suffix, the end of names)");
  }
  return Status::Ok();
}

// Reads {"flex", "abduction", "twist"} (each optional) into `axes`; `where` names the object.
Status ReadAxes(const nlohmann::json& a, const std::string& where, JointAxes& axes) {
  if (!a.is_object()) return InvalidArgument(where + ": expected an object");
  if (a.contains("flex")) {
    HANDCAST_ASSIGN_OR_RETURN(axes.flex, ReadUnitVector(a["flex"], where + ".flex"));
  }
  if (a.contains("abduction")) {
    HANDCAST_ASSIGN_OR_RETURN(axes.abduction, ReadUnitVector(a["abduction"], where + ".abduction"));
  }
  if (a.contains("twist")) {
    HANDCAST_ASSIGN_OR_RETURN(axes.twist, ReadUnitVector(a["twist"], where + ".twist"));
  }
  return Status::Ok();
}

// "joint_axes": {"<joint name>": {...}}: that joint's own axes, over the derived (or "axes")
// ones; the keys not given keep theirs. A name matching no joint lists the rig's.
Status ApplyJointAxes(const nlohmann::json& joint_axes, const std::string& where, Rig& rig) {
  if (!joint_axes.is_object()) return InvalidArgument(where + ": joint_axes: expected an object");
  for (auto it = joint_axes.begin(); it != joint_axes.end(); ++it) {
    const std::string field = where + ": joint_axes." + it.key();
    int joint = -1;
    for (int j = 0; j < rig.skeleton.joint_count(); ++j)
      if (rig.skeleton.names[static_cast<std::size_t>(j)] == it.key()) joint = j;
    if (joint < 0)
      return InvalidArgument(field + ": no joint of the rig is called so (its joints: " +
                             JointNameList(rig.skeleton) + ")");
    HANDCAST_RETURN_IF_ERROR(
        ReadAxes(it.value(), field, rig.joint_axes[static_cast<std::size_t>(joint)]));
  }
  return Status::Ok();
}

StatusOr<Rig> LoadAsset(const std::string& asset, JointNaming naming) {
  if (asset == "builtin:finger") return MakeBuiltinFinger();
  if (asset.rfind("builtin:", 0) == 0)
    return NotFound(asset + ": unknown builtin rig (the builtin rig is builtin:finger)");
  if (IsAssimpRigPath(asset)) {
    if (naming == JointNaming::kWebXr)
      return Unsupported(asset +
                         ": joint_naming \"webxr\" rebuilds a glTF skin's hierarchy; a COLLADA "
                         "or FBX rig keeps its node hierarchy (\"auto\" or \"nodes\")");
    return LoadAssimpRig(asset);
  }
  GltfLoadOptions opts;
  opts.joint_naming = naming;
  return LoadGltfRig(asset, opts);
}

}  // namespace

std::string RigConfig::Resolve(const std::string& relative) const {
  if (relative.empty() || relative.rfind("builtin:", 0) == 0) return relative;
  std::filesystem::path p(relative);
  if (p.is_absolute() || path.empty()) return relative;
  return (std::filesystem::path(path).parent_path() / p).lexically_normal().string();
}

StatusOr<LoadedRig> LoadRigFromJson(std::string_view text, const std::string& path) {
  HANDCAST_ASSIGN_OR_RETURN(nlohmann::json doc, ParseJson(text, path));
  if (!doc.is_object()) return InvalidArgument(path + ": expected a JSON object");
  if (!doc.contains("format") || doc["format"] != "handcast-rig")
    return InvalidArgument(path + ": format: expected \"handcast-rig\"");
  if (!doc.contains("version") || !doc["version"].is_number_integer() ||
      doc["version"].get<int>() != 1)
    return Unsupported(path + ": version: expected 1");
  if (!doc.contains("asset") || !doc["asset"].is_string())
    return InvalidArgument(
        path + ": asset: expected a string (a .glb/.gltf/.dae/.fbx path or builtin:finger)");
  HANDCAST_RETURN_IF_ERROR(CheckRigJsonKeys(doc, path));

  LoadedRig out;
  out.config.path = path;
  out.config.asset = out.config.Resolve(doc["asset"].get<std::string>());
  JointNaming naming = JointNaming::kAuto;
  if (doc.contains("joint_naming")) {
    const auto& n = doc["joint_naming"];
    if (n == "auto")
      naming = JointNaming::kAuto;
    else if (n == "webxr")
      naming = JointNaming::kWebXr;
    else if (n == "nodes")
      naming = JointNaming::kNodes;
    else
      return InvalidArgument(path + ": joint_naming: expected \"auto\", \"webxr\" or \"nodes\"");
  }
  HANDCAST_ASSIGN_OR_RETURN(out.rig, LoadAsset(out.config.asset, naming));
  if (doc.contains("name")) {
    if (!doc["name"].is_string()) return InvalidArgument(path + ": name: expected a string");
    out.rig.name = doc["name"].get<std::string>();
  }
  if (doc.contains("weights")) {
    const auto& w = doc["weights"];
    if (w == "artist") {
      if (!out.rig.artist_weights)
        return InvalidArgument(path + ": weights: \"artist\", but " + out.config.asset +
                               " has no skin weights");
      out.rig.default_weights = WeightSource::kArtist;
    } else if (w == "heat") {
      out.rig.default_weights = WeightSource::kHeat;
    } else {
      return InvalidArgument(path + ": weights: expected \"artist\" or \"heat\"");
    }
  }
  if (doc.contains("axes")) {
    // The rig-wide triple, for every joint (the WebXR rigs: bit-identical to one triple).
    JointAxes axes = out.rig.axes;
    HANDCAST_RETURN_IF_ERROR(ReadAxes(doc["axes"], path + ": axes", axes));
    out.rig.SetAxesForEveryJoint(axes);
  }
  if (doc.contains("joint_axes"))
    HANDCAST_RETURN_IF_ERROR(ApplyJointAxes(doc["joint_axes"], path, out.rig));
  if (doc.contains("limits_deg"))
    HANDCAST_RETURN_IF_ERROR(ApplyLimits(doc["limits_deg"], path, out.rig));
  out.config.sections = std::move(doc);
  return out;
}

StatusOr<LoadedRig> LoadRig(const std::string& spec) {
  if (EndsWith(spec, ".json")) {
    HANDCAST_ASSIGN_OR_RETURN(std::string text, ReadFileToString(spec, 16u << 20));
    return LoadRigFromJson(text, spec);
  }
  LoadedRig out;
  out.config.asset = spec;
  HANDCAST_ASSIGN_OR_RETURN(out.rig, LoadAsset(spec, JointNaming::kAuto));
  return out;
}

}  // namespace handcast
