#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <glm/geometric.hpp>
#include <map>

#include "core/file_io.h"
#include "mesh/weld.h"
#include "rig/builtin_finger.h"
#include "rig/gltf_loader.h"
#include "rig/rig_config.h"
#include "rig/webxr_joints.h"
#include "support/assets.h"

namespace handcast {
namespace {

const std::string kRigs = std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/";

StatusOr<LoadedRig> LoadWebXr(const char* side) {
  return LoadRig(kRigs + "webxr-" + side + ".json");
}

TEST(WebXrHand, LoadsMeshSkeletonAndArtistWeights) {
  for (const char* side : {"right", "left"}) {
    auto r = LoadWebXr(side);
    HANDCAST_REQUIRE_ASSET(r.ok(), r.status().ToString() << " (run scripts/setup.sh)");
    const Rig& rig = r->rig;
    EXPECT_EQ(rig.mesh.vertex_count(), 1360u) << side;
    EXPECT_EQ(rig.skeleton.joint_count(), 25) << side;
    EXPECT_FALSE(rig.skeleton.has_scale);
    ASSERT_TRUE(rig.artist_weights.has_value());
    EXPECT_TRUE(ValidateSkinWeights(*rig.artist_weights, rig.mesh.vertex_count(), 25).ok());
    // The chain rebuilt from names.
    for (int j = 0; j < 25; ++j) {
      const std::string& name = rig.skeleton.names[static_cast<std::size_t>(j)];
      const int p = rig.skeleton.parents[static_cast<std::size_t>(j)];
      EXPECT_EQ(p < 0 ? std::string() : rig.skeleton.names[static_cast<std::size_t>(p)],
                WebXrParentName(name))
          << name;
    }
    // Bones run along each joint's local -Z.
    const int prox = rig.skeleton.Find("middle-finger-phalanx-proximal");
    const int inter = rig.skeleton.Find("middle-finger-phalanx-intermediate");
    const glm::vec3 d =
        glm::normalize(glm::vec3(rig.skeleton.inverse_bind[static_cast<std::size_t>(prox)] *
                                 rig.skeleton.bind_world[static_cast<std::size_t>(inter)][3]));
    EXPECT_LT(d.z, -0.99f);
    // 1360 vertices at 1159 distinct positions (glTF splits at normal/UV seams).
    EXPECT_EQ(WeldByPosition(rig.mesh).mesh.vertex_count(), 1159u);
    for (const auto& n : rig.mesh.normals) ASSERT_NEAR(glm::length(n), 1.0f, 1e-4f);
  }
}

TEST(BuiltinFinger, IsAClosedManifoldFingerOfRealisticSize) {
  const Rig rig = MakeBuiltinFinger();
  const TriangleMesh& m = rig.mesh;
  EXPECT_GE(m.vertex_count(), 300u);
  EXPECT_LE(m.vertex_count(), 2500u);
  // Every edge is shared by exactly two triangles, in opposite directions (closed, oriented).
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
  for (std::size_t t = 0; t < m.triangle_count(); ++t)
    for (int e = 0; e < 3; ++e) ++directed[{m.indices[3 * t + e], m.indices[3 * t + (e + 1) % 3]}];
  for (const auto& [edge, count] : directed) {
    ASSERT_EQ(count, 1) << "edge " << edge.first << "-" << edge.second << " repeats";
    ASSERT_EQ(directed.count({edge.second, edge.first}), 1u)
        << "edge " << edge.first << "-" << edge.second << " is on a boundary";
  }
  // Outward normals: positive enclosed volume; about 2 cm across; 11 cm from stub to tip.
  double vol = 0.0;
  for (std::size_t t = 0; t < m.triangle_count(); ++t)
    vol += glm::dot(glm::dvec3(m.positions_m[m.indices[3 * t]]),
                    glm::cross(glm::dvec3(m.positions_m[m.indices[3 * t + 1]]),
                               glm::dvec3(m.positions_m[m.indices[3 * t + 2]]))) /
           6.0;
  EXPECT_GT(vol, 0.0);
  glm::vec3 lo(1e9f), hi(-1e9f);
  for (const auto& p : m.positions_m) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  EXPECT_NEAR(hi.x - lo.x, 0.021f, 0.002f);
  EXPECT_NEAR(hi.z - lo.z, 0.110f, 0.001f);
  // Joints named like the WebXR index finger; phalanges 45/25/20 mm.
  const Skeleton& sk = rig.skeleton;
  ASSERT_EQ(sk.joint_count(), 6);
  EXPECT_EQ(sk.names[2], "index-finger-phalanx-proximal");
  auto z = [&](const char* n) { return sk.bind_world[static_cast<std::size_t>(sk.Find(n))][3].z; };
  EXPECT_NEAR(z("index-finger-phalanx-proximal") - z("index-finger-phalanx-intermediate"), 0.045f,
              1e-6f);
  EXPECT_NEAR(z("index-finger-phalanx-intermediate") - z("index-finger-phalanx-distal"), 0.025f,
              1e-6f);
  EXPECT_NEAR(z("index-finger-phalanx-distal") - z("index-finger-tip"), 0.020f, 1e-6f);
  EXPECT_FALSE(rig.artist_weights.has_value());
  EXPECT_EQ(rig.default_weights, WeightSource::kHeat);
}

TEST(RigConfig, BuiltinSpecAndRigJsonAgree) {
  auto a = LoadRig("builtin:finger");
  auto b = LoadRig(kRigs + "finger.json");
  ASSERT_TRUE(a.ok());
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_EQ(a->rig.mesh.positions_m, b->rig.mesh.positions_m);
  EXPECT_EQ(b->rig.name, "finger");
  const auto pip =
      static_cast<std::size_t>(b->rig.skeleton.Find("index-finger-phalanx-intermediate"));
  EXPECT_EQ(b->rig.limits[pip].max.x, 110.0f);
}

class RigErrors : public ::testing::Test {
 protected:
  std::string Write(const std::string& name, const std::string& text) {
    const auto dir = std::filesystem::temp_directory_path() / "handcast-rig-test";
    std::filesystem::create_directories(dir);
    const std::string path = (dir / name).string();
    std::ofstream(path, std::ios::binary) << text;
    return path;
  }
  std::string ErrorOf(const std::string& text) {
    auto r = LoadRig(Write("rig.json", text));
    EXPECT_FALSE(r.ok());
    return r.ok() ? "" : r.status().message();
  }
};

TEST_F(RigErrors, NameTheFileAndTheField) {
  EXPECT_NE(ErrorOf("{not json").find("not valid JSON"), std::string::npos);
  EXPECT_NE(ErrorOf(R"({"format": "x"})").find("format"), std::string::npos);
  EXPECT_NE(ErrorOf(R"({"format": {"nested": 1}, "version": 1})").find("format"),
            std::string::npos);  // found by fuzz_rig_json
  EXPECT_NE(ErrorOf(R"({"format": "handcast-rig", "version": 7, "asset": "builtin:finger"})")
                .find("version"),
            std::string::npos);
  EXPECT_NE(ErrorOf(R"({"format": "handcast-rig", "version": 1})").find("asset"),
            std::string::npos);
  EXPECT_NE(ErrorOf(R"({"format": "handcast-rig", "version": 1, "asset": "builtin:hand"})")
                .find("builtin:hand"),
            std::string::npos);
  EXPECT_NE(ErrorOf(R"({"format": "handcast-rig", "version": 1, "asset": "missing.glb"})")
                .find("missing.glb: no such file"),
            std::string::npos);
  EXPECT_NE(
      ErrorOf(
          R"({"format": "handcast-rig", "version": 1, "asset": "builtin:finger", "weights": "artist"})")
          .find("no skin weights"),
      std::string::npos);
  EXPECT_NE(
      ErrorOf(
          R"({"format": "handcast-rig", "version": 1, "asset": "builtin:finger", "axes": {"flex": [0, 0, 0]}})")
          .find("axes.flex"),
      std::string::npos);
  EXPECT_NE(
      ErrorOf(
          R"({"format": "handcast-rig", "version": 1, "asset": "builtin:finger", "limits_deg": {"elbow": {}}})")
          .find("limits_deg.elbow"),
      std::string::npos);
  EXPECT_NE(
      ErrorOf(
          R"({"format": "handcast-rig", "version": 1, "asset": "builtin:finger", "limits_deg": {"wrist": {"flex": [10, -10]}}})")
          .find("limits_deg.wrist.flex"),
      std::string::npos);
  const std::string msg = ErrorOf(
      R"({"format": "handcast-rig", "version": 1, "asset": "builtin:finger", "joint_naming": "maya"})");
  EXPECT_NE(msg.find("rig.json"), std::string::npos);
  EXPECT_NE(msg.find("joint_naming"), std::string::npos);
}

// Issue 13: a typo is refused, naming the key and where it is, not dropped silently.
TEST_F(RigErrors, UnknownKeysAreRefusedByName) {
  const std::string head =
      R"({"format": "handcast-rig", "version": 1, "asset": "builtin:finger", )";
  struct Case {
    const char* tail;
    const char* want;
  };
  const Case cases[] = {
      {R"("wieghts": "heat"})", "rig.json: unknown key 'wieghts'"},
      {R"("axes": {"flex": [-1, 0, 0], "twsit": [0, 0, -1]}})", "axes: unknown key 'twsit'"},
      {R"("limits_deg": {"wrist": {"flex": [-10, 10], "abd": [-5, 5]}}})",
       "limits_deg.wrist: unknown key 'abd'"},
      {R"("heat": {"min_wieght": 0.01}})", "heat: unknown key 'min_wieght'"},
      {R"("subdiv": {"levels": 1}})", "subdiv: unknown key 'levels'"},
      {R"("wrinkles": {"curve": "x.json"}})", "wrinkles: unknown key 'curve'"},
  };
  for (const Case& c : cases) {
    const std::string msg = ErrorOf(head + c.tail);
    EXPECT_NE(msg.find(c.want), std::string::npos) << c.tail << " -> " << msg;
    EXPECT_NE(msg.find("expected"), std::string::npos) << msg;  // the keys it knows
  }
  // "comment" is allowed anywhere (the shipped rigs use it), and every shipped rig loads.
  auto r = LoadRigFromJson(head + R"("comment": "x", "axes": {"comment": "y"}})", "c.json");
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  for (const char* name : {"finger.json", "webxr-right.json", "webxr-left.json"}) {
    auto shipped = LoadRig(kRigs + name);
    if (std::string(name) == "finger.json") {
      EXPECT_TRUE(shipped.ok()) << shipped.status().ToString();
    }
    if (!shipped.ok()) {  // the WebXR hands need npm assets; their JSON must pass the key check
      EXPECT_EQ(shipped.status().message().find("unknown key"), std::string::npos) << name;
    }
  }
}

// Issue 13: the unknown-joint errors list the rig's own joints.
TEST_F(RigErrors, UnknownJointErrorsListTheRigsJoints) {
  const std::string msg = ErrorOf(
      R"({"format": "handcast-rig", "version": 1, "asset": "builtin:finger", "limits_deg": {"elbow": {}}})");
  EXPECT_NE(msg.find("limits_deg.elbow: matches no joint"), std::string::npos) << msg;
  auto finger = LoadRig("builtin:finger");
  ASSERT_TRUE(finger.ok());
  for (const std::string& joint : finger->rig.skeleton.names)
    EXPECT_NE(msg.find("'" + joint + "'"), std::string::npos) << joint << ": " << msg;
}

TEST_F(RigErrors, BrokenGlbIsRefusedCleanly) {
  EXPECT_EQ(LoadGltfRigFromMemory("", "empty.glb").status().code(), StatusCode::kParseError);
  EXPECT_EQ(LoadGltfRigFromMemory("glTF\x02\0\0\0garbage", "bad.glb").status().code(),
            StatusCode::kParseError);
  EXPECT_FALSE(LoadGltfRigFromMemory(R"({"asset": {"version": "2.0"}})", "empty.gltf").ok());
  auto bytes = ReadFileToString(
      std::string(HANDCAST_SOURCE_DIR) +
      "/node_modules/@webxr-input-profiles/assets/dist/profiles/generic-hand/right.glb");
  HANDCAST_REQUIRE_ASSET(bytes.ok(), "WebXR asset not installed");
  // Every truncation of a real file fails with a message, never a crash.
  for (std::size_t len = 0; len < bytes->size(); len += 997) {
    auto r = LoadGltfRigFromMemory(std::string_view(*bytes).substr(0, len), "cut.glb");
    EXPECT_FALSE(r.ok()) << len;
  }
  // Corrupting bytes in the JSON chunk and the binary chunk: either refused or loaded, no crash.
  for (std::size_t pos = 20; pos < bytes->size(); pos += 1531) {
    std::string copy = *bytes;
    copy[pos] = static_cast<char>(copy[pos] ^ 0x5a);
    auto r = LoadGltfRigFromMemory(copy, "flipped.glb");
    if (r.ok()) {
      EXPECT_EQ(r->mesh.vertex_count(), 1360u);
    }
  }
}

}  // namespace
}  // namespace handcast

namespace handcast {
namespace {

TEST(GltfLoader, ExternalBuffersOutsideTheAssetFolderAreRefused) {
  const auto dir = std::filesystem::temp_directory_path() / "handcast-gltf-fs";
  std::filesystem::create_directories(dir / "asset");
  std::ofstream(dir / "secret.bin", std::ios::binary) << std::string(64, 'x');
  for (const std::string& uri : std::vector<std::string>{
           "../secret.bin", (dir / "secret.bin").string(), "/etc/hostname", "$(touch pwned).bin"}) {
    const std::string gltf = R"({"asset": {"version": "2.0"}, "buffers": [{"uri": ")" + uri +
                             R"(", "byteLength": 64}]})";
    auto r = LoadGltfRigFromMemory(gltf, "in-folder.gltf", {}, (dir / "asset").string());
    ASSERT_FALSE(r.ok()) << uri;
    EXPECT_EQ(r.status().code(), StatusCode::kParseError) << uri << ": " << r.status().message();
  }
  EXPECT_FALSE(std::filesystem::exists("pwned.bin"));
  EXPECT_FALSE(std::filesystem::exists(dir / "asset" / "pwned.bin"));
}

}  // namespace
}  // namespace handcast
