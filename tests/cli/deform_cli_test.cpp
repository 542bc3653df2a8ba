// handcast-deform as a user runs it.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "support/assets.h"

namespace {

const std::string kSource = HANDCAST_SOURCE_DIR;
const std::string kBin = HANDCAST_DEFORM_BIN;

struct Result {
  int exit_code = -1;
  std::string output;  // stdout + stderr
};

Result RunDeform(const std::string& args) {
  const std::string cmd = kBin + " " + args + " 2>&1";
  Result r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  std::size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.output.append(buf, n);
  const int status = pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::string Temp(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / "handcast-cli-test";
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

std::string WriteTemp(const std::string& name, const std::string& text) {
  const std::string path = Temp(name);
  std::ofstream(path) << text;
  return path;
}

struct Obj {
  std::vector<std::array<double, 3>> v, vn;
  std::size_t faces = 0;
};

Obj ReadObj(const std::string& path) {
  Obj o;
  std::ifstream in(path);
  std::string tag;
  for (std::string line; std::getline(in, line);) {
    std::istringstream ls(line);
    ls >> tag;
    std::array<double, 3> a{};
    if (tag == "v") {
      ls >> a[0] >> a[1] >> a[2];
      o.v.push_back(a);
    }
    if (tag == "vn") {
      ls >> a[0] >> a[1] >> a[2];
      o.vn.push_back(a);
    }
    if (tag == "f") ++o.faces;
  }
  return o;
}

bool HandInstalled() {
  return std::filesystem::exists(
      kSource + "/node_modules/@webxr-input-profiles/assets/dist/profiles/generic-hand/right.glb");
}

TEST(DeformCli, PosesTheWebXrHandKeepingAssetVertexOrder) {
  HANDCAST_REQUIRE_ASSET(HandInstalled(), "run scripts/setup.sh");
  const std::string bind = Temp("hand-bind.obj"), fist = Temp("hand-fist.obj"),
                    joints = Temp("joints.json");
  auto r = RunDeform("--rig " + kSource + "/configs/rigs/webxr-right.json --out " + bind);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunDeform("--rig " + kSource + "/configs/rigs/webxr-right.json --pose " + kSource +
                "/configs/poses/hand-fist.json --out " + fist + " --joints-out " + joints);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Obj a = ReadObj(bind), b = ReadObj(fist);
  ASSERT_EQ(a.v.size(), 1360u);
  ASSERT_EQ(b.v.size(), 1360u);
  EXPECT_EQ(b.vn.size(), 1360u);
  EXPECT_EQ(a.faces, b.faces);
  // The wrist region stays, the fingertips move by centimetres.
  double max_move = 0.0;
  for (std::size_t i = 0; i < a.v.size(); ++i) {
    const double dx = a.v[i][0] - b.v[i][0], dy = a.v[i][1] - b.v[i][1], dz = a.v[i][2] - b.v[i][2];
    max_move = std::max(max_move, std::sqrt(dx * dx + dy * dy + dz * dz));
  }
  EXPECT_GT(max_move, 0.03);
  EXPECT_LT(max_move, 0.2);
  // joints-out: skin = posed_world * inverse(bind_world), column-major.
  std::ifstream in(joints);
  const nlohmann::json j = nlohmann::json::parse(in);
  ASSERT_EQ(j["joints"].size(), 25u);
  for (const auto& joint : j["joints"]) {
    ASSERT_EQ(joint["skin"].size(), 16u);
    ASSERT_EQ(joint["bind_world"].size(), 16u);
    // skin * bind_world == posed_world
    for (int row = 0; row < 4; ++row)
      for (int c = 0; c < 4; ++c) {
        double s = 0.0;
        for (int k = 0; k < 4; ++k)
          s += joint["skin"][k * 4 + row].get<double>() *
               joint["bind_world"][c * 4 + k].get<double>();
        ASSERT_NEAR(s, joint["posed_world"][c * 4 + row].get<double>(), 1e-5) << joint["name"];
      }
  }
  EXPECT_EQ(j["joints"][0]["name"], "wrist");
  EXPECT_EQ(j["joints"][0]["role"], "wrist");
  EXPECT_EQ(j["joints"][0]["parent"], -1);
  // The rig's axes, for tools that place things in the joints' frames (the wrinkle placer).
  EXPECT_EQ(j["axes"]["flex"], nlohmann::json::array({-1.0, 0.0, 0.0}));
  EXPECT_EQ(j["axes"]["twist"], nlohmann::json::array({0.0, 0.0, -1.0}));
}

TEST(DeformCli, EveryWeightAndSkinningChoiceRunsOnBothRigs) {
  const std::vector<std::string> rigs = {"builtin:finger", kSource + "/configs/rigs/finger.json",
                                         kSource + "/configs/rigs/webxr-right.json",
                                         kSource + "/configs/rigs/webxr-left.json"};
  const std::string cache = Temp("cache");
  for (const auto& rig : rigs) {
    if (rig.find("webxr") != std::string::npos && !HandInstalled()) continue;
    const bool finger = rig.find("finger") != std::string::npos;
    for (const std::string weights : {"artist", "heat"}) {
      if (finger && weights == "artist") continue;
      for (const std::string skinning : {"dqs", "lbs"}) {
        const std::string out = Temp("out.ply"), wout = Temp("w.json");
        const std::string pose = kSource + (finger ? "/configs/poses/finger-flex-90.json"
                                                   : "/configs/poses/hand-point.json");
        auto r = RunDeform("--rig " + rig + " --pose " + pose + " --out " + out + " --weights " +
                           weights + " --skinning " + skinning + " --weights-out " + wout +
                           " --cache-dir " + cache);
        ASSERT_EQ(r.exit_code, 0) << rig << " " << weights << " " << skinning << ": " << r.output;
        std::ifstream in(wout);
        const nlohmann::json w = nlohmann::json::parse(in);
        ASSERT_FALSE(w["influences"].empty());
        for (const auto& vi : w["influences"]) {
          double sum = 0.0;
          ASSERT_LE(vi.size(), 4u);
          for (const auto& p : vi) sum += p[1].get<double>();
          ASSERT_NEAR(sum, 1.0, 1e-4);
        }
      }
    }
  }
}

TEST(DeformCli, FlexedFingerBendsTowardThePalm) {
  const std::string out = Temp("finger.obj");
  auto r = RunDeform("--rig builtin:finger --pose " + kSource +
                     "/configs/poses/finger-flex-90.json --out " + out + " --cache-dir " +
                     Temp("cache"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Obj o = ReadObj(out);
  double min_y = 0.0;
  for (const auto& v : o.v) min_y = std::min(min_y, v[1]);
  EXPECT_LT(min_y, -0.04);  // the fingertip is now well below the palm side (rest: y > -0.01)
}

struct BadInput {
  std::string args;
  std::string message;  // must appear in the one line printed
};

TEST(DeformCli, BadInputExitsNonZeroWithOneClearLine) {
  const std::string bad_json = WriteTemp("bad.json", "{\"angles\": {");
  const std::string unknown =
      WriteTemp("unknown.json", R"({"angles": {"index-finger-knuckle": [10, 0, 0]}})");
  const std::string inf = WriteTemp("inf.json", R"({"angles": {"wrist": [1e999, 0, 0]}})");
  const std::string type = WriteTemp("type.json", R"({"angles": {"wrist": ["ten", 0, 0]}})");
  const std::string rig_bad =
      WriteTemp("rig.json", R"({"format": "handcast-rig", "version": 1, "asset": "nope.glb"})");
  const std::string glb_bad = WriteTemp("garbage.glb", "glTF\x02garbage");
  const std::string out = Temp("o.obj");
  const std::vector<BadInput> cases = {
      {"--rig /nonexistent/rig.json --out " + out, "/nonexistent/rig.json: no such file"},
      {"--rig builtin:finger --pose /nonexistent/pose.json --out " + out,
       "/nonexistent/pose.json: no such file"},
      {"--rig builtin:finger --pose " + bad_json + " --out " + out,
       "bad.json: sample: not valid JSON: parse error at line 1"},
      {"--rig builtin:finger --pose " + unknown + " --out " + out,
       "unknown joint 'index-finger-knuckle'"},
      {"--rig builtin:finger --pose " + inf + " --out " + out, "inf.json: sample: not valid JSON"},
      {"--rig builtin:finger --pose " + type + " --out " + out,
       "angles.wrist[0]: expected a number"},
      {"--rig " + rig_bad + " --out " + out, "nope.glb: no such file"},
      {"--rig " + glb_bad + " --out " + out, "not a readable glTF 2.0 file"},
      {"--rig builtin:finger --weights artist --out " + out, "no artist weights"},
      {"--rig builtin:finger --out " + Temp("o.stl"), "must end in .obj or .ply"},
      {"--rig builtin:hand --out " + out, "unknown builtin rig"},
  };
  for (const BadInput& c : cases) {
    const Result r = RunDeform(c.args);
    EXPECT_EQ(r.exit_code, 1) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.message), std::string::npos) << c.args << "\n" << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << c.args << "\n" << r.output;
    EXPECT_EQ(r.output.rfind("handcast-deform: ", 0), 0u) << r.output;
  }
  // A usage error (missing --out) is CLI11's, also non-zero.
  EXPECT_NE(RunDeform("--rig builtin:finger").exit_code, 0);
}

}  // namespace
