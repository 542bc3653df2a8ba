// handcast-rig: what handcast makes of a hand rig, before it is streamed.
//
//   handcast-rig inspect RIG [--json]
//   handcast-rig import ASSET [-o RIG.json] [--wrinkle-curves CURVES.json]
//
// RIG: a rig JSON (configs/rigs/), a .glb/.gltf/.dae/.fbx, or builtin:finger. Prints the rig's
// units (the scale taken from the glTF scene above the skeleton), its size, and per joint its own
// name, its parent, the WebXR joint it plays (its role: what samples, logs, Leap recordings and
// joint poses move) and how that was found (rig/joint_roles.h), the bone to its child in the
// joint's own frame (the axis the bone runs along, and its length) and the joint's own axes
// (Rig::joint_axes, rig/joint_frames.h: flex, abduction, twist); then the problems found: roles
// no joint plays, ambiguous names, both hands in one rig. --json prints the same as one JSON
// document. Exit status 0 when the rig loads (problems or not), 1 with one line on stderr when
// it does not.
//
// import: ASSET is a .glb/.gltf/.dae/.fbx; writes a rig JSON (default ASSET's folder,
// <stem>.rig.json) that the server, handcast-deform and inspect load as it is (rig/rig_import.h:
// the asset path relative to the JSON, axes from the rig's own bone frames, the WebXR rigs' limits
// by role, artist or heat weights), loads it back to check, and prints what it found: units, hand
// length, joints mapped, axes, problems. --wrinkle-curves names the rig's curve file (placed in
// Blender from the rig's own frames by scripts/import-rig.sh, which runs import twice). Exit
// status 0 when written and loadable, 1 with one line on stderr when not (nothing is left
// written then).
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>
#include <string>

#include "core/file_io.h"
#include "rig/assimp_loader.h"
#include "rig/joint_roles.h"
#include "rig/rig_config.h"
#include "rig/rig_import.h"

namespace handcast {
namespace {

// The bone from joint j to its first child, in j's bind frame (zero for a leaf).
glm::vec3 BoneLocal(const Skeleton& sk, int j) {
  for (int c = 0; c < sk.joint_count(); ++c)
    if (sk.parents[static_cast<std::size_t>(c)] == j)
      return glm::vec3(sk.inverse_bind[static_cast<std::size_t>(j)] *
                       sk.bind_world[static_cast<std::size_t>(c)][3]);
  return glm::vec3(0.0f);
}

std::string AxisName(const glm::vec3& d) {
  if (glm::length(d) <= 0.0f) return "-";
  const glm::vec3 u = glm::normalize(d);
  int axis = 0;
  for (int k = 1; k < 3; ++k)
    if (std::fabs(u[k]) > std::fabs(u[axis])) axis = k;
  std::string s = std::string(u[axis] < 0.0f ? "-" : "+") + "XYZ"[axis];
  if (std::fabs(u[axis]) < 0.98f)
    s += " (off by " +
         std::to_string(
             static_cast<int>(std::lround(std::acos(std::fabs(u[axis])) * 180.0 / M_PI))) +
         " deg)";
  return s;
}

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string Vec(const glm::vec3& v) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "[%.3g, %.3g, %.3g]", static_cast<double>(v.x) + 0.0,
                static_cast<double>(v.y) + 0.0, static_cast<double>(v.z) + 0.0);
  return buf;
}

// One axis: "+X" etc. when it is one of the frame's, else its components.
std::string AxisText(const glm::vec3& v) {
  for (int k = 0; k < 3; ++k)
    if (std::fabs(v[k]) == 1.0f && v[(k + 1) % 3] == 0.0f && v[(k + 2) % 3] == 0.0f)
      return std::string(v[k] < 0.0f ? "-" : "+") + "XYZ"[k];
  return Vec(v);
}

std::string AxesText(const JointAxes& a) {
  return AxisText(a.flex) + " " + AxisText(a.abduction) + " " + AxisText(a.twist);
}

nlohmann::json AxesJson(const JointAxes& a) {
  auto v = [](const glm::vec3& x) { return nlohmann::json::array({x.x, x.y, x.z}); };
  return {{"flex", v(a.flex)}, {"abduction", v(a.abduction)}, {"twist", v(a.twist)}};
}

int Fail(const std::string& message) {
  std::fprintf(stderr, "handcast-rig: %s\n", message.c_str());
  return 1;
}

int Inspect(const std::string& spec, bool json) {
  auto loaded = LoadRig(spec);
  if (!loaded.ok()) {
    return Fail(loaded.status().ToString());
  }
  const Rig& rig = loaded->rig;
  const Skeleton& sk = rig.skeleton;
  const JointRoles roles = FindJointRoles(sk);
  nlohmann::json joints = nlohmann::json::array();
  for (int j = 0; j < sk.joint_count(); ++j) {
    const auto ju = static_cast<std::size_t>(j);
    const glm::vec3 bone = BoneLocal(sk, j);
    const int p = sk.parents[ju];
    joints.push_back({{"name", sk.names[ju]},
                      {"parent", p < 0 ? "" : sk.names[static_cast<std::size_t>(p)]},
                      {"role", ju < sk.roles.size() ? sk.roles[ju] : ""},
                      {"how", roles.how[ju]},
                      {"bone_axis", AxisName(bone)},
                      {"bone_mm", 1e3 * glm::length(bone)},
                      {"axes", AxesJson(rig.joint_axes[ju])},
                      {"axes_text", AxesText(rig.joint_axes[ju])}});
  }
  glm::vec3 lo(1e30f), hi(-1e30f);
  for (const auto& v : rig.mesh.positions_m) {
    lo = glm::min(lo, v);
    hi = glm::max(hi, v);
  }
  const nlohmann::json doc = {{"rig", rig.name},
                              {"source", rig.source},
                              {"scene_scale", rig.scene_scale},
                              {"size_m", {hi.x - lo.x, hi.y - lo.y, hi.z - lo.z}},
                              {"vertices", rig.mesh.vertex_count()},
                              {"triangles", rig.mesh.indices.size() / 3},
                              {"weights", rig.artist_weights ? "artist" : "heat"},
                              {"side", HandSideName(roles.side)},
                              {"joints", joints},
                              {"problems", roles.problems}};
  if (json) {
    std::printf("%s\n", doc.dump(1).c_str());
    return 0;
  }
  std::printf("rig %s (%s)\n", rig.name.c_str(), rig.source.c_str());
  std::printf(
      "units: metres%s; size %.1f x %.1f x %.1f cm\n",
      rig.scene_scale != 1.0
          ? (", scale " + std::to_string(rig.scene_scale) + " from the scene applied").c_str()
          : "",
      100.0 * (hi.x - lo.x), 100.0 * (hi.y - lo.y), 100.0 * (hi.z - lo.z));
  std::printf("mesh: %zu vertices, %zu triangles; weights: %s; side (from names): %s\n",
              rig.mesh.vertex_count(), rig.mesh.indices.size() / 3,
              rig.artist_weights ? "artist" : "heat (computed)", HandSideName(roles.side));
  std::printf("\n%-4s %-36s %-36s %-36s %-12s %8s  %-24s %s\n", "#", "joint", "parent", "role",
              "bone axis", "bone mm", "axes: flex abd twist", "found by");
  for (std::size_t j = 0; j < joints.size(); ++j) {
    const auto& r = joints[j];
    std::printf("%-4zu %-36s %-36s %-36s %-12s %8.1f  %-24s %s\n", j,
                r["name"].get<std::string>().c_str(), r["parent"].get<std::string>().c_str(),
                r["role"].get<std::string>().empty() ? "-" : r["role"].get<std::string>().c_str(),
                r["bone_axis"].get<std::string>().c_str(), r["bone_mm"].get<double>(),
                r["axes_text"].get<std::string>().c_str(), r["how"].get<std::string>().c_str());
  }
  std::printf("\n%zu problem%s\n", roles.problems.size(), roles.problems.size() == 1 ? "" : "s");
  for (const auto& p : roles.problems) std::printf("  - %s\n", p.c_str());
  return 0;
}

int Import(const std::string& asset, std::string out, const std::string& curves) {
  namespace fs = std::filesystem;
  const std::string ext = Lower(fs::path(asset).extension().string());
  if (ext != ".glb" && ext != ".gltf" && !IsAssimpRigPath(asset))
    return Fail(asset + ": import takes a skinned asset: .glb, .gltf, .dae or .fbx");
  if (out.empty())
    out = (fs::path(asset).parent_path() / fs::path(asset).stem()).string() + ".rig.json";
  if (Lower(fs::path(out).extension().string()) != ".json")
    return Fail(out + ": the rig JSON must end in .json");
  auto loaded = LoadRig(asset);
  if (!loaded.ok()) return Fail(loaded.status().ToString());
  const Rig& rig = loaded->rig;
  std::error_code ec;
  const fs::path out_dir = fs::weakly_canonical(fs::absolute(fs::path(out)).parent_path(), ec);
  const fs::path asset_abs = fs::weakly_canonical(fs::absolute(fs::path(asset)), ec);
  if (ec) return Fail(asset + ": " + ec.message());
  auto relative = [&](const fs::path& p) {
    const fs::path abs = fs::weakly_canonical(fs::absolute(p), ec);
    const std::string r = abs.lexically_relative(out_dir).generic_string();
    return r.empty() ? abs.generic_string() : r;
  };
  auto made = MakeRigImport(rig, relative(asset_abs), asset);
  if (!made.ok()) return Fail(asset + ": " + made.status().ToString());
  if (!curves.empty()) {
    if (!fs::is_regular_file(curves, ec)) return Fail(curves + ": --wrinkle-curves: no such file");
    // The WebXR rigs' wrinkle settings (configs/rigs/webxr-right.json).
    made->doc["wrinkles"] = {
        {"curves", relative(curves)}, {"wires_m", 2.0}, {"compression_onset", 0.03}};
  }
  if (auto st = WriteFileAtomically(out, made->doc.dump(2) + "\n"); !st.ok())
    return Fail(st.ToString());
  // What was written must load as it is (its messages were just printed for the asset).
  const auto level = spdlog::get_level();
  spdlog::set_level(spdlog::level::warn);
  auto back = LoadRig(out);
  spdlog::set_level(level);
  if (!back.ok()) {
    fs::remove(out, ec);
    return Fail(out + ": the written rig JSON does not load: " + back.status().ToString());
  }
  const Skeleton& sk = rig.skeleton;
  std::printf("imported %s -> %s\n", asset.c_str(), out.c_str());
  std::printf("units: metres%s; hand length %.1f cm\n",
              rig.scene_scale != 1.0
                  ? (", scale " + std::to_string(rig.scene_scale) + " from the scene applied" +
                     (std::fabs(rig.scene_scale - 0.01) < 1e-6 ? " (centimetres)" : ""))
                        .c_str()
                  : "",
              100.0 * made->hand_length_m);
  std::printf("mesh: %zu vertices, %zu triangles; weights: %s\n", rig.mesh.vertex_count(),
              rig.mesh.indices.size() / 3, rig.artist_weights ? "artist" : "heat (computed)");
  std::string unmapped;
  for (int j = 0; j < sk.joint_count(); ++j)
    if (sk.roles[static_cast<std::size_t>(j)].empty())
      unmapped += (unmapped.empty() ? "" : ", ") + sk.names[static_cast<std::size_t>(j)];
  std::printf("joints: %d of %d play WebXR joints (%s hand)%s%s\n", made->joints_mapped,
              sk.joint_count(), HandSideName(made->side),
              unmapped.empty() ? "" : "; no role: ", unmapped.c_str());
  const DerivedAxes& a = made->axes;
  if (a.one_triple)
    std::printf(
        "axes: flex %s, abduction %s, twist %s (%s; from %d finger joints, bones within %.1f "
        "deg of the twist axis)\n",
        Vec(a.axes.flex).c_str(), Vec(a.axes.abduction).c_str(), Vec(a.axes.twist).c_str(),
        a.snapped ? "on the joint frames' axes" : "not axis-aligned", a.joints_used,
        a.max_bone_off_deg);
  else
    std::printf(
        "axes: per joint, derived at load (no \"axes\" written: bones off one triple: %s)\n",
        a.bones_off.c_str());
  std::printf("%zu problem%s\n", made->problems.size(), made->problems.size() == 1 ? "" : "s");
  for (const auto& p : made->problems) std::printf("  - %s\n", p.c_str());
  return 0;
}

}  // namespace
}  // namespace handcast

int main(int argc, char** argv) {
  CLI::App app{"handcast-rig: what handcast makes of a hand rig"};
  app.require_subcommand(1);
  std::string spec;
  bool json = false;
  CLI::App* inspect = app.add_subcommand(
      "inspect", "print the rig's units, joints, their WebXR roles and the problems found");
  inspect->add_option("rig", spec, "a rig JSON, a .glb/.gltf/.dae/.fbx, or builtin:finger")
      ->required();
  inspect->add_flag("--json", json, "one JSON document instead of the table");
  std::string asset, out, curves;
  CLI::App* import = app.add_subcommand(
      "import", "write a rig JSON for a skinned .glb/.gltf/.dae/.fbx that loads as it is");
  import->add_option("asset", asset, "the skinned asset: .glb, .gltf, .dae or .fbx")->required();
  import->add_option("-o,--out", out,
                     "the rig JSON to write (default: beside the asset, "
                     "<stem>.rig.json)");
  import->add_option("--wrinkle-curves", curves,
                     "a wrinkle-curve file for the rig (scripts/import-rig.sh places them)");
  CLI11_PARSE(app, argc, argv);
  if (inspect->parsed()) return handcast::Inspect(spec, json);
  if (import->parsed()) return handcast::Import(asset, out, curves);
  return 1;
}
