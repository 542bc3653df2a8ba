// handcast-deform: the frame pipeline offline, for one pose. Loads a rig, reads a pose file
// (the canonical joint-sample JSON), skins the mesh and writes it in the asset's vertex order.
//
//   handcast-deform --rig RIG --pose POSE.json --out OUT.obj|OUT.ply [--skinning dqs|lbs]
//                   [--weights artist|heat] [--joints-out J.json] [--weights-out W.json]
//
// Bad input exits with status 1 and one line on stderr naming what was wrong.
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <nlohmann/json.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "core/file_io.h"
#include "mesh/mesh_io.h"
#include "pose/forward_kinematics.h"
#include "pose/joint_sample.h"
#include "rig/rig_config.h"
#include "skin/skinning_job.h"
#include "weights/weight_cache.h"

namespace handcast {
namespace {

struct Args {
  std::string rig, pose, out, skinning = "dqs", weights, joints_out, weights_out, cache_dir;
  bool no_cache = false;
};

nlohmann::json Mat4Json(const glm::mat4& m) {
  nlohmann::json a = nlohmann::json::array();
  for (int i = 0; i < 16; ++i) a.push_back(glm::value_ptr(m)[i]);
  return a;
}

BoneHeatOptions HeatOptionsFromConfig(const RigConfig& config, Status& status) {
  BoneHeatOptions o;
  if (!config.sections.contains("heat")) return o;
  const auto& h = config.sections["heat"];
  const std::string where = config.path + ": heat";
  if (!h.is_object()) { status = InvalidArgument(where + ": expected an object"); return o; }
  if (h.contains("c")) {
    if (!h["c"].is_number() || !(h["c"].get<double>() > 0.0)) { status = InvalidArgument(where + ".c: expected a positive number"); return o; }
    o.heat_c = h["c"].get<double>();
  }
  if (h.contains("min_weight")) {
    if (!h["min_weight"].is_number() || !(h["min_weight"].get<double>() >= 0.0) || h["min_weight"].get<double>() >= 0.5) {
      status = InvalidArgument(where + ".min_weight: expected a number in [0, 0.5)"); return o;
    }
    o.min_weight = h["min_weight"].get<float>();
  }
  if (h.contains("visibility")) {
    if (!h["visibility"].is_boolean()) { status = InvalidArgument(where + ".visibility: expected true or false"); return o; }
    o.visibility = h["visibility"].get<bool>();
  }
  return o;
}

Status Run(const Args& args) {
  HANDCAST_ASSIGN_OR_RETURN(LoadedRig loaded, LoadRig(args.rig));
  const Rig& rig = loaded.rig;
  const Skeleton& sk = rig.skeleton;

  const SkinningMethod method = args.skinning == "lbs" ? SkinningMethod::kLinear : SkinningMethod::kDualQuaternion;
  if (method == SkinningMethod::kDualQuaternion && sk.has_scale)
    return Unsupported(args.rig + ": the skeleton's bind pose has scaled joints; dual quaternion skinning cannot represent scale (use --skinning lbs)");

  JointSample sample = JointSample::Bind(sk.joint_count());
  if (!args.pose.empty()) {
    HANDCAST_ASSIGN_OR_RETURN(std::string text, ReadFileToString(args.pose, 16u << 20));
    SampleParseReport report;
    auto parsed = ParseJointSample(text, rig, {}, &report);
    if (!parsed.ok()) return parsed.status().WithContext(args.pose);
    sample = std::move(parsed).value();
    if (report.clamped > 0) spdlog::warn("{}: {} angles clamped to the rig's limits", args.pose, report.clamped);
  }

  if (args.out.size() < 4 || (args.out.substr(args.out.size() - 4) != ".obj" && args.out.substr(args.out.size() - 4) != ".ply"))
    return InvalidArgument(args.out + ": output must end in .obj or .ply");

  WeightSource source = rig.default_weights;
  if (args.weights == "artist") source = WeightSource::kArtist;
  if (args.weights == "heat") source = WeightSource::kHeat;
  SkinWeights weights;
  if (source == WeightSource::kArtist) {
    if (!rig.artist_weights) return InvalidArgument(args.rig + ": --weights artist, but the rig has no artist weights (use --weights heat)");
    weights = *rig.artist_weights;
  } else {
    Status st;
    const BoneHeatOptions heat = HeatOptionsFromConfig(loaded.config, st);
    HANDCAST_RETURN_IF_ERROR(st);
    const std::string cache = args.no_cache ? "" : (args.cache_dir.empty() ? DefaultWeightCacheDir() : args.cache_dir);
    // A live percentage on a terminal; one line per finished stage otherwise (logs, CI).
    const bool tty = isatty(fileno(stderr)) != 0;
    double last = -1.0;
    auto progress = [&last, tty](std::string_view stage, double f) {
      if (!tty && f < 1.0) return;
      if (tty && f - last < 0.02 && f < 1.0) return;
      last = f >= 1.0 ? -1.0 : f;
      std::fprintf(stderr, "%sheat weights: %-10.*s %3d%%%s", tty ? "\r" : "", static_cast<int>(stage.size()),
                   stage.data(), static_cast<int>(f * 100.0), f >= 1.0 ? "\n" : "");
    };
    bool from_cache = false;
    HANDCAST_ASSIGN_OR_RETURN(weights, LoadOrComputeBoneHeatWeights(rig.mesh, sk, heat, cache, progress, &from_cache));
    spdlog::info("heat weights {}", from_cache ? "loaded from cache" : "computed");
  }
  HANDCAST_RETURN_IF_ERROR(ValidateSkinWeights(weights, rig.mesh.vertex_count(), sk.joint_count()).WithContext(args.rig));

  std::vector<glm::mat4> posed(static_cast<std::size_t>(sk.joint_count())), skin(posed.size());
  PoseJob pose{&sk, &rig.axes, &sample, posed, skin};
  HANDCAST_RETURN_IF_ERROR(pose.Validate());
  pose.Run();

  const std::size_t n = rig.mesh.vertex_count();
  std::vector<glm::vec3> out_p(n), out_n(n);
  std::vector<float> scratch(SkinningJob::ScratchFloats(skin.size()));
  SkinningJob job;
  job.method = method;
  job.skin_transforms = skin;
  job.joint_scratch = scratch;
  job.joints = weights.joints;
  job.weights = weights.weights;
  job.in_positions = rig.mesh.positions_m;
  job.in_normals = rig.mesh.normals;
  job.out_positions = out_p;
  job.out_normals = out_n;
  HANDCAST_RETURN_IF_ERROR(job.ValidateWeights());
  job.Run();
  HANDCAST_RETURN_IF_ERROR(WriteMesh(args.out, out_p, out_n, rig.mesh.indices));

  if (!args.joints_out.empty()) {
    nlohmann::json joints = nlohmann::json::array();
    for (int j = 0; j < sk.joint_count(); ++j) {
      const auto ju = static_cast<std::size_t>(j);
      joints.push_back({{"name", sk.names[ju]}, {"parent", sk.parents[ju]}, {"bind_world", Mat4Json(sk.bind_world[ju])},
                        {"posed_world", Mat4Json(posed[ju])}, {"skin", Mat4Json(skin[ju])}});
    }
    HANDCAST_RETURN_IF_ERROR(WriteFileAtomically(args.joints_out, nlohmann::json{{"joints", joints}}.dump(1)));
  }
  if (!args.weights_out.empty()) {
    nlohmann::json names = sk.names;
    nlohmann::json infl = nlohmann::json::array();
    for (std::size_t v = 0; v < n; ++v) {
      nlohmann::json vi = nlohmann::json::array();
      for (int k = 0; k < kMaxInfluences; ++k) {
        const float w = weights.weights[v * kMaxInfluences + static_cast<std::size_t>(k)];
        if (w > 0.0f) vi.push_back({weights.joints[v * kMaxInfluences + static_cast<std::size_t>(k)], w});
      }
      infl.push_back(std::move(vi));
    }
    HANDCAST_RETURN_IF_ERROR(WriteFileAtomically(args.weights_out, nlohmann::json{{"joints", names}, {"influences", infl}}.dump()));
  }
  spdlog::info("wrote {} ({} vertices, {} triangles, {} skinning, {} weights)", args.out, n, rig.mesh.triangle_count(),
               method == SkinningMethod::kLinear ? "lbs" : "dqs", source == WeightSource::kArtist ? "artist" : "heat");
  return Status::Ok();
}

}  // namespace
}  // namespace handcast

int main(int argc, char** argv) {
  handcast::Args args;
  CLI::App app{"handcast-deform: pose a rig from joint angles and write the skinned mesh"};
  app.add_option("--rig", args.rig, "rig JSON (configs/rigs/*.json), a .glb/.gltf, or builtin:finger")->required();
  app.add_option("--pose", args.pose, "pose JSON: {\"t\":s, \"angles\":{joint:[flex,abd,twist] deg}, \"root\":{...}} (default: bind pose)");
  app.add_option("--out", args.out, "output mesh, .obj or .ply (asset vertex order, with normals)")->required();
  app.add_option("--skinning", args.skinning, "dqs (dual quaternion, default) or lbs (linear blend)")
      ->check(CLI::IsMember({"dqs", "lbs"}));
  app.add_option("--weights", args.weights, "artist (from the asset) or heat (bone heat); default from the rig")
      ->check(CLI::IsMember({"artist", "heat"}));
  app.add_option("--joints-out", args.joints_out, "write joints JSON (bind_world, posed_world, skin; 4x4 column-major)");
  app.add_option("--weights-out", args.weights_out, "write weights JSON ({joints, influences})");
  app.add_option("--cache-dir", args.cache_dir, "heat-weight cache folder (default $HANDCAST_CACHE_DIR or ~/.cache/handcast)");
  app.add_flag("--no-cache", args.no_cache, "compute heat weights without reading or writing the cache");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  spdlog::set_default_logger(spdlog::stderr_color_mt("handcast"));
  spdlog::set_pattern("%^%l%$: %v");
  const handcast::Status st = handcast::Run(args);
  if (!st.ok()) {
    std::fprintf(stderr, "handcast-deform: %s\n", st.ToString().c_str());
    return 1;
  }
  return 0;
}
