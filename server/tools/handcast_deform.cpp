// handcast-deform: the geometry pipeline offline, for one pose. Loads a rig, reads a pose file
// (the canonical joint-sample JSON), and writes the deformed mesh:
//
//   handcast-deform --rig RIG --pose POSE.json --out OUT.obj|OUT.ply [--skinning dqs|lbs]
//                   [--weights artist|heat] [--joints-out J.json] [--weights-out W.json]
//                   [--subdiv N] [--wrinkles on|off] [--stretch-out S.json]
//                   [--rmin M] [--wires-m M] [--wrinkle-curves C.json]
//
// At --subdiv 0 the output keeps the asset's vertices in order and count; at N ≥ 1 it is the
// refined welded surface. Bad input exits with status 1 and one line on stderr naming what was
// wrong.
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <glm/gtc/type_ptr.hpp>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/file_io.h"
#include "deform/deform_plan.h"
#include "deform/rig_setup.h"
#include "mesh/mesh_io.h"
#include "pose/joint_sample.h"
#include "rig/rig_config.h"
#include "weights/weight_cache.h"

namespace handcast {
namespace {

struct Args {
  std::string rig, pose, out, skinning = "dqs", weights, joints_out, weights_out, cache_dir;
  std::string wrinkles = "off", stretch_out, wrinkle_curves;
  int subdiv = 0;
  double rmin = -1.0, wires_m = -1.0;
  bool no_cache = false;
};

nlohmann::json Mat4Json(const glm::mat4& m) {
  nlohmann::json a = nlohmann::json::array();
  for (int i = 0; i < 16; ++i) a.push_back(glm::value_ptr(m)[i]);
  return a;
}

nlohmann::json Vec3Json(const glm::vec3& v) { return nlohmann::json::array({v.x, v.y, v.z}); }

bool HasMeshExtension(const std::string& path) {
  if (path.size() < 4) return false;
  const std::string ext = path.substr(path.size() - 4);
  return ext == ".obj" || ext == ".ply";
}

// A live percentage on a terminal; one line per finished stage otherwise (logs, CI).
ProgressFn TerminalProgress() {
  const bool tty = isatty(fileno(stderr)) != 0;
  auto last = std::make_shared<double>(-1.0);
  return [last, tty](std::string_view stage, double f) {
    if (!tty && f < 1.0) return;
    if (tty && f - *last < 0.02 && f < 1.0) return;
    *last = f >= 1.0 ? -1.0 : f;
    std::fprintf(stderr, "%sheat weights: %-10.*s %3d%%%s", tty ? "\r" : "",
                 static_cast<int>(stage.size()), stage.data(), static_cast<int>(f * 100.0),
                 f >= 1.0 ? "\n" : "");
  };
}

Status Run(const Args& args) {
  // Everything a user can get wrong is checked before the slow parts.
  if (!HasMeshExtension(args.out))
    return InvalidArgument(args.out + ": output must end in .obj or .ply");
  HANDCAST_ASSIGN_OR_RETURN(LoadedRig loaded, LoadRig(args.rig));
  const Rig& rig = loaded.rig;
  const Skeleton& sk = rig.skeleton;
  HANDCAST_ASSIGN_OR_RETURN(RigStageConfig stages, ReadRigStageConfig(loaded.config));
  if (!args.wrinkle_curves.empty()) {
    HANDCAST_ASSIGN_OR_RETURN(WrinkleCurveSet curves, LoadWrinkleCurves(args.wrinkle_curves));
    stages.curves = std::move(curves);
  }
  const bool wrinkles = args.wrinkles == "on";
  if (wrinkles && !stages.curves)
    return InvalidArgument(
        args.rig +
        ": --wrinkles on, but the rig names no wrinkle curves (give --wrinkle-curves FILE)");

  JointSample sample = JointSample::Bind(sk.joint_count());
  if (!args.pose.empty()) {
    HANDCAST_ASSIGN_OR_RETURN(std::string text, ReadFileToString(args.pose, 16u << 20));
    SampleParseReport report;
    auto parsed = ParseJointSample(text, rig, {}, &report);
    if (!parsed.ok()) return parsed.status().WithContext(args.pose);
    sample = std::move(parsed).value();
    if (report.clamped > 0)
      spdlog::warn("{}: {} angles clamped to the rig's limits", args.pose, report.clamped);
  }

  WeightSource source = rig.default_weights;
  if (args.weights == "artist") source = WeightSource::kArtist;
  if (args.weights == "heat") source = WeightSource::kHeat;
  const std::string cache =
      args.no_cache ? "" : (args.cache_dir.empty() ? DefaultWeightCacheDir() : args.cache_dir);
  bool from_cache = false;
  HANDCAST_ASSIGN_OR_RETURN(
      SkinWeights weights,
      ResolveSkinWeights(rig, source, stages.heat, cache, TerminalProgress(), &from_cache));
  if (source == WeightSource::kHeat)
    spdlog::info("heat weights {}", from_cache ? "loaded from cache" : "computed");

  DeformOptions options;
  options.skinning =
      args.skinning == "lbs" ? SkinningMethod::kLinear : SkinningMethod::kDualQuaternion;
  options.subdiv_level = args.subdiv;
  options.wrinkles = wrinkles;
  options.stretch_map = !args.stretch_out.empty() ||
                        (args.out.size() > 4 && args.out.substr(args.out.size() - 4) == ".ply");
  options.wrinkle = stages.wrinkle;
  if (args.wires_m >= 0.0) options.wrinkle.wires_exponent = static_cast<float>(args.wires_m);
  options.r_min_override_m =
      args.rmin >= 0.0 ? static_cast<float>(args.rmin) : stages.r_min_override_m;
  auto plan = DeformPlan::Create(rig, weights, stages.curves ? &*stages.curves : nullptr, options);
  if (!plan.ok()) return plan.status().WithContext(args.rig);
  DeformFrame frame = DeformFrame::For(**plan);
  HANDCAST_RETURN_IF_ERROR(RunDeform(**plan, sample, frame));

  HANDCAST_RETURN_IF_ERROR(WriteMesh(args.out, frame.out_positions_m, frame.out_normals,
                                     (*plan)->output_indices(), frame.out_compression));
  if (!args.stretch_out.empty()) {
    nlohmann::json c = frame.out_compression;
    HANDCAST_RETURN_IF_ERROR(
        WriteFileAtomically(args.stretch_out, nlohmann::json{{"compression", c}}.dump()));
  }
  if (!args.joints_out.empty()) {
    nlohmann::json joints = nlohmann::json::array();
    for (int j = 0; j < sk.joint_count(); ++j) {
      const auto ju = static_cast<std::size_t>(j);
      joints.push_back({{"name", sk.names[ju]},
                        {"role", ju < sk.roles.size() ? sk.roles[ju] : std::string()},
                        {"parent", sk.parents[ju]},
                        {"bind_world", Mat4Json(sk.bind_world[ju])},
                        {"posed_world", Mat4Json(frame.posed_world[ju])},
                        {"skin", Mat4Json(frame.skin_transforms[ju])},
                        {"axes",
                         {{"flex", Vec3Json(rig.joint_axes[ju].flex)},
                          {"abduction", Vec3Json(rig.joint_axes[ju].abduction)},
                          {"twist", Vec3Json(rig.joint_axes[ju].twist)}}}});
    }
    HANDCAST_RETURN_IF_ERROR(WriteFileAtomically(
        args.joints_out, nlohmann::json{{"joints", joints},
                                        {"axes",
                                         {{"flex", Vec3Json(rig.axes.flex)},
                                          {"abduction", Vec3Json(rig.axes.abduction)},
                                          {"twist", Vec3Json(rig.axes.twist)}}}}
                             .dump(1)));
  }
  if (!args.weights_out.empty()) {
    nlohmann::json infl = nlohmann::json::array();
    for (std::size_t v = 0; v < rig.mesh.vertex_count(); ++v) {
      nlohmann::json vi = nlohmann::json::array();
      for (std::size_t k = 0; k < kMaxInfluences; ++k) {
        const float w = weights.weights[v * kMaxInfluences + k];
        if (w > 0.0f) vi.push_back({weights.joints[v * kMaxInfluences + k], w});
      }
      infl.push_back(std::move(vi));
    }
    HANDCAST_RETURN_IF_ERROR(WriteFileAtomically(
        args.weights_out, nlohmann::json{{"joints", sk.names}, {"influences", infl}}.dump()));
  }
  const DeformTimings& t = frame.timings;
  spdlog::info(
      "wrote {} ({} vertices, {} triangles; {} skinning, {} weights, subdiv {}, wrinkles {}; "
      "{:.0f} us per frame)",
      args.out, frame.out_positions_m.size(), (*plan)->output_indices().size() / 3,
      options.skinning == SkinningMethod::kLinear ? "lbs" : "dqs",
      source == WeightSource::kArtist ? "artist" : "heat", args.subdiv, wrinkles ? "on" : "off",
      t.total_us());
  if (wrinkles) {
    float hmax = 0.0f;
    for (float h : frame.wrinkle.curve_height_m) hmax = std::max(hmax, h);
    spdlog::info("wrinkles: {} curves, highest fold {:.3f} mm", frame.wrinkle.curve_height_m.size(),
                 hmax * 1000.0f);
  }
  return Status::Ok();
}

}  // namespace
}  // namespace handcast

int main(int argc, char** argv) {
  handcast::Args args;
  CLI::App app{
      "handcast-deform: pose a rig from joint angles, skin, refine and wrinkle it, write the mesh"};
  app.add_option("--rig", args.rig,
                 "rig JSON (configs/rigs/*.json), a .glb/.gltf/.dae/.fbx, or builtin:finger")
      ->required();
  app.add_option("--pose", args.pose,
                 "pose JSON: {\"t\":s, \"angles\":{joint:[flex,abd,twist] deg}, \"root\":{...}} "
                 "(default: bind pose)");
  app.add_option("--out", args.out,
                 "output mesh, .obj or .ply (PLY carries the per-vertex 'compression' too)")
      ->required();
  app.add_option("--skinning", args.skinning,
                 "dqs (dual quaternion, default) or lbs (linear blend)")
      ->check(CLI::IsMember({"dqs", "lbs"}));
  app.add_option("--weights", args.weights,
                 "artist (from the asset) or heat (bone heat); default from the rig")
      ->check(CLI::IsMember({"artist", "heat"}));
  app.add_option(
      "--joints-out", args.joints_out,
      "write joints JSON (bind_world, posed_world, skin; 4x4 column-major; each joint's axes)");
  app.add_option("--weights-out", args.weights_out, "write weights JSON ({joints, influences})");
  app.add_option("--subdiv", args.subdiv,
                 "Loop subdivision level 0-4 (default 0: the asset's own vertices)")
      ->check(CLI::Range(0, 4));
  app.add_option("--wrinkles", args.wrinkles,
                 "on or off (default off); needs the rig's wrinkle curves")
      ->check(CLI::IsMember({"on", "off"}));
  app.add_option("--stretch-out", args.stretch_out,
                 "write {\"compression\":[...]} per output vertex (max(0, 1 - lambda1))");
  app.add_option("--rmin", args.rmin,
                 "R_min in metres for every wrinkle curve (the fold radius floor)")
      ->check(CLI::Range(0.0, 0.05));
  app.add_option("--wires-m", args.wires_m,
                 "Wires exponent m for overlapping wrinkles (default from the rig, 2)")
      ->check(CLI::Range(0.0, 64.0));
  app.add_option("--wrinkle-curves", args.wrinkle_curves,
                 "wrinkle curve file, instead of the rig's");
  app.add_option("--cache-dir", args.cache_dir,
                 "heat-weight cache folder (default $HANDCAST_CACHE_DIR or ~/.cache/handcast)");
  app.add_flag("--no-cache", args.no_cache,
               "compute heat weights without reading or writing the cache");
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
