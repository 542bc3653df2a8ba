// Rig description files (configs/rigs/*.json), and the one entry point that turns a rig spec
// into a Rig: a rig JSON path, a .glb/.gltf path (rig/gltf_loader.h), a .dae/.fbx path
// (rig/assimp_loader.h), or "builtin:finger". The loader is chosen by the file's extension.
//
// Rig JSON, version 1: every key documented in configs/rigs/README.md (examples beside it).
// Unknown keys are refused naming the key; a limits key matching no joint lists the rig's.
//   {"format": "handcast-rig", "version": 1, "name": "webxr-right",
//    "asset": "<path relative to this file>" | "builtin:finger",
//    "joint_naming": "auto" | "webxr" | "nodes",            (optional, default auto)
//    "weights": "artist" | "heat",                 (optional; artist if the asset has them)
//    "axes": {"flex": [x,y,z], "abduction": [x,y,z], "twist": [x,y,z]},   (optional; every
//                                     joint; without it each joint's derived, rig/joint_frames.h)
//    "joint_axes": {"<joint name>": {"flex": [...], ...}},    (optional; per-joint overrides)
//    "limits_deg": {"<joint name or *-suffix>":
//                       {"flex": [min,max], "abduction": [...], "twist": [...]}},
//    ...sections for later stages ("heat", "wrinkles", ...), kept as JSON for them to read}
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "core/status.h"
#include "rig/rig.h"

namespace handcast {

struct RigConfig {
  std::string path;  // the rig JSON file ("" for a bare .glb or builtin:finger)
  std::string asset;
  nlohmann::json sections = nlohmann::json::object();  // the whole document, for later stages

  // Resolves a path given in the rig JSON relative to the rig JSON's folder.
  std::string Resolve(const std::string& relative) const;
};

struct LoadedRig {
  Rig rig;
  RigConfig config;
};

// `spec`: a rig JSON, a .glb/.gltf/.dae/.fbx, or "builtin:finger".
StatusOr<LoadedRig> LoadRig(const std::string& spec);
// Parses a rig JSON document; `path` names it in messages and anchors relative asset paths.
StatusOr<LoadedRig> LoadRigFromJson(std::string_view text, const std::string& path);

}  // namespace handcast
