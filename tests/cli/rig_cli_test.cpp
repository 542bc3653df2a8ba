// handcast-rig, run as a user runs it: a rig the project has never seen (the WebXR hand as a
// centimetre, Mixamo-named rig under a scaled root) is reported in metres with its joints'
// WebXR roles; a missing file is one line and exit status 1.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "support/assets.h"
#include "support/gltf_rewrite.h"
#include "support/shell.h"

namespace handcast {
namespace {

using testing::Shell;

std::string Temp(const std::string& name) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("handcast-rig-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

TEST(RigCli, InspectReportsUnitsRolesAndBoneAxes) {
  tinygltf::Model model;
  HANDCAST_REQUIRE_ASSET(test::LoadGltfModel(test::kWebXrRightGlb, &model),
                         test::kWebXrRightGlb << " (run scripts/setup.sh)");
  test::ChainWebXrJoints(model);
  std::map<std::string, std::string> rename = {{"wrist", "mixamorig:RightHand"}};
  const char* fingers[] = {"Index", "Middle", "Ring", "Pinky"};
  const char* webxr[] = {"index", "middle", "ring", "pinky"};
  for (int i = 0; i < 4; ++i) {
    const std::string w = std::string(webxr[i]) + "-finger-";
    const std::string r = std::string("mixamorig:RightHand") + fingers[i];
    rename[w + "phalanx-proximal"] = r + "1";
    rename[w + "phalanx-intermediate"] = r + "2";
    rename[w + "phalanx-distal"] = r + "3";
    rename[w + "tip"] = r + "4";
  }
  const std::string path = Temp("mixamo-cm.glb");
  std::ofstream(path, std::ios::binary)
      << test::Rewritten(model, 100.0, glm::dvec3(0.0), glm::dquat(1, 0, 0, 0), 0.01, rename);

  auto r = Shell(std::string(HANDCAST_RIG_BIN) + " inspect " + path + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto doc = nlohmann::json::parse(r.output.substr(r.output.find('{')));
  EXPECT_NEAR(doc["scene_scale"].get<double>(), 0.01, 1e-9);
  EXPECT_LT(doc["size_m"][2].get<double>(), 0.3) << "a hand, in metres";
  EXPECT_GT(doc["size_m"][2].get<double>(), 0.1);
  EXPECT_EQ(doc["side"], "right");
  std::map<std::string, nlohmann::json> by_name;
  for (const auto& j : doc["joints"]) by_name[j["name"].get<std::string>()] = j;
  EXPECT_EQ(by_name.at("mixamorig:RightHand")["role"], "wrist");
  EXPECT_EQ(by_name.at("mixamorig:RightHandIndex1")["role"], "index-finger-phalanx-proximal");
  EXPECT_EQ(by_name.at("mixamorig:RightHandIndex1")["how"], "Mixamo name");
  EXPECT_EQ(by_name.at("mixamorig:RightHandIndex1")["bone_axis"], "-Z");
  EXPECT_NEAR(by_name.at("mixamorig:RightHandIndex1")["bone_mm"].get<double>(), 40.0, 15.0);
  EXPECT_EQ(by_name.at("mixamorig:RightHandIndex1")["axes"]["flex"],
            nlohmann::json::array({-1.0, 0.0, 0.0}))
      << "each joint's own axes, derived (rig/joint_frames.h)";
  EXPECT_EQ(by_name.at("mixamorig:RightHandIndex1")["axes"]["twist"],
            nlohmann::json::array({0.0, 0.0, -1.0}));
  EXPECT_EQ(by_name.at("mixamorig:RightHandIndex4")["role"], "index-finger-tip");
  // The metacarpals kept their WebXR names: their own roles.
  EXPECT_EQ(by_name.at("index-finger-metacarpal")["role"], "index-finger-metacarpal");

  // The table a person reads names the same things.
  auto table = Shell(std::string(HANDCAST_RIG_BIN) + " inspect " + path);
  ASSERT_EQ(table.exit_code, 0) << table.output;
  EXPECT_NE(table.output.find("scale 0.01"), std::string::npos) << table.output;
  EXPECT_NE(table.output.find("mixamorig:RightHandIndex2"), std::string::npos);
  EXPECT_NE(table.output.find("-X +Y -Z"), std::string::npos) << "the joints' axes";
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST(RigCli, ImportWritesARigJsonThatInspectAndDeformLoadAsItIs) {
  HANDCAST_REQUIRE_ASSET(std::filesystem::exists(test::kWebXrRightGlb),
                         test::kWebXrRightGlb << " (run scripts/setup.sh)");
  const std::string json = Temp("imported/right.rig.json");
  std::filesystem::create_directories(std::filesystem::path(json).parent_path());
  auto r = Shell(std::string(HANDCAST_RIG_BIN) + " import " + test::kWebXrRightGlb + " -o " + json);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("units: metres"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("joints: 25 of 25"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("axes: flex [-1, 0, 0], abduction [0, 1, 0], twist [0, 0, -1]"),
            std::string::npos)
      << r.output;
  const auto doc = nlohmann::json::parse(ReadText(json));
  // The asset relative to the JSON's folder.
  const auto asset = std::filesystem::path(json).parent_path() / doc["asset"].get<std::string>();
  EXPECT_TRUE(std::filesystem::equivalent(asset, test::kWebXrRightGlb)) << doc["asset"];
  EXPECT_EQ(doc["weights"], "artist");
  auto inspected = Shell(std::string(HANDCAST_RIG_BIN) + " inspect " + json);
  EXPECT_EQ(inspected.exit_code, 0) << inspected.output;
  // The same rig as configs/rigs/webxr-right.json: the same fist, to the byte.
  const std::string pose = std::string(HANDCAST_SOURCE_DIR) + "/configs/poses/hand-fist.json";
  const std::string ours = Temp("imported/fist.obj"), shipped = Temp("imported/fist-webxr.obj");
  ASSERT_EQ(Shell(std::string(HANDCAST_DEFORM_BIN) + " --rig " + json + " --pose " + pose +
                  " --out " + ours)
                .exit_code,
            0);
  ASSERT_EQ(Shell(std::string(HANDCAST_DEFORM_BIN) + " --rig " + HANDCAST_SOURCE_DIR +
                  "/configs/rigs/webxr-right.json --pose " + pose + " --out " + shipped)
                .exit_code,
            0);
  EXPECT_EQ(ReadText(ours), ReadText(shipped));
}

TEST(RigCli, ImportOfARigWhoseBoneFramesDifferPerFingerWritesNoAxesAndNoProblem) {
  tinygltf::Model model;
  HANDCAST_REQUIRE_ASSET(test::LoadGltfModel(test::kWebXrRightGlb, &model),
                         test::kWebXrRightGlb << " (run scripts/setup.sh)");
  test::ChainWebXrJoints(model);
  // The index finger's bones along local +Y (turn^-1 = Rx(90) takes -Z to +Y), the others -Z.
  const glm::dquat to_y = glm::inverse(glm::angleAxis(glm::radians(90.0), glm::dvec3(1, 0, 0)));
  std::map<std::string, glm::dquat> turn;
  for (const char* seg : {"phalanx-proximal", "phalanx-intermediate", "phalanx-distal", "tip"})
    turn[std::string("index-finger-") + seg] = to_y;
  test::TurnJointFrames(model, turn);
  const std::string glb = Temp("turned/turned-right.glb"), json = Temp("turned/turned.rig.json");
  std::filesystem::create_directories(std::filesystem::path(glb).parent_path());
  std::ofstream(glb, std::ios::binary)
      << test::Rewritten(model, 1.0, glm::dvec3(0.0), glm::dquat(1, 0, 0, 0), 1.0);
  auto r = Shell(std::string(HANDCAST_RIG_BIN) + " import " + glb + " -o " + json);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("axes: per joint"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("off the common"), std::string::npos) << r.output;
  const auto doc = nlohmann::json::parse(ReadText(json));
  EXPECT_FALSE(doc.contains("axes")) << doc.dump();
  auto inspected = Shell(std::string(HANDCAST_RIG_BIN) + " inspect " + json + " --json");
  ASSERT_EQ(inspected.exit_code, 0) << inspected.output;
  const auto info = nlohmann::json::parse(inspected.output.substr(inspected.output.find('{')));
  for (const auto& j : info["joints"]) {
    if (j["name"] == "index-finger-phalanx-intermediate") {
      EXPECT_EQ(j["axes"]["twist"], nlohmann::json::array({0.0, 1.0, 0.0})) << j.dump();
    }
  }
}

TEST(RigCli, ImportRefusesWhatIsNotASkinnedAssetInOneLine) {
  const std::string bin = std::string(HANDCAST_RIG_BIN) + " import ";
  for (const std::string& args :
       {std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-right.json",
        std::string("builtin:finger"), std::string("/nonexistent/hand.fbx"),
        std::string(test::kWebXrRightGlb) + " -o " + Temp("rig.txt")}) {
    auto r = Shell(bin + args);
    EXPECT_EQ(r.exit_code, 1) << args << ": " << r.output;
    EXPECT_NE(r.output.find("handcast-rig: "), std::string::npos) << r.output;
  }
  EXPECT_FALSE(std::filesystem::exists(Temp("rig.txt")));
}

TEST(RigCli, AMissingRigIsOneLineAndExitStatusOne) {
  auto r = Shell(std::string(HANDCAST_RIG_BIN) + " inspect /nonexistent/hand.glb");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("handcast-rig: "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("/nonexistent/hand.glb"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace handcast
