// Rigs as users bring them, made by Blender from the WebXR right hand (tests/blender/make_rigs.py:
// Mixamo names in centimetres under a 0.01 root as COLLADA and FBX, Rigify names as GLB), taken
// in with one command each, `handcast-rig import`, and deformed with handcast-deform: the same
// pose on the imported rig and on configs/rigs/webxr-right.json gives the same surface. COLLADA
// and FBX store corners, so vertices are matched by position in the bind pose (each imported
// vertex to its nearest WebXR vertex, within 10 µm) and the posed positions compared through that
// match (within 1 mm); the hand is in metres (15-25 cm long).
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <glm/geometric.hpp>
#include <glm/vec3.hpp>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "support/assets.h"
#include "support/shell.h"

namespace handcast {
namespace {

using testing::Shell;

const std::string kRigs = HANDCAST_BLENDER_RIGS_DIR;
const std::string kSource = HANDCAST_SOURCE_DIR;

std::vector<glm::vec3> ReadObjPositions(const std::string& path) {
  std::vector<glm::vec3> out;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.size() < 2 || line[0] != 'v' || line[1] != ' ') continue;
    std::istringstream s(line.substr(2));
    glm::vec3 v;
    s >> v.x >> v.y >> v.z;
    out.push_back(v);
  }
  return out;
}

std::string Deform(const std::string& rig, const std::string& pose, const std::string& out) {
  const std::string cmd = std::string(HANDCAST_DEFORM_BIN) + " --rig " + rig + " --out " + out +
                          " --subdiv 0" + (pose.empty() ? "" : " --pose " + pose);
  auto r = Shell(cmd);
  return r.exit_code == 0 ? "" : cmd + ": " + r.output;
}

class ImportedRig : public ::testing::TestWithParam<const char*> {};

TEST_P(ImportedRig, ImportsInOneCommandAndDeformsLikeTheWebXrRig) {
  const std::string asset = kRigs + "/" + GetParam();
  HANDCAST_REQUIRE_ASSET(std::filesystem::exists(asset),
                         asset << " absent: the blender_make_rigs test did not run");
  const std::string rig_json = asset + ".rig.json";
  auto imported = Shell(std::string(HANDCAST_RIG_BIN) + " import " + asset + " -o " + rig_json);
  ASSERT_EQ(imported.exit_code, 0) << imported.output;
  std::printf("%s", imported.output.c_str());
  EXPECT_NE(imported.output.find("units: metres"), std::string::npos) << imported.output;

  auto inspected = Shell(std::string(HANDCAST_RIG_BIN) + " inspect " + rig_json + " --json");
  ASSERT_EQ(inspected.exit_code, 0) << inspected.output;
  const auto doc = nlohmann::json::parse(inspected.output.substr(inspected.output.find('{')));
  const bool centimetres = std::string(GetParam()).find("-cm.") != std::string::npos;
  EXPECT_NEAR(doc["scene_scale"].get<double>(), centimetres ? 0.01 : 1.0, 1e-6);
  int mapped = 0;
  for (const auto& j : doc["joints"]) mapped += !j["role"].get<std::string>().empty();
  EXPECT_GE(mapped, 21) << inspected.output;  // the Mixamo rigs have no finger metacarpals

  const std::string webxr = kSource + "/configs/rigs/webxr-right.json";
  const std::string tmp = asset + "-out";
  std::filesystem::create_directories(tmp);
  ASSERT_EQ(Deform(rig_json, "", tmp + "/bind.obj"), "");
  ASSERT_EQ(Deform(webxr, "", tmp + "/webxr-bind.obj"), "");
  const auto bind = ReadObjPositions(tmp + "/bind.obj");
  const auto webxr_bind = ReadObjPositions(tmp + "/webxr-bind.obj");
  ASSERT_FALSE(bind.empty());
  // Corners joined again (aiProcess_JoinIdenticalVertices): as many vertices as the .glb has.
  EXPECT_EQ(bind.size(), webxr_bind.size());
  // Units: a hand 15-25 cm long, in metres.
  glm::vec3 lo(1e30f), hi(-1e30f);
  for (const auto& v : bind) {
    lo = glm::min(lo, v);
    hi = glm::max(hi, v);
  }
  const float length = std::max({hi.x - lo.x, hi.y - lo.y, hi.z - lo.z});
  EXPECT_GT(length, 0.15f);
  EXPECT_LT(length, 0.25f);

  // Every imported vertex is a WebXR vertex (nearest neighbour in the bind pose), and every
  // WebXR position is covered.
  std::vector<std::size_t> match(bind.size());
  std::vector<char> covered(webxr_bind.size(), 0);
  float worst_bind = 0.0f;
  for (std::size_t i = 0; i < bind.size(); ++i) {
    float best = 1e30f;
    for (std::size_t k = 0; k < webxr_bind.size(); ++k) {
      const float d = glm::distance(bind[i], webxr_bind[k]);
      if (d < best) {
        best = d;
        match[i] = k;
      }
    }
    covered[match[i]] = 1;
    worst_bind = std::max(worst_bind, best);
  }
  EXPECT_LT(worst_bind, 1e-5f);
  std::size_t uncovered = 0;
  for (std::size_t k = 0; k < webxr_bind.size(); ++k)
    if (!covered[k]) {
      // A WebXR vertex no imported vertex matched: there must be one at its position.
      bool at = false;
      for (std::size_t m = 0; m < webxr_bind.size() && !at; ++m)
        at = covered[m] && glm::distance(webxr_bind[k], webxr_bind[m]) < 1e-5f;
      uncovered += !at;
    }
  EXPECT_EQ(uncovered, 0u);
  std::printf("%s: %zu vertices (the WebXR hand: %zu), bind pose within %.2g m\n", GetParam(),
              bind.size(), webxr_bind.size(), static_cast<double>(worst_bind));

  for (const char* pose : {"hand-fist.json", "hand-point.json"}) {
    const std::string p = kSource + "/configs/poses/" + pose;
    ASSERT_EQ(Deform(rig_json, p, tmp + "/posed.obj"), "");
    ASSERT_EQ(Deform(webxr, p, tmp + "/webxr-posed.obj"), "");
    const auto posed = ReadObjPositions(tmp + "/posed.obj");
    const auto webxr_posed = ReadObjPositions(tmp + "/webxr-posed.obj");
    ASSERT_EQ(posed.size(), bind.size());
    ASSERT_EQ(webxr_posed.size(), webxr_bind.size());
    float worst = 0.0f, moved = 0.0f;
    for (std::size_t i = 0; i < posed.size(); ++i) {
      worst = std::max(worst, glm::distance(posed[i], webxr_posed[match[i]]));
      moved = std::max(moved, glm::distance(posed[i], bind[i]));
    }
    std::printf("%s %s: posed within %.3g mm of the WebXR rig's (vertices moved up to %.1f mm)\n",
                GetParam(), pose, 1e3 * static_cast<double>(worst),
                1e3 * static_cast<double>(moved));
    EXPECT_GT(moved, 0.01f) << pose << ": the pose moved nothing";
    EXPECT_LT(worst, 1e-3f) << GetParam() << " " << pose;
  }
  // The asset itself as --rig (all defaults: no limits; the fist is within them anyway).
  const std::string fist = kSource + "/configs/poses/hand-fist.json";
  ASSERT_EQ(Deform(asset, fist, tmp + "/direct.obj"), "");
  ASSERT_EQ(Deform(webxr, fist, tmp + "/webxr-posed.obj"), "");
  const auto direct = ReadObjPositions(tmp + "/direct.obj");
  const auto webxr_fist = ReadObjPositions(tmp + "/webxr-posed.obj");
  ASSERT_EQ(direct.size(), bind.size());
  float worst_direct = 0.0f;
  for (std::size_t i = 0; i < direct.size(); ++i)
    worst_direct = std::max(worst_direct, glm::distance(direct[i], webxr_fist[match[i]]));
  EXPECT_LT(worst_direct, 1e-3f) << GetParam() << " as --rig";
}

// Import time (issue 13's goal: under 2 s for a 20k-vertex rig, heat weights included): the
// hand subdivided twice in Blender (about 28k vertices), `handcast-rig import`, then the first
// load with heat weights computed from scratch (handcast-deform --weights heat --no-cache: load,
// bone heat, one frame). Printed, never asserted: machines are noisy.
TEST(ImportTime, ImportAndFirstLoadWithHeatWeightsArePrinted) {
  const std::string asset = kRigs + "/rigify-subdiv2.glb";
  HANDCAST_REQUIRE_ASSET(std::filesystem::exists(asset),
                         asset << " absent: the blender_make_rigs test did not run");
  const std::string rig_json = asset + ".rig.json";
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  auto imported = Shell(std::string(HANDCAST_RIG_BIN) + " import " + asset + " -o " + rig_json);
  const auto t1 = Clock::now();
  ASSERT_EQ(imported.exit_code, 0) << imported.output;
  const std::string out = asset + "-out-heat.obj";
  auto heat = Shell(std::string(HANDCAST_DEFORM_BIN) + " --rig " + rig_json +
                    " --weights heat --no-cache --out " + out);
  const auto t2 = Clock::now();
  ASSERT_EQ(heat.exit_code, 0) << heat.output;
  const std::size_t vertices = ReadObjPositions(out).size();
  EXPECT_GT(vertices, 20000u);
  const double import_s = std::chrono::duration<double>(t1 - t0).count();
  const double load_s = std::chrono::duration<double>(t2 - t1).count();
  std::printf(
      "import time: %zu-vertex rig: handcast-rig import %.3f s, first load with heat weights "
      "(handcast-deform --weights heat --no-cache) %.3f s, total %.3f s (goal < 2 s)\n",
      vertices, import_s, load_s, import_s + load_s);
}

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

// The largest distance between the points of same-named curves of two curve files, and how many
// curves of `a` have no same-named curve of as many points in `b`.
std::pair<double, int> CurveDifference(const nlohmann::json& a, const nlohmann::json& b) {
  double worst = 0.0;
  int missing = 0;
  for (const auto& ca : a["curves"]) {
    const nlohmann::json* match = nullptr;
    for (const auto& cb : b["curves"])
      if (cb["name"] == ca["name"] && cb["points"].size() == ca["points"].size()) match = &cb;
    if (match == nullptr) {
      ++missing;
      continue;
    }
    for (std::size_t i = 0; i < ca["points"].size(); ++i) {
      const auto& p = ca["points"][i];
      const auto& q = (*match)["points"][i];
      worst = std::max(worst,
                       glm::distance(glm::dvec3(p[0], p[1], p[2]), glm::dvec3(q[0], q[1], q[2])));
    }
  }
  return {worst, missing};
}

// One command with wrinkle curves (scripts/import-rig.sh): the curves of the imported Mixamo
// rig in centimetres are placed from its own frames and land where the same script puts them on
// the WebXR rig (the same hand); the rig JSON names them and deforms with wrinkles on.
TEST(ImportedWrinkles, CurvesPlacedFromTheRigsOwnFramesMatchTheWebXrRigs) {
  const std::string asset = kRigs + "/mixamo-cm.fbx";
  HANDCAST_REQUIRE_ASSET(std::filesystem::exists(asset),
                         asset << " absent: the blender_make_rigs test did not run");
  const std::string glb =
      kSource + "/node_modules/@webxr-input-profiles/assets/dist/profiles/generic-hand/right.glb";
  const std::string env =
      "HANDCAST_BIN=" + std::filesystem::path(HANDCAST_RIG_BIN).parent_path().string() +
      " BLENDER=" + HANDCAST_BLENDER + " " + kSource + "/scripts/import-rig.sh ";
  const std::string mixamo = kRigs + "/mixamo-wrinkles.rig.json";
  const std::string webxr = kRigs + "/webxr-wrinkles.rig.json";
  auto r = Shell(env + asset + " " + mixamo);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = Shell(env + glb + " " + webxr);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto mixamo_doc = ReadJson(mixamo);
  ASSERT_TRUE(mixamo_doc.contains("wrinkles")) << mixamo_doc.dump(1);
  EXPECT_EQ(mixamo_doc["wrinkles"]["curves"], "mixamo-wrinkles.wrinkles.json");
  const auto ours = ReadJson(kRigs + "/mixamo-wrinkles.wrinkles.json");
  const auto theirs = ReadJson(kRigs + "/webxr-wrinkles.wrinkles.json");
  EXPECT_GE(ours["curves"].size(), 20u);
  EXPECT_EQ(ours["curves"].size(), theirs["curves"].size());
  const auto [worst, missing] = CurveDifference(ours, theirs);
  EXPECT_EQ(missing, 0);
  EXPECT_LT(worst, 1e-4);
  const auto shipped = ReadJson(kSource + "/configs/wrinkles/webxr-right.json");
  const auto [from_shipped, not_shipped] = CurveDifference(theirs, shipped);
  std::printf(
      "wrinkle curves: %zu placed on the imported Mixamo rig, within %.2g mm of the same placement "
      "on the WebXR rig; bones joint-to-child instead of local -Z moved the WebXR rig's curves "
      "by up to %.2f mm from configs/wrinkles/webxr-right.json (%d curves differ in points)\n",
      ours["curves"].size(), 1e3 * worst, 1e3 * from_shipped, not_shipped);
  const std::string pose = kSource + "/configs/poses/hand-fist.json";
  r = Shell(std::string(HANDCAST_DEFORM_BIN) + " --rig " + mixamo + " --pose " + pose +
            " --wrinkles on --subdiv 1 --out " + kRigs + "/mixamo-wrinkles-fist.obj");
  EXPECT_EQ(r.exit_code, 0) << r.output;
}

INSTANTIATE_TEST_SUITE_P(BlenderRigs, ImportedRig,
                         ::testing::Values("mixamo-cm.dae", "mixamo-cm.fbx", "rigify.glb"),
                         [](const auto& param_info) {
                           std::string n = param_info.param;
                           for (char& c : n)
                             if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
                           return n;
                         });

}  // namespace
}  // namespace handcast
